"""`validate --sizes`: the scalability experiment (SPEC §8.5) at any swarm sizes, its seeds (§9),
its spawn box (§2), the manifest rule for resuming, the aggregate (§8.7) and the figure."""

import json
import math

import numpy as np
import pytest

import hetswarm as h
from hetswarm import integrity, limits
from hetswarm.cli import main
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments.registry import EXPERIMENTS, SWARM_SIZES, check_sizes, parse_sizes, size_config
from hetswarm.experiments.tidy import read_rows
from hetswarm.experiments.validate import Validation, run_validation
from hetswarm.experiments.validation_settings import check_resumable
from hetswarm.model.spawn import spawn_box_side
from hetswarm.seeds import generator
from hetswarm.sim.batch import initial_states

TASK = {"arena": "circle", "n_robots": 20, "counts": [10, 10], "r_dist": 1.0, "duration": 3.0}
REGS = {"paper": h.regulator_preset("paper")}


def controller(task=None):
    res = h.draw_reservoirs(generator(1), 2)
    return SavedController(
        generator(2).uniform(-1, 1, res.genome_length),
        res,
        fitness=0.3,
        run=0,
        generation=2,
        candidate=1,
        task=task or h.Task.from_dict(TASK),
    )


def _cli(args, capsys):
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def sized(tmp_path_factory):
    """`validate --sizes 30,10 --reps 2 --duration 5 --only scalability,aggregate` on a controller file
    (the paper's regulator: no ratio grid to derive one from); the aggregate brings robustness in."""
    root = tmp_path_factory.mktemp("sizes")
    controller().save(root / "c.json")
    args = ["validate", str(root), "--controller", str(root / "c.json"), "--sizes", "30,10", "--reps", "2"]
    args += ["--duration", "5", "--only", "scalability,aggregate", "--regulator", "paper", "--quiet"]
    main(args)
    return root, root / "validation", args


# ---- parsing ----------------------------------------------------------------------------------
def test_sizes_default_to_the_papers_and_run_ascending():
    """§8.5: N ∈ {10, 20, 50} by default; given sizes run in ascending order, whatever order they came in."""
    assert parse_sizes(None) == check_sizes(None) == SWARM_SIZES == (10, 20, 50)
    assert parse_sizes("1000,10, 200 ,50,20") == (10, 20, 50, 200, 1000)
    assert parse_sizes(str(limits.MAX_ROBOTS)) == (limits.MAX_ROBOTS,)
    assert check_sizes([30, np.int64(10)]) == (10, 30)


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "an empty entry"),
        ("10,,20", "an empty entry"),
        ("10,", "an empty entry"),
        ("ten", "'ten'"),
        ("1.5", "'1.5'"),
        ("-5", "'-5'"),
        ("0", "positive integer"),
        ("10,20,10", "10 more than once"),
        (str(limits.MAX_ROBOTS + 1), f"≤ {limits.MAX_ROBOTS:,}"),
    ],
)
def test_bad_sizes_are_one_line_exit_2_and_nothing_written(tmp_path, capsys, text, words):
    """Bad input: not integers, empty, 0 or negative, twice, above MAX_ROBOTS; refused before anything is written."""
    controller().save(tmp_path / "c.json")
    code, _, err = _cli(["validate", str(tmp_path), "--controller", str(tmp_path / "c.json"), "--sizes", text], capsys)
    assert code == 2 and err.startswith("error: --sizes") and err.count("\n") == 1 and words in err
    assert "Traceback" not in err and not (tmp_path / "validation").exists()


@pytest.mark.parametrize("sizes", [[], [10, 10], [0], [10.0], "10,20", [True]])
def test_bad_sizes_through_the_api_are_refused_before_writing(tmp_path, sizes):
    """Bad input: `run_validation(sizes=…)` checks them as the CLI does, before its first file."""
    with pytest.raises(UserError, match="--sizes"):
        run_validation(controller(), tmp_path / "v", reps=2, sizes=sizes, echo=lambda _: None)
    assert not (tmp_path / "v").exists()


def test_reproduce_refuses_bad_sizes_before_evolving(tmp_path, capsys):
    """Bad input: `reproduce --sizes` is checked before its evolution stage writes anything."""
    code, _, err = _cli(["reproduce", "--scale", "smoke", "--out", str(tmp_path / "r"), "--sizes", "5,x"], capsys)
    assert code == 2 and err.count("\n") == 1 and "--sizes" in err
    assert not (tmp_path / "r").exists()


# ---- conditions, seeds and spawns -------------------------------------------------------------
def test_conditions_for_sizes_10_and_30():
    """§8.5: per size N the training arena, counts N/2 : N/2 (split as today) and every regulator."""
    conds = EXPERIMENTS["scalability"].conditions(h.Task(), REGS, sizes=(10, 30))
    assert [c.name for c in conds] == [
        "circle|N=10|r_dist=1|5:5",
        "circle|N=10|r_dist=1|adaptive[paper,5s]",
        "circle|N=30|r_dist=1|15:15",
        "circle|N=30|r_dist=1|adaptive[paper,5s]",
    ]
    assert [(c.n_robots, c.counts, c.controller) for c in conds] == [
        (10, (5, 5), "fixed"),
        (10, (5, 5), "adaptive"),
        (30, (15, 15), "fixed"),
        (30, (15, 15), "adaptive"),
    ]
    assert {c.arena for c in conds} == {"circle"} and {c.r_dist for c in conds} == {1.0}
    odd = EXPERIMENTS["scalability"].conditions(h.Task(), REGS, sizes=(15,))
    assert odd[0].counts == (8, 7) and odd[0].name == "circle|N=15|r_dist=1|8:7"


def test_a_sizes_seeds_do_not_depend_on_the_other_sizes():
    """§9: the configuration index keys the spawn seeds by N (the paper's sizes keep 0, 1, 2), so a size's
    episodes are the same whichever other sizes run beside it; fixed and adaptive share it (paired)."""
    build = EXPERIMENTS["scalability"].conditions
    assert [size_config(n) for n in SWARM_SIZES] == [0, 1, 2]
    default = {c.n_robots: c.config for c in build(h.Task(), REGS)}
    assert default == {10: 0, 20: 1, 50: 2}
    alone = {c.n_robots: c.config for c in build(h.Task(), REGS, sizes=(20, 30))}
    more = {c.n_robots: c.config for c in build(h.Task(), REGS, sizes=(10, 20, 30, 200, 1000))}
    assert alone[20] == more[20] == 1 and alone[30] == more[30]
    assert len(set(more.values())) == len(more)  # every size its own seeds
    conds = build(h.Task(), REGS, sizes=(10, 30))
    assert len({c.config for c in conds if c.n_robots == 30}) == 1


def test_the_spawn_box_grows_with_the_root_of_n(tmp_path):
    """§2: the robots of a size-N condition spawn in a square of side 3 · max(1, √(N/20)) m."""
    val = Validation(controller(), tmp_path / "v", reps=2, regulator="paper", sizes=(10, 200), echo=lambda _: None)
    for cond in val.conditions("scalability", REGS)[::2]:
        task = val._task(cond)
        assert task.n_robots == cond.n_robots and task.counts == cond.counts
        side = spawn_box_side(cond.n_robots)
        assert side == pytest.approx(3.0 * max(1.0, math.sqrt(cond.n_robots / 20)))
        positions, _ = initial_states(task, val.seeds(cond))  # what the batch runs, from the episode seeds
        extent = positions.max(axis=1) - positions.min(axis=1)  # (episodes, 2)
        assert np.all(extent <= side)
        if cond.n_robots == 200:  # 200 robots fill their 9.5 m box, well past the 3 m of 20 robots
            assert np.all(extent > 0.9 * side) and side > 9.0
    assert spawn_box_side(200) == pytest.approx(3.0 * math.sqrt(10.0))


def test_the_released_spawn_places_big_swarms_the_papers_way(tmp_path):
    """§2, docs/fidelity.md: above what the whole-set spawn can place, a condition runs the paper's spawn."""
    ctrl = controller(h.Task.from_dict(TASK).with_model("paper+spawn"))
    val = Validation(ctrl, tmp_path / "v", reps=2, regulator="paper", sizes=(10, 200), echo=lambda _: None)
    tasks = {c.n_robots: val._task(c) for c in val.conditions("scalability", {})}
    assert tasks[10].model == "paper+spawn" and tasks[200].model == "paper"


# ---- the run, the manifest and resuming ---------------------------------------------------------
def test_validate_sizes_end_to_end_writes_both_sizes_and_the_figure(sized):
    """§8.5: one CSV with every size's fixed and adaptive episodes; the summary and the figure show them."""
    _, out, _ = sized
    rows = read_rows(out / "scalability" / "episodes.csv")
    assert sorted({r["n_robots"] for r in rows}) == [10, 30]
    assert len(rows) == 2 * 2 * 2  # sizes × (fixed, adaptive paper) × repetitions
    assert {r["counts"] for r in rows if r["n_robots"] == 30} == {"15:15", "adaptive"}
    summary = (out / "scalability" / "summary.md").read_text()
    assert "N = 10" in summary and "N = 30" in summary
    assert summary.index("N = 10") < summary.index("N = 30")
    n30 = next(line for line in summary.splitlines() if "N = 30" in line)
    assert n30.rstrip(" |").endswith("–")  # no paper value for a size the paper did not run
    for ext in ("png", "pdf"):
        assert (out / "figures" / f"scalability.{ext}").stat().st_size > 0
    assert json.loads((out / "manifest.json").read_text())["sizes"] == [10, 30]
    assert integrity.verify(out) == []


def test_the_aggregate_pools_the_sizes_that_ran(sized):
    """§8.7: the scalability conditions that ran (here 2 sizes) and the 3 arenas, Bonferroni over those 5."""
    _, out, _ = sized
    summary = (out / "aggregate" / "summary.md").read_text()
    assert "p × 5 (Bonferroni)" in summary and "N = 30" in summary
    pooled = read_rows(out / "scalability" / "episodes.csv") + read_rows(out / "robustness" / "episodes.csv")
    assert f"n = {sum(r['controller'] == 'fixed' for r in pooled)} vs" in summary


def test_resuming_with_the_same_sizes_runs_nothing(sized, capsys):
    """Resume: the same --sizes (in any order) finds every condition done."""
    root, out, args = sized
    before = (out / "scalability" / "episodes.csv").read_bytes()
    again = [a if a != "30,10" else "10,30" for a in args if a != "--quiet"]
    code, printed, _ = _cli(again, capsys)
    assert code == 0 and printed.count("done earlier, skipped") == 4  # robustness: done, not needed again
    assert (out / "scalability" / "episodes.csv").read_bytes() == before


def test_resuming_with_other_sizes_is_refused_naming_the_setting(sized, capsys):
    """Resume: other sizes in a directory with results is one line naming `sizes`, exit 2, nothing changed."""
    root, out, args = sized
    # the lock file is no result: a refused command names itself in it while it checks (docs/reliability.md)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.name != ".lock"}
    other = [a if a != "30,10" else "10,20,30" for a in args]
    code, _, err = _cli(other, capsys)
    assert code == 2 and err.count("\n") == 1 and "(sizes differ)" in err
    code, _, err = _cli([a for a in args if a not in ("--sizes", "30,10")], capsys)  # the default: 10, 20, 50
    assert code == 2 and "(sizes differ)" in err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.name != ".lock"} == before
    training = h.Task.from_dict(TASK).replace(duration=5.0)
    with pytest.raises(UserError, match=r"\(sizes differ\)"):  # what `reproduce` and `--select` check first
        check_resumable(out, training, 2, 0, "paper", h.regulator_preset("paper"), (10, 20, 50))
    check_resumable(out, training, 2, 0, "paper", h.regulator_preset("paper"), (10, 30))


def test_a_manifest_without_sizes_means_the_papers(tmp_path):
    """§8.5: a validation written before --sizes existed ran N = 10, 20, 50: resumed with those, refused with others."""
    out = tmp_path / "v"
    settings = dict(reps=1, duration=1.0, regulator="paper", echo=lambda _: None)
    Validation(controller(), out, **settings).run("retest")
    old = json.loads((out / "manifest.json").read_text())
    del old["sizes"]
    integrity.write_file(out, "manifest.json", json.dumps(old).encode())
    Validation(controller(), out, **settings)  # no error: the paper's sizes
    Validation(controller(), out, sizes=(50, 10, 20), **settings)
    with pytest.raises(UserError, match=r"\(sizes differ\)"):
        Validation(controller(), out, sizes=(10, 20, 50, 200), **settings)
