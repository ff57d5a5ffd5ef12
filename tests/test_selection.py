"""`--select training|reeval`: which controller is validated (docs/validation.md, SPEC §7, §9)."""

import json
import shutil

import numpy as np
import pytest

import hetswarm as h
from conftest import random_genomes, run_cli
from hetswarm import integrity
from hetswarm.cli import main
from hetswarm.config import load_config
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.evolve import finished_best, run_experiment, rundir
from hetswarm.evolve.directory import RunDirectory
from hetswarm.experiments import selection
from hetswarm.experiments.registry import EXPERIMENTS
from hetswarm.experiments.selection import read_episodes, read_selection, reevaluate, retest, top_candidates
from hetswarm.seeds import seed_label, seed_sequence

TINY = {"n_robots": 6, "duration": 4.0, "popsize": 6, "generations": 2, "reps": 2, "runs": 2, "seed": 7}
REPS, SEED, DURATION = 4, 3, 2.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A finished tiny experiment of 2 runs (λ 6, 2 generations): 12 candidates per run."""
    out = tmp_path_factory.mktemp("sel") / "exp"
    run_experiment(load_config("smoke", TINY), out, quiet=True)
    return out


@pytest.fixture(scope="module")
def selected(runs, tmp_path_factory):
    val = tmp_path_factory.mktemp("selval") / "validation"
    lines = []
    sel = reevaluate(RunDirectory.open(runs), val, reps=REPS, seed=SEED, duration=DURATION, echo=lines.append)
    return val, sel, lines


def snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- top-k and seeds ----------------------------------------------------------------------


def test_top_candidates_are_the_highest_training_fitnesses_ties_first_index():
    """§7: best first; on ties the first (generation, candidate) in index order, as History.best."""
    fit = np.array([[0.1, 0.5, 0.5], [0.5, 0.2, 0.3]])
    assert top_candidates(fit, 3) == [(0, 1, 0.5), (0, 2, 0.5), (1, 0, 0.5)]
    assert top_candidates(fit, 1)[0][:2] == rundir.History(np.zeros((2, 3, 1)), np.zeros((2, 3, 1)), fit).best()[:2]


def test_top_candidates_with_fewer_candidates_than_k_gives_them_all_once():
    fit = np.array([[0.3, 0.1], [0.2, 0.4]])
    got = top_candidates(fit, 5)
    assert [x[:2] for x in got] == [(1, 1), (0, 0), (1, 0), (0, 1)]
    assert len(set(x[:2] for x in got)) == 4


def test_selection_uses_its_own_experiment_id_for_its_seeds():
    """§9: episode seeds (S, 9, 0, rep); 9 is no validation experiment's id."""
    assert selection.EXPERIMENT_ID not in {e.id for e in EXPERIMENTS.values()}
    seeds = selection.selection_seeds(5, 3)
    assert [seed_label(s) for s in seeds] == [seed_label(seed_sequence(5, 9, 0, r)) for r in range(3)]


def test_candidates_with_the_same_genome_get_identical_retest_rows(reservoirs):
    """Paired: every candidate plays the same episodes, whatever its place in the batch."""
    task = h.Task.from_dict({"arena": "circle", "n_robots": 6, "counts": [3, 3], "r_dist": 1.0, "duration": 2.0})
    g = random_genomes(reservoirs, 2)
    seeds = selection.selection_seeds(1, 3)
    fit = retest(task, reservoirs, np.stack([g[0], g[1], g[0]]), seeds)
    assert fit.shape == (3, 3)
    assert np.array_equal(fit[0], fit[2]) and not np.array_equal(fit[0], fit[1])
    assert np.array_equal(retest(task, reservoirs, g[1], seeds)[0], fit[1])


# --- re-evaluation of a run directory -----------------------------------------------------


def test_reeval_picks_the_best_mean_and_training_the_best_training_fitness(runs, selected):
    val, sel, _ = selected
    assert len(sel.rows) == 2 * selection.TOP
    best = finished_best(runs)
    assert sel.training_pick == (best.run, best.generation, best.candidate)
    assert sel.training.to_json() == best.to_json()
    means = [r["retest_mean"] for r in sel.rows]
    top = sel.rows[int(np.argmax(means))]
    assert sel.reeval_pick == (top["run"], top["generation"], top["candidate"])
    r = sel.reeval
    config = rundir.saved_config(runs)
    _, history = rundir.open_run(runs, config, r.run)
    assert np.array_equal(r.genome, history.genomes[r.generation, r.candidate])
    assert r.fitness == top["training_fitness"] == history.fitness[r.generation, r.candidate]
    for row in sel.rows:  # each run's rows: its best training fitnesses, in order
        _, hist = rundir.open_run(runs, config, row["run"])
        g, c, f = top_candidates(hist.fitness, selection.TOP)[row["rank"] - 1]
        assert (row["generation"], row["candidate"], row["training_fitness"]) == (g, c, f)


def test_every_candidate_is_retested_on_the_same_seeds(selected):
    val, sel, _ = selected
    rows = read_episodes(val / selection.EPISODES)
    assert len(rows) == len(sel.rows) * REPS
    want = [seed_label(s) for s in selection.selection_seeds(SEED, REPS)]
    for r in sel.rows:
        mine = [
            e
            for e in rows
            if (e["run"], e["generation"], e["candidate"]) == (r["run"], r["generation"], r["candidate"])
        ]
        assert [e["episode_seed"] for e in mine] == want
        assert np.isclose(np.mean([e["fitness"] for e in mine]), r["retest_mean"])


def test_results_are_listed_in_the_validation_checksums_and_read_back(selected):
    val, sel, _ = selected
    assert integrity.verify(val) == []
    listed = integrity.listed(val)
    for rel in (selection.SETTINGS_FILE, selection.EPISODES, selection.SUMMARY_CSV, selection.SUMMARY_MD):
        assert rel in listed
    back = read_selection(val)
    assert (back.training_pick, back.reeval_pick) == (sel.training_pick, sel.reeval_pick)
    assert [r["retest_mean"] for r in back.rows] == pytest.approx([r["retest_mean"] for r in sel.rows])
    settings = json.loads((val / selection.SETTINGS_FILE).read_text())
    assert settings["seed"] == SEED and settings["reps"] == REPS and settings["task"]["duration"] == DURATION


def test_resume_skips_finished_runs_and_rewrites_nothing_it_had(runs, selected):
    val, sel, _ = selected
    before = snapshot(val)
    lines = []
    again = reevaluate(RunDirectory.open(runs), val, reps=REPS, seed=SEED, duration=DURATION, echo=lines.append)
    assert sum("done earlier, skipped" in line for line in lines) == 2
    assert snapshot(val) == before and again.reeval_pick == sel.reeval_pick


@pytest.mark.parametrize("change", [{"reps": REPS + 1}, {"seed": SEED + 1}, {"duration": DURATION + 1}, {"top": 3}])
def test_other_settings_on_a_folder_with_results_are_refused(runs, selected, change):
    val, _, _ = selected
    before = snapshot(val)
    settings = {"reps": REPS, "seed": SEED, "duration": DURATION, **change}
    with pytest.raises(UserError, match="other settings"):
        reevaluate(RunDirectory.open(runs), val, echo=lambda _: None, **settings)
    assert snapshot(val) == before


def test_a_changed_result_file_is_refused_before_it_is_read(runs, selected, tmp_path):
    val = tmp_path / "validation"
    shutil.copytree(selected[0], val)
    path = val / selection.EPISODES
    path.write_text(path.read_text().replace(",0.", ",1.", 1))
    with pytest.raises(UserError, match="changed after hetswarm wrote it"):
        reevaluate(RunDirectory.open(runs), val, reps=REPS, seed=SEED, duration=DURATION, echo=lambda _: None)


# --- the command line, the validation manifest, the report and `check` ----------------------


def test_bad_select_is_one_error_line_naming_the_valid_ones(runs, capsys, tmp_path):
    for argv in (
        ["validate", str(runs), "--select", "best", "--out", str(tmp_path / "v")],
        ["reproduce", "--scale", "smoke", "--select", "best", "--out", str(tmp_path / "r")],
    ):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2 and err.count("\n") == 1 and err.startswith("error: ")
        assert "'best'" in err and "training, reeval" in err
    assert not (tmp_path / "v").exists() and not (tmp_path / "r").exists()


def test_reeval_with_a_controller_file_has_no_candidates(runs, capsys, tmp_path):
    code, _, err = run_cli(
        capsys,
        "validate",
        str(runs),
        "--controller",
        str(runs / "best.json"),
        "--select",
        "reeval",
        "--out",
        str(tmp_path / "v"),
    )
    assert code == 2 and err.count("\n") == 1 and "no" in err and "re-evaluate" in err
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("bad", ["0", "100001"])
def test_reeval_reps_are_bounded(runs, capsys, tmp_path, bad):
    code, _, err = run_cli(capsys, "validate", str(runs), "--reeval-reps", bad, "--out", str(tmp_path / "v"))
    assert code == 2 and err.count("\n") == 1 and "--reeval-reps" in err
    code, _, err = run_cli(capsys, "reproduce", "--scale", "smoke", "--reeval-reps", bad, "--out", str(tmp_path / "r"))
    assert code == 2 and err.count("\n") == 1 and "--reeval-reps" in err
    assert not (tmp_path / "v").exists() and not (tmp_path / "r").exists()


@pytest.fixture(scope="module")
def validated(runs, tmp_path_factory):
    """`hetswarm validate --select reeval --only retest` on a copy of the runs, then its report."""
    out = tmp_path_factory.mktemp("cli") / "exp"
    shutil.copytree(runs, out)
    argv = ["validate", str(out), "--select", "reeval", "--only", "retest", "--reps", "1", "--duration", str(DURATION)]
    try:
        main([*argv, "--reeval-reps", str(REPS), "--seed", str(SEED), "--quiet"])
    except SystemExit as exc:
        assert not exc.code
    return out


def test_validate_records_the_selection_mode_and_the_reeval_pick(validated):
    out = validated
    manifest = json.loads((out / "validation" / "manifest.json").read_text())
    sel = read_selection(out / "validation")
    assert manifest["select"] == "reeval"
    c = manifest["controller"]
    assert (c["run"], c["generation"], c["candidate"]) == sel.reeval_pick


def test_another_pick_than_the_validated_one_is_refused(runs, validated):
    out = validated
    val = out / "validation"
    sel = read_selection(val)
    other = next(r for r in sel.rows if (r["run"], r["generation"], r["candidate"]) != sel.reeval_pick)
    config = rundir.saved_config(out)
    networks, history = rundir.open_run(out, config, other["run"])
    ctrl = SavedController(
        history.genomes[other["generation"], other["candidate"]],
        networks,
        0.0,
        other["run"],
        other["generation"],
        other["candidate"],
        config.to_task(),
    )
    with pytest.raises(UserError, match="--select reeval to resume it"):
        selection.check_pick(val, ctrl, "training")


def test_report_shows_which_controller_is_validated(validated, capsys):
    out = validated
    code, _, err = run_cli(capsys, "report", str(out))
    assert code == 0, err
    md = (out / "report.md").read_text()
    assert "## Which controller is validated" in md
    section = md.split("## Which controller is validated")[1].split("\n## ")[0]
    assert "training pick" in section and "reeval pick" in section and "**yes**" in section
    assert f"(N = {REPS})" in section and "selection bias" in section


def test_check_verifies_the_selection(validated, capsys, tmp_path):
    out = tmp_path / "exp"
    shutil.copytree(validated, out)
    code, text, err = run_cli(capsys, "check", str(out))
    assert code == 0 and "intact" in text, err
    (out / "validation" / selection.SUMMARY_CSV).write_text("run\n")
    code, text, err = run_cli(capsys, "check", str(out))
    assert code == 2 and "summary.csv" in text
