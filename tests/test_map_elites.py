"""`[optimiser] kind = "map-elites"` (docs/optimisers.md): options, the archive file, replay, plot archive, validate --elite."""

from __future__ import annotations

import copy
import json
import re
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from conftest import run_cli
from hetswarm import integrity
from hetswarm.config import load_config
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers, run_experiment, rundir
from hetswarm.evolve.archive import elite_controller, parse_cell
from hetswarm.evolve.directory import RunDirectory
from hetswarm.evolve.optimisers import map_elites
from hetswarm.evolve.optimisers.base import replay
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE
from hetswarm.io import load_npz
from hetswarm.report.archive_figure import plot_archive, projection
from hetswarm.report.evolution_figure import evolution_curves

SMOKE = tomllib.loads((resources.files("hetswarm") / "presets" / "smoke.toml").read_text(encoding="utf-8"))
TINY = {"kind": "map-elites", "popsize": 8, "reps": 1, "generations": 3}


def archive_of(out, run: int):
    """Run `run`'s archive in the run directory `out`, opened (and verified) afresh."""
    return RunDirectory.open(out).run(run).archive


def qd_toml(folder: Path, name: str = "qd", runs: int = 1, **optimiser) -> Path:
    """The smoke preset with a tiny [optimiser] of kind map-elites (20 s episodes) as a TOML file."""
    raw = copy.deepcopy(SMOKE)
    raw.update(name=name, runs=runs)
    raw["task"]["duration"] = 20.0
    raw["optimiser"] = {**TINY, **optimiser}
    path = Path(folder) / f"{name}.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    return path


def qd_config(folder: Path, overrides: dict | None = None, **optimiser):
    return load_config(qd_toml(folder, **optimiser), overrides)


# ---- options ------------------------------------------------------------------------------------


def test_default_descriptors_are_the_order_and_each_groups_light(tmp_path):
    """By default the mean order Φ and the mean light of groups 0 and 1, 10 bins over [0, 1]
    each; with K = 1 the order and group 0's light."""
    opt = qd_config(tmp_path).optimiser
    assert opt.descriptors == ["order", "light_g0", "light_g1"]
    assert opt.cells == [10, 10, 10] and opt.ranges == [[0.0, 1.0]] * 3
    assert (opt.emitter, opt.emitters, opt.sigma) == ("gaussian", 1, 0.5)
    one = qd_config(tmp_path, {"n_groups": 1}).optimiser
    assert one.descriptors == ["order", "light_g0"] and one.cells == [10, 10]
    assert optimisers.measures(qd_config(tmp_path)) == ("order", "light_g0", "light_g1")


def test_a_descriptor_of_a_group_without_robots_is_refused_before_any_work(tmp_path, capsys):
    """A group with no robots has no group light or order (SPEC §6): its measure would be NaN in every
    episode, so the config names it at load time, and `evolve` leaves no folder behind."""
    path = qd_toml(tmp_path)
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    raw["task"]["counts"] = [raw["task"]["n_robots"], 0]
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    with pytest.raises(UserError, match=r"'light_g1' measures group 1.*without robots"):
        load_config(path)
    code, _, err = run_cli(capsys, "evolve", str(path), "--quiet", "--out", str(tmp_path / "run"))
    assert code == 2 and "without robots" in err
    assert not (tmp_path / "run").exists()


def test_the_config_of_a_map_elites_run_survives_its_toml(tmp_path):
    """config.toml holds every option, the defaults filled in: reading it back gives the same settings."""
    config = qd_config(tmp_path, emitter="cma-me", emitters=2, descriptors=["order", "fitness_g1"])
    path = tmp_path / "back.toml"
    path.write_text(config.to_toml(), encoding="utf-8")
    assert load_config(path).settings() == config.settings()
    assert "CMA-ME (pyribs 0.12" in optimisers.label(config) and "cma-me emitter ×2" in optimisers.label(config)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"optimiser.descriptors": ["order", "light_g2"]}, "unknown episode measure 'light_g2' for 2 group(s); valid:"),
        ({"optimiser.descriptors": ["order", "order"]}, "name one measure twice"),
        ({"optimiser.cells": [10, 10]}, "cells has 2 entries but there are 3 descriptors"),
        ({"optimiser.ranges": [[0.0, 1.0]]}, "ranges has 1 entries but there are 3 descriptors"),
        ({"optimiser.ranges": [[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]}, "finite low < high"),
        ({"optimiser.cells": [10, 0, 10]}, "cells must be whole numbers of bins from 1 to 10,000"),
        ({"optimiser.emitters": 3}, "popsize 8 is not divisible by emitters 3"),
        ({"optimiser.emitter": "cma-es"}, "'gaussian', 'iso-line' or 'cma-me'"),
        ({"optimiser.sigma0": 1.0}, "unknown key 'optimiser.sigma0' for optimiser kind 'map-elites'; valid: kind,"),
        ({"optimiser.cells": [10_000, 10_000, 10]}, "MAP-Elites grid of 1,000,000,000 cells"),
    ],
)
def test_bad_options_are_one_line_naming_the_setting_and_the_valid_values(tmp_path, overrides, message):
    """An unknown descriptor, a grid that does not fit the descriptors, λ not a multiple of the
    emitters, an unknown emitter or an option of another kind: one UserError when the config is loaded."""
    with pytest.raises(UserError) as info:
        qd_config(tmp_path, overrides)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_preset_takes_any_kind_and_an_option_of_another_kind_lists_the_kinds_options():
    """The presets set only what every kind shares, so `--optimiser map-elites` works on them; an option of
    another kind (CMA-ES's sigma0) is refused with the options map-elites has."""
    assert load_config("smoke", {"optimiser.kind": "map-elites"}).optimiser.kind == "map-elites"
    with pytest.raises(UserError, match="for optimiser kind 'map-elites'; valid: kind, popsize, .*descriptors, cells"):
        load_config("smoke", {"optimiser.kind": "map-elites", "optimiser.sigma0": 1.0})


def test_without_pyribs_evolving_is_one_line_naming_the_extra_and_reading_is_not(tmp_path, monkeypatch):
    """pyribs is the optional extra hetswarm[qd]: evolving needs it (one line saying how to
    install it), loading the config (and so a finished run directory) does not."""
    monkeypatch.setitem(sys.modules, "ribs", None)  # `import ribs` raises ImportError
    config = qd_config(tmp_path)
    with pytest.raises(UserError, match=r"needs pyribs, an optional extra: pip install 'hetswarm\[qd\]'"):
        optimisers.check(config)
    with pytest.raises(UserError, match="optional extra"):
        optimisers.create(config, 0)


# ---- a short evolution ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def evolved(tmp_path_factory):
    """2 runs × 3 generations × 8 candidates × 1 episode of 20 s, and the live optimisers at the end."""
    folder = tmp_path_factory.mktemp("qd")
    config = load_config(qd_toml(folder, runs=2))
    live = {}
    create = map_elites.create

    def keep(config, run):
        live[run] = create(config, run)
        return live[run]

    map_elites.create = keep  # the registry holds the module: its create is looked up at each call
    try:
        run_experiment(config, folder / "run", quiet=True)
    finally:
        map_elites.create = create
    return config, folder / "run", live


def test_the_archive_file_at_the_last_generation_is_the_live_pyribs_archive(evolved):
    """archive.npz's last generation holds exactly pyribs' archive: per cell the genome,
    fitness and descriptors of its elite, and pyribs' coverage, QD-score and best."""
    config, out, live = evolved
    for run in range(2):
        arch = archive_of(out, run)
        data = live[run].grid.data()
        cells = [tuple(int(i) for i in np.unravel_index(flat, arch.cells)) for flat in data["index"]]
        entries = arch.entries()
        assert sorted(entries) == sorted(cells)
        for k, cell in enumerate(cells):
            assert entries[cell].genome.tobytes() == data["solution"][k].tobytes()
            assert entries[cell].fitness == data["objective"][k]
            assert entries[cell].descriptors.tobytes() == data["measures"][k].tobytes()
        stats = live[run].grid.stats
        assert arch.coverage[-1] == stats.coverage and arch.best[-1] == stats.obj_max
        assert arch.qd_score[-1] == pytest.approx(stats.qd_score, rel=1e-12)
        assert arch.generations == 3 and arch.descriptors == ("order", "light_g0", "light_g1")


def test_the_archive_only_improves_from_one_generation_to_the_next(evolved):
    """MAP-Elites: a cell once filled stays filled, and its elite's fitness never decreases."""
    _, out, _ = evolved
    arch = archive_of(out, 0)
    grids = [arch.fitness_grid(g) for g in range(arch.generations)]
    for before, after in zip(grids, grids[1:]):
        filled = ~np.isnan(before)
        assert np.all(~np.isnan(after[filled])) and np.all(after[filled] >= before[filled])
    assert np.all(np.diff(arch.coverage) >= 0) and np.all(np.diff(arch.best) >= 0)
    assert arch.best[-1] == rundir.load_history(rundir.run_path(out, 0) / rundir.HISTORY, evolved[0]).best()[2]


def test_replaying_the_history_rebuilds_the_archive_and_the_next_ask_bit_for_bit(evolved):
    """§7 resume: a fresh optimiser told the recorded generations again asks the same genomes, writes
    the same archive.npz, and asks next what the uninterrupted optimiser asks next."""
    config, out, live = evolved
    _, history = rundir.open_run(out, config, 0)
    fresh = optimisers.create(config, 0)
    fresh.resume(history, rundir.optimiser_files(out, 0), "test")
    assert fresh.state_files(history)[ARCHIVE] == (rundir.run_path(out, 0) / ARCHIVE).read_bytes()
    assert fresh.ask().tobytes() == live[0].ask().tobytes()


def test_a_history_the_optimiser_does_not_reproduce_is_refused(evolved):
    config, out, _ = evolved
    _, history = rundir.open_run(out, config, 1)  # run 1's record, replayed by run 0's optimiser
    with pytest.raises(UserError, match="replaying generation 0 gives other genomes"):
        replay(optimisers.create(config, 0), history, "test")


@pytest.mark.parametrize("emitter", ["iso-line", "cma-me"])
def test_every_emitter_is_deterministic_given_its_seed(tmp_path, emitter):
    """§9: two optimisers of the same run, told the same, ask the same; another run asks otherwise."""
    config = qd_config(tmp_path, emitter=emitter, emitters=2)
    a, b, other = optimisers.create(config, 0), optimisers.create(config, 0), optimisers.create(config, 1)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x, y, z = a.ask(), b.ask(), other.ask()
        assert x.tobytes() == y.tobytes() and x.tobytes() != z.tobytes()
        assert x.shape == (8, config.genome_length) and np.all(np.abs(x) <= 5.0)
        fitness, measures = rng.random(8), rng.random((8, 3))
        for opt in (a, b, other):
            opt.tell(fitness, measures)


@pytest.mark.parametrize("kind", list(optimisers.KINDS))
def test_every_registered_kind_resumes_from_its_record_bit_for_bit(tmp_path, kind):
    """§7 for every optimiser kind: a fresh optimiser resumed from two recorded generations (and the
    files its state_files wrote) asks next what the uninterrupted one asks next."""
    raw = copy.deepcopy(SMOKE)
    raw["optimiser"] = {"kind": kind, "popsize": 8, "reps": 1, "generations": 3}
    path = tmp_path / "kind.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    config = load_config(path)
    live, history, rng = optimisers.create(config, 0), rundir.History.empty(config), np.random.default_rng(1)
    for _ in range(2):
        genomes = live.ask()
        fitness = rng.random((8, 1))
        descriptors = rng.random((8, len(live.measures))) if live.measures else None
        live.tell(np.median(fitness, axis=1), descriptors)
        history = history.append(genomes, fitness, np.median(fitness, axis=1), descriptors)
    saved = {name: load_npz_bytes(data) for name, data in live.state_files(history).items()}
    fresh = optimisers.create(config, 0)
    fresh.resume(history, saved, "test")
    assert fresh.state_files(history) == live.state_files(history)
    assert fresh.ask().tobytes() == live.ask().tobytes()


def load_npz_bytes(data: bytes) -> dict[str, np.ndarray]:
    import io

    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {name: npz[name] for name in npz.files}


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("coverage"), "it lacks coverage"),
        (lambda d: d.update(popsize=np.int64(9)), "it is not the archive of this history"),
        (lambda d: d.update(row=d["row"] + 10**6), "its insertion log points outside the grid or the history"),
        (lambda d: d.update(cell=-d["cell"] - 1), "its insertion log points outside"),
        (lambda d: d.update(generation=d["generation"][::-1].copy()), "its insertion log points outside"),
        (lambda d: d.update(best=d["best"][:1]), "its statistics do not cover the history's 3 generations"),
        (lambda d: d.update(ranges=d["ranges"][:1]), "its grid (descriptors, cells, ranges) is malformed"),
    ],
)
def test_a_damaged_archive_file_is_one_line_naming_what_is_wrong(evolved, change, message):
    """Integrity behind the checksums: archive.npz's arrays are checked against the history they point into."""
    from hetswarm.evolve.optimisers.qd_archive import read_archive

    config, out, _ = evolved
    _, history = rundir.open_run(out, config, 0)
    data = load_npz(rundir.run_path(out, 0) / ARCHIVE)
    change(data)
    with pytest.raises(UserError, match=re.escape(f"archive.npz is corrupted: {message}")):
        read_archive(data, history, "archive.npz")


# ---- plot archive, plot evolution ---------------------------------------------------------------


def test_plot_archive_writes_the_heat_map_as_png_and_pdf(evolved, tmp_path, capsys):
    """`hetswarm plot archive RUNS_DIR` writes STEM.png and STEM.pdf."""
    _, out, _ = evolved
    code, stdout, err = run_cli(capsys, "plot", "archive", str(out), "--out", str(tmp_path / "a"), "--generation", "1")
    assert code == 0, err
    assert stdout.split() == [str(tmp_path / "a.png"), str(tmp_path / "a.pdf")]
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "a.pdf").read_bytes()[:4] == b"%PDF"
    paths = plot_archive(RunDirectory.open(out), tmp_path / "b", run=1)
    assert all(p.is_file() for p in paths)


def test_a_pair_panel_is_the_best_elite_over_the_other_descriptor():
    grid = np.full((2, 3, 4), np.nan)
    grid[1, 2, 0], grid[1, 2, 3], grid[0, 0, 1] = 0.2, 0.5, 0.1
    assert np.array_equal(projection(grid, 0, 1), [[0.1, np.nan, np.nan], [np.nan, np.nan, 0.5]], equal_nan=True)
    assert projection(grid, 2, 0).shape == (4, 2) and projection(grid, 2, 0)[3, 1] == 0.5


def test_plot_archive_and_elite_refuse_a_run_directory_of_another_kind(tmp_path, capsys):
    """A run directory of kind cma has no archive: one line naming its kind, exit 2."""
    cma = tmp_path / "cma"
    cma.mkdir()
    integrity.write_file(cma, "config.toml", load_config("smoke").to_toml().encode("utf-8"))
    for argv in (["plot", "archive", str(cma)], ["validate", str(cma), "--elite", "best"]):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2 and err.strip().splitlines() == [
            f"error: '{cma}' has no archive: it was evolved with kind 'cma'"
        ], err


def test_plot_evolution_of_map_elites_adds_coverage_and_qd_score(evolved, tmp_path):
    """For a kind with an archive the figure's numbers include coverage and QD-score per generation."""
    _, out, _ = evolved
    curves = evolution_curves(RunDirectory.open(out))
    mean_coverage = (archive_of(out, 0).coverage + archive_of(out, 1).coverage) / 2
    assert np.allclose(curves["coverage"], mean_coverage) and curves["qd_score"].shape == (3,)
    code = run_cli_code(["plot", "evolution", str(out), "--out", str(tmp_path / "evo")])
    assert code == 0 and (tmp_path / "evo.png").is_file()


def test_plot_evolution_of_cma_keeps_its_two_panels(tmp_path):
    """The evolution strategies' figure is unchanged: no archive numbers for kind cma."""
    config = load_config("smoke", {"n_robots": 6, "duration": 10.0, "popsize": 4, "generations": 2, "reps": 1})
    run_experiment(config, tmp_path / "cma", quiet=True)
    curves = evolution_curves(RunDirectory.open(tmp_path / "cma"))
    assert "coverage" not in curves and "qd_score" not in curves and curves["mean"].shape == (2,)


def run_cli_code(argv) -> int:
    from hetswarm.cli import main

    try:
        main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


# ---- validate --elite -----------------------------------------------------------------------------


def test_elite_picks_the_cells_elite_of_the_run_where_it_is_best(evolved):
    """`--elite CELL` validates that cell's elite, from the run whose elite there is best
    (or from --run R); `best` is the best elite of all, the training pick."""
    config, out, _ = evolved
    archives = [archive_of(out, r) for r in range(2)]
    cell = next(iter(archives[0].entries()))
    text = ",".join(map(str, cell))
    ctrl, chosen = elite_controller(RunDirectory.open(out), text)
    holders = {r: a.elite(cell) for r, a in enumerate(archives) if a.elite(cell) is not None}
    best_run = max(holders, key=lambda r: (holders[r].fitness, -r))
    elite = holders[best_run]
    assert chosen == cell and (ctrl.run, ctrl.generation, ctrl.candidate) == (
        best_run,
        elite.generation,
        elite.candidate,
    )
    assert ctrl.genome.tobytes() == elite.genome.tobytes() and ctrl.fitness == elite.fitness
    _, history = rundir.open_run(out, config, best_run)
    assert ctrl.genome.tobytes() == history.genomes[elite.generation, elite.candidate].tobytes()
    ctrl0, _ = elite_controller(RunDirectory.open(out), text, run=0)
    assert ctrl0.run == 0 and ctrl0.genome.tobytes() == archives[0].elite(cell).genome.tobytes()
    best, _ = elite_controller(RunDirectory.open(out), "best")
    overall = json.loads((out / "best.json").read_text())
    assert best.fitness == overall["fitness"] and best.genome.tolist() == overall["genome"]


def test_a_cell_is_one_bin_index_per_descriptor_or_best():
    assert parse_cell(" 3, 7,2 ", (10, 10, 10), ("a", "b", "c")) == (3, 7, 2)
    assert parse_cell("best", (10, 10), ("a", "b")) is None


def test_bad_elites_are_one_line_exit_2_and_write_nothing(evolved, capsys):
    """A wrong count of indices, an index outside the grid, an empty cell, a run that is not
    one, or --elite with --controller or --select reeval: exit 2, one line, nothing written."""
    _, out, _ = evolved
    filled = set(archive_of(out, 0).entries()) | set(archive_of(out, 1).entries())
    empty = next((i, j, k) for i in range(10) for j in range(10) for k in range(10) if (i, j, k) not in filled)
    cases = [
        (["--elite", "1,2"], "gives 2 cell indices but the archive has 3 descriptors (order, light_g0, light_g1)"),
        (["--elite", "1,2,10"], "cell index 10 of light_g1 is outside 0 to 9"),
        (["--elite", "a,b,c"], "one cell index per descriptor like 5,5,5, or best"),
        (["--elite", ",".join(map(str, empty))], "is empty in the final archive of every finished run"),
        (["--elite", "best", "--run", "2"], "--run 2 is not a run of"),
        (["--elite", "best", "--controller", str(out / "best.json")], "drop one of the two options"),
        (["--elite", "best", "--select", "reeval"], "--select reeval"),
        (["--run", "0"], "--run chooses the archive of --elite"),
    ]
    before = sorted(p for p in out.rglob("*"))
    for extra, message in cases:
        code, _, err = run_cli(capsys, "validate", str(out), *extra)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and message in lines[0], (extra, err)
    assert sorted(p for p in out.rglob("*")) == before and not (out / "validation").exists()


@pytest.mark.slow
def test_resuming_a_validation_with_another_elite_is_refused(evolved, tmp_path, capsys):
    """A validation directory records the controller it validated (controller_sha256) and the
    --elite cell; another elite on it is refused like other mismatched settings."""
    _, out, _ = evolved
    cells = sorted(archive_of(out, 0).entries())
    target = tmp_path / "val"
    common = ["--only", "retest", "--reps", "1", "--duration", "2", "--run", "0", "--out", str(target), "-q"]
    code, _, err = run_cli(capsys, "validate", str(out), "--elite", ",".join(map(str, cells[0])), *common)
    assert code == 0, err
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["elite"] == ",".join(map(str, cells[0]))
    code, _, err = run_cli(capsys, "validate", str(out), "--elite", ",".join(map(str, cells[1])), *common)
    assert code == 2 and "holds a validation with other settings (controller_sha256 differ)" in err, err


def test_the_report_names_the_optimiser_the_elite_and_shows_the_archive(evolved, tmp_path, capsys):
    """The report of a map-elites run names its optimiser and the validated elite, and draws the archive."""
    import shutil

    _, out, _ = evolved
    run = tmp_path / "run"
    shutil.copytree(out, run)
    code, _, err = run_cli(capsys, "validate", str(run), "--elite", "best", "--reps", "2", "--duration", "2", "-q")
    assert code == 0, err
    assert run_cli(capsys, "report", str(run))[0] == 0
    md = (run / "report.md").read_text()
    assert "- Optimiser: MAP-Elites (pyribs " in md and '`[optimiser] kind = "map-elites"`' in md
    assert "the elite `--elite best` of the archive" in md
    assert "](validation/figures/archive.png)" in md and (run / "validation/figures/archive.png").is_file()
    # docs/architecture.md: from `hetswarm report DIR` to the last figure, each directory is opened (and
    # verified) once, the config parsed once, and no run's reservoirs are drawn to find its history
    from hetswarm.evolve import directory as run_directory
    from hetswarm.experiments.validation_dir import ValidationDirectory
    from hetswarm.model import controllers

    calls = {"open": 0, "read": 0, "config": 0, "verify": 0, "draw": 0}

    def counted(name, real):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return real(*args, **kwargs)

        return wrapper

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RunDirectory, "open", classmethod(counted("open", RunDirectory.open.__func__)))
        mp.setattr(ValidationDirectory, "read", classmethod(counted("read", ValidationDirectory.read.__func__)))
        mp.setattr(run_directory, "saved_config", counted("config", run_directory.saved_config))
        mp.setattr(integrity, "require", counted("verify", integrity.require))
        mp.setattr(rundir, "run_networks", counted("draw", rundir.run_networks))
        mp.setattr(controllers, "draw_networks", counted("draw", controllers.draw_networks))
        assert run_cli(capsys, "report", str(run))[0] == 0
    assert calls == {"open": 1, "read": 1, "config": 1, "verify": 1, "draw": 0}, calls
