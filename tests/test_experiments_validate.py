"""`validate`: the registry, episode seeds (§9), tidy CSVs, resume and bad input (SPEC §8)."""

import json
from pathlib import Path

import pytest

import hetswarm as h
from hetswarm import integrity
from hetswarm.cli import main
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments import registry
from hetswarm.experiments.registry import EXPERIMENTS, parse_only, with_needs
from hetswarm.experiments.tidy import COLUMNS, read_rows
from hetswarm.experiments.validate import Validation, run_validation
from hetswarm.seeds import generator, seed_label, seed_sequence
from hetswarm.studies.validation import draw_validation, validate_and_draw

TASK = {"arena": "circle", "n_robots": 20, "counts": [10, 10], "r_dist": 1.0, "duration": 3.0}
REPS = 2


def controller(seed=1):
    res = h.draw_reservoirs(generator(seed), 2)
    return SavedController(
        generator(seed + 1).uniform(-1, 1, res.genome_length),
        res,
        fitness=0.3,
        run=0,
        generation=2,
        candidate=1,
        task=h.Task.from_dict(TASK),
    )


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    out = tmp_path_factory.mktemp("val") / "validation"
    lines = []
    validate_and_draw(controller(), out, reps=REPS, seed=5, echo=lines.append)
    return out, lines


def test_registry_ids_and_names_are_unique():
    """§9: every experiment has its own stable seed id."""
    ids = [e.id for e in EXPERIMENTS.values()]
    assert len(set(ids)) == len(ids)
    assert list(EXPERIMENTS) == [
        "retest",
        "ratios",
        "regulator",
        "adaptive",
        "periods",
        "scalability",
        "robustness",
        "aggregate",
        "transfer",
    ]
    assert "transfer" not in parse_only(None)  # docs/physics.md: MuJoCo's episodes only when asked for


@pytest.mark.parametrize("name", [n for n, e in EXPERIMENTS.items() if e.conditions is not None])
def test_every_experiment_builds_uniquely_named_conditions(name):
    """§8: each condition of an experiment has its own name (the resume key) and its configuration index."""
    regs = {"derived": h.regulator_preset("paper"), "paper": h.regulator_preset("paper")}
    conds = EXPERIMENTS[name].conditions(h.Task(), regs)
    assert len({c.name for c in conds}) == len(conds) > 0
    for c in conds:
        assert sum(c.counts) == c.n_robots
        assert (c.controller == "adaptive") == bool(c.regulator)


def test_condition_grid_sizes():
    """§8.2, §8.4–§8.6: 5 × 6 ratio grid, 6 periods, 3 sizes and 3 arenas × (fixed, adaptive)."""
    regs = {"derived": h.regulator_preset("paper")}
    sizes = {
        n: len(EXPERIMENTS[n].conditions(h.Task(), regs)) for n in ("ratios", "periods", "scalability", "robustness")
    }
    assert sizes == {"ratios": 30, "periods": 6, "scalability": 6, "robustness": 6}
    scal = EXPERIMENTS["scalability"].conditions(h.Task(), regs)
    assert sorted({c.n_robots for c in scal}) == [10, 20, 50] and {c.counts for c in scal if c.n_robots == 50} == {
        (25, 25)
    }


def test_unknown_only_name_is_refused():
    with pytest.raises(UserError, match="unknown experiment 'nope'.*valid: retest"):
        parse_only("ratios,nope")


def test_needs_are_added_only_when_missing():
    """§8.3: the regulator needs the ratio results; aggregate needs scalability and robustness."""
    assert with_needs(["scalability"], lambda n: False) == ["ratios", "regulator", "scalability"]
    assert with_needs(["scalability"], lambda n: True) == ["scalability"]
    assert with_needs(["aggregate"], lambda n: n == "regulator") == ["scalability", "robustness", "aggregate"]


def test_tidy_csvs_have_one_row_per_episode_and_the_columns(validated):
    """§8: one row per episode with every condition column, the repetition, the episode seed and the metrics."""
    out, _ = validated
    expected = {
        "retest": 1,
        "ratios": 30 * REPS,
        "adaptive": 3 * REPS,
        "periods": 6 * REPS,
        "scalability": 9 * REPS,
        "robustness": 9 * REPS,
    }
    for exp, n in expected.items():
        header = (out / exp / "episodes.csv").read_text().splitlines()[0].split(",")
        assert tuple(header) == COLUMNS
        rows = read_rows(out / exp / "episodes.csv")
        assert len(rows) == n, exp
        assert len({(r["condition"], r["repetition"]) for r in rows}) == n
        assert all(0.0 <= r["fitness"] <= 1.0 for r in rows)
    for exp in ("ratios", "regulator", "adaptive", "periods", "scalability", "robustness", "aggregate"):
        assert (out / exp / "summary.csv").is_file() and (out / exp / "summary.md").is_file()


def test_episode_seeds_are_keyed_by_experiment_configuration_and_repetition(validated):
    """§9: seed_sequence(S, experiment id, configuration index, repetition); variants of a configuration share it."""
    out, _ = validated
    rows = read_rows(out / "scalability" / "episodes.csv")
    for r in rows:
        config = registry.SWARM_SIZES.index(int(r["n_robots"]))
        assert r["episode_seed"] == seed_label(
            seed_sequence(5, EXPERIMENTS["scalability"].id, config, int(r["repetition"]))
        )
    fixed = {r["episode_seed"] for r in rows if r["controller"] == "fixed"}
    assert fixed == {r["episode_seed"] for r in rows if r["controller"] == "adaptive"}  # paired spawns


def test_an_episode_reproduces_from_its_row(validated):
    """§9: re-running one row's condition with its seed gives its fitness exactly."""
    out, _ = validated
    row = read_rows(out / "ratios" / "episodes.csv")[7]
    n0, n1 = (int(x) for x in row["counts"].split(":"))
    ctrl = controller()
    task = h.Task(n_robots=20, counts=(n0, n1), r_dist=row["r_dist"], duration=TASK["duration"])
    config = registry.R_DISTS.index(row["r_dist"])
    seed = seed_sequence(5, EXPERIMENTS["ratios"].id, config, int(row["repetition"]))
    assert h.run_batch(task, ctrl.networks, ctrl.genome, [seed]).fitness[0] == row["fitness"]


def test_regulator_file_is_derived_and_used(validated):
    """§8.3, §8.4: regulator.toml exists; the adaptive experiment runs derived and paper regulators against fixed."""
    out, _ = validated
    from hetswarm.experiments.regulator import load_regulator

    reg = load_regulator(out / "regulator" / "regulator.toml")
    assert reg.thresholds == (229.5, 178.5, 127.5, 76.5) and len(reg.p_green) == 5
    regs = {r["regulator"] for r in read_rows(out / "adaptive" / "episodes.csv")}
    assert regs == {"", "derived", "paper"}


def test_resume_skips_finished_conditions(validated, monkeypatch):
    """Resume: a second validate with the same settings, from another working directory and through
    another path to the same folder, runs no episode and changes no file: not the results, not the
    regulator file, not the seconds each experiment took to compute."""
    out, _ = validated
    before = {p: p.read_bytes() for p in out.glob("*/*.*") if p.suffix in (".csv", ".md", ".toml")}
    before[out / "timings.json"] = (out / "timings.json").read_bytes()
    monkeypatch.chdir(out.parent)
    import hetswarm.sim.batch as batch

    def boom(*args, **kwargs):
        raise AssertionError("run_batch called on resume")

    monkeypatch.setattr(batch, "run_batch", boom)
    lines = []
    validate_and_draw(controller(), Path(out.name), reps=REPS, seed=5, echo=lines.append)
    assert sum("done earlier, skipped" in line for line in lines) == 1 + 30 + 3 + 6 + 9 + 9
    assert {p: p.read_bytes() for p in before} == before


def test_interrupted_condition_is_redone_and_others_kept(tmp_path, monkeypatch):
    """Resume: rows are written per finished condition, so an interruption loses only the running condition."""
    out = tmp_path / "v"
    import hetswarm.sim.batch as batch

    real, calls = batch.run_batch, []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "run_batch", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_validation(controller(), out, reps=REPS, seed=5, only="ratios", echo=lambda s: None)
    assert len(read_rows(out / "ratios" / "episodes.csv")) == 3 * REPS
    monkeypatch.setattr(batch, "run_batch", real)
    lines = []
    run_validation(controller(), out, reps=REPS, seed=5, only="ratios", echo=lines.append)
    assert sum("done earlier" in line for line in lines) == 3
    assert len(read_rows(out / "ratios" / "episodes.csv")) == 30 * REPS


def test_other_settings_in_the_same_directory_are_refused(validated):
    """Nothing overwritten: a validation directory of other settings is not reused."""
    out, _ = validated
    with pytest.raises(UserError, match="other settings.*reps"):
        Validation(controller(), out, reps=REPS + 1, seed=5)
    with pytest.raises(UserError, match="controller_sha256"):
        Validation(controller(seed=7), out, reps=REPS, seed=5)


def _cli(args, capsys):
    with pytest.raises(SystemExit) as info:
        main(args)
    return info.value.code, capsys.readouterr().err


def test_cli_no_finished_run_is_one_line_exit_2(tmp_path, capsys):
    """Bad input: a directory with no finished run."""
    code, err = _cli(["validate", str(tmp_path)], capsys)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1
    assert not (tmp_path / "validation").exists()


def test_cli_bad_controller_file_is_refused(tmp_path, capsys):
    """Bad input: a controller whose genome length does not match its reservoirs."""
    data = controller().to_json()
    data["genome"] = data["genome"][:-1]
    (tmp_path / "c.json").write_text(json.dumps(data))
    code, err = _cli(["validate", str(tmp_path), "--controller", str(tmp_path / "c.json")], capsys)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "genome" in err
    assert not (tmp_path / "validation").exists()


@pytest.mark.parametrize(
    "toml, words",
    [
        ("thresholds = [76.0, 229.0]\np_green = [1.0, 0.75, 0.5]\n", "decreasing"),
        ("thresholds = [229.0, 76.0]\np_green = [1.0, 0.75, -0.5]\n", "[0, 1]"),
    ],
)
def test_cli_bad_regulator_file_is_refused_without_writing(validated, tmp_path, capsys, toml, words):
    """Bad input: a regulator file whose thresholds do not decrease or whose P_green leave [0, 1]; nothing overwritten."""
    out, _ = validated
    controller().save(tmp_path / "c.json")
    (tmp_path / "r.toml").write_text(toml)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.name != ".lock"}
    code, err = _cli(
        [
            "validate",
            str(tmp_path),
            "--controller",
            str(tmp_path / "c.json"),
            "--regulator",
            str(tmp_path / "r.toml"),
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 2 and err.count("\n") == 1 and words in err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.name != ".lock"} == before


def test_cli_unknown_only_is_refused(tmp_path, capsys):
    controller().save(tmp_path / "c.json")
    code, err = _cli(["validate", str(tmp_path), "--controller", str(tmp_path / "c.json"), "--only", "ratio"], capsys)
    assert code == 2 and "unknown experiment 'ratio'" in err and err.count("\n") == 1
    assert not (tmp_path / "validation").exists()


def test_cli_validate_only_subset(tmp_path, capsys):
    """`--only ratios` runs the ratio grid only, into RUNS_DIR/validation."""
    controller().save(tmp_path / "c.json")
    main(
        [
            "validate",
            str(tmp_path),
            "--controller",
            str(tmp_path / "c.json"),
            "--only",
            "retest,ratios",
            "--reps",
            "2",
            "--duration",
            "1",
            "--quiet",
        ]
    )
    assert sorted(p.name for p in (tmp_path / "validation").iterdir() if p.is_dir()) == ["figures", "ratios", "retest"]
    assert "validation done" in capsys.readouterr().out


def test_retest_writes_trace_replay_video_and_figures(validated):
    """§8.1: one traced episode at the training configuration, its replay, video and Figures 6–7."""
    out, _ = validated
    trace = h.load_trace(out / "retest" / "trace.npz")
    assert trace["positions"].shape[:2] == (1, int(round(TASK["duration"] / 0.1)) + 1)
    assert read_rows(out / "retest" / "episodes.csv")[0]["fitness"] == pytest.approx(float(trace["fitness"][0]))
    assert (out / "retest" / "replay.html").is_file() and (out / "retest" / "retest.mp4").stat().st_size > 0
    for stem in ("retest", "snapshots", "ratios", "periods", "scalability", "robustness"):
        assert (out / "figures" / f"{stem}.png").is_file() and (out / "figures" / f"{stem}.pdf").is_file()


def test_validation_writes_results_and_the_study_draws_them(tmp_path):
    """Layers: run_validation simulates and writes results only; draw_validation (hetswarm.studies)
    then writes the re-test's replay and video once, and the figures, each recorded in checksums.json."""
    out = tmp_path / "v"
    run_validation(controller(), out, reps=REPS, seed=5, only="retest", echo=lambda s: None)
    assert (out / "retest" / "trace.npz").is_file() and (out / "retest" / "summary.md").is_file()
    assert not (out / "retest" / "replay.html").exists() and not (out / "retest" / "retest.mp4").exists()
    assert not (out / "figures").exists()
    lines = []
    draw_validation(out, lines.append)
    assert (
        lines[0] == f"replay {out / 'retest' / 'replay.html'}" and lines[1] == f"video {out / 'retest' / 'retest.mp4'}"
    )
    assert len(lines) > 3 and all(line.startswith("figure ") for line in lines[2:-1])
    assert lines[-1] == f"validation results in {out}"
    assert (out / "figures" / "retest.png").is_file() and integrity.verify(out) == []
    replay = (out / "retest" / "replay.html").stat().st_mtime_ns
    again = []
    draw_validation(out, again.append)  # a resumed validation: replay and video are not redrawn
    assert not any(line.startswith(("replay", "video")) for line in again)
    assert (out / "retest" / "replay.html").stat().st_mtime_ns == replay and integrity.verify(out) == []
