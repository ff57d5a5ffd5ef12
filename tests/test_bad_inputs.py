"""Bad inputs, generated: every command answers exit 0, or exit 2 with one `error:` line (docs/reliability.md).

Command lines of simulate, bench, view, video and evolve with wrong types, huge, negative, NaN/inf
and empty values; TOML configs with wrong types, ranges, unknown keys, huge numbers, NaN/inf,
non-UTF-8 bytes and BOMs; and corrupted genome, reservoir, field, trace, controller and regulator
files. Each case runs in-process under an alarm (a hang fails it), must not raise out of
`hetswarm.cli.main` (a traceback), and must leave no temporary file and, on exit 2, no output.
Every valid case stays cheap (a few robots, ≤ 1 s episodes); the slow-marked variants run 10× as
many fresh random cases (CI runs them; `-m "not slow"` leaves them out).
"""

from __future__ import annotations

import collections
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import hetswarm as hs
from bad_inputs import (
    BENCH_BAD,
    CHEAP_CONFIG,
    EVOLVE,
    SIMULATE,
    VIDEO,
    VIEW,
    Workdir,
    assert_clean_answer,
    configs,
    damaged_arrays,
    damaged_bytes,
    fill,
    json_bytes,
    json_values,
    leftovers,
    options,
    run_guarded,
    toml_text,
)
from conftest import run_cli
from hetswarm import limits
from hetswarm.config import load_config
from hetswarm.controller import SavedController, save_networks
from hetswarm.experiments.regulator import load_regulator

COUNTS: collections.Counter = collections.Counter()  # (test, answer) → cases, for the report


@pytest.fixture(scope="module", autouse=True)
def _count_cases():
    """With HETSWARM_BAD_INPUT_COUNTS=FILE, write how many cases each test ran and how they ended."""
    yield
    if os.environ.get("HETSWARM_BAD_INPUT_COUNTS"):
        rows = {f"{test} {answer}": n for (test, answer), n in sorted(COUNTS.items())}
        Path(os.environ["HETSWARM_BAD_INPUT_COUNTS"]).write_text(json.dumps(rows, indent=1) + "\n")


def _tally(answer: str) -> None:
    event(answer)
    COUNTS[(os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0].split("::")[-1], answer)] += 1


SCALES = [pytest.param(1, id="default"), pytest.param(10, id="slow", marks=pytest.mark.slow)]


def fuzz(scale: int, examples: int):
    """hypothesis settings: `examples` × scale cases; the default run is derandomised (same cases each time)."""
    return settings(
        max_examples=examples * scale,
        deadline=None,
        database=None,
        derandomize=scale == 1,
        suppress_health_check=list(HealthCheck),
    )


def files_in(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


def check(capsys, argv, work: Path, seconds: float = 20.0) -> int:
    """One case: a clean answer, no temporary file left, and nothing written on exit 2."""
    before = files_in(work)
    argv = fill(argv, work)
    code, _, err = run_guarded(capsys, argv, seconds)
    assert_clean_answer(code, err, argv)
    assert not leftovers(work), (argv, leftovers(work))
    if code == 2:
        assert files_in(work) == before, (argv, files_in(work) - before)
    _tally(f"exit {code}")
    return code


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A small valid trace, genome, reservoirs, controller and regulator to corrupt."""
    folder = tmp_path_factory.mktemp("good")
    task = hs.Task(n_robots=4, counts=(2, 2), duration=2.0)
    res = hs.draw_reservoirs(np.random.default_rng(1), 2)
    genome = np.random.default_rng(2).uniform(-1, 1, res.genome_length)
    trace = hs.run_batch(task, res, genome, [3], trace=True).trace  # also compiles (or loads) the kernel
    hs.save_trace(folder / "trace.npz", trace)
    save_networks(folder / "res.npz", res)
    ctrl = SavedController(genome, res, fitness=0.3, run=0, generation=1, candidate=2, task=task)
    return {"folder": folder, "trace": trace, "genome": genome, "reservoirs": res, "controller": ctrl.to_json()}


# --- command lines --------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", SCALES)
def test_simulate_command_lines(scale, capsys, good):
    """simulate with generated flags: never a traceback or a hang, nothing half-written."""

    @fuzz(scale, 60)
    @given(options(SIMULATE))
    def case(argv):
        if "--duration" not in argv:
            argv += ["--duration", "0.5"]
        with Workdir() as work:
            # 60 s, not 20: a new --hidden or --controller compiles a kernel first (≈ 20–40 s on a busy
            # 2-core machine); a hang is still caught
            check(capsys, ["simulate", "--robots", "4", *argv], work, seconds=60)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_bench_bad_command_lines(scale, capsys):
    """bench with bad --repeats / --reference-steps / --threads: one line, exit 2, before any timing."""

    @fuzz(scale, 20)
    @given(options(BENCH_BAD, min_size=1))
    def case(argv):
        with Workdir() as work:
            assert check(capsys, ["bench", *argv], work, seconds=10) == 2

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_view_command_lines(scale, capsys, good):
    """view of a good trace with generated --episode, --title, --output and --max-mb."""
    trace = good["folder"] / "trace.npz"

    @fuzz(scale, 40)
    @given(options(VIEW))
    def case(argv):
        with Workdir() as work:
            if "--output" not in argv:
                argv += ["--output", "{work}/r.html"]
            check(capsys, ["view", trace, *argv], work)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_video_command_lines(scale, capsys, good):
    """video of a good trace with generated --fps, --speed, --size, --episode, --output, --max-mb."""
    trace = good["folder"] / "trace.npz"

    @fuzz(scale, 25)
    @given(options(VIDEO))
    def case(argv):
        with Workdir() as work:
            defaults = {"--output": "{work}/v.mp4", "--size": "64", "--speed": "20"}
            argv += [x for k, v in defaults.items() if k not in argv for x in (k, v)]
            check(capsys, ["video", trace, "--no-progress", *argv], work, seconds=30)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_evolve_command_lines(scale, capsys):
    """evolve of a cheap config with generated --generations, --popsize, --groups, --out, …"""

    @fuzz(scale, 30)
    @given(options(EVOLVE))
    def case(argv):
        with Workdir() as work:
            (work / "cheap.toml").write_text(toml_text(CHEAP_CONFIG))
            if "--out" not in argv:
                argv += ["--out", "{work}/run"]
            check(capsys, ["evolve", "{work}/cheap.toml", "--quiet", *argv], work, seconds=30)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_evolve_configs(scale, capsys):
    """evolve of generated TOML: types, ranges, unknown keys, huge numbers, NaN/inf, bad bytes, BOMs."""

    @fuzz(scale, 70)
    @given(configs())
    def case(data):
        with Workdir() as work:
            (work / "exp.toml").write_bytes(data)
            assume(_cheap_or_invalid(work / "exp.toml"))  # a truncated file falls back on the paper's settings
            # 90 s: a config of a new kind or size compiles first (numba's kernel, JAX for evosax), over 30 s
            # from a cold cache on a 2-core machine; a hang is still caught
            check(capsys, ["evolve", "{work}/exp.toml", "--quiet", "--out", "{work}/run"], work, seconds=90)

    case()


def _cheap_or_invalid(path: Path) -> bool:
    """A config that is refused, or one whose evolution costs at most 10⁶ robot-pair-periods."""
    try:
        config = load_config(path)
    except hs.UserError:
        return True
    opt = config.optimiser
    cost = config.runs * opt.generations * opt.popsize * opt.reps * config.to_task().n_steps * config.task.n_robots**2
    return cost <= 1e6


# --- corrupted files ------------------------------------------------------------------------------


def _npy_bytes(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return buf.getvalue()


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def genome_files(good):
    genome = good["genome"]
    valid_json = json_bytes({"genome": genome.tolist()})
    return st.one_of(
        st.tuples(st.just("g.json"), damaged_bytes(valid_json)),
        st.tuples(st.just("g.json"), json_values.map(json_bytes)),
        st.tuples(st.just("g.json"), json_values.map(lambda v: json_bytes({"genome": v}))),
        st.tuples(st.just("g.npy"), damaged_bytes(_npy_bytes(genome))),
        st.tuples(st.just("g.npy"), damaged_arrays({"g": genome}).map(lambda a: _npy_bytes(a.get("g", np.zeros(0))))),
        st.tuples(st.just("g.npy"), st.just(_npz_bytes({"g": genome}))),  # an .npz named .npy
    )


@pytest.mark.parametrize("scale", SCALES)
def test_genome_files(scale, capsys, good):
    """simulate --genome with corrupted .json / .npy genomes (wrong types, shapes, NaN, huge numbers)."""

    @fuzz(scale, 50)
    @given(genome_files(good))
    def case(file):
        name, data = file
        with Workdir() as work:
            (work / name).write_bytes(data)
            check(capsys, ["simulate", "--robots", "4", "--duration", "0.5", "--genome", f"{{work}}/{name}"], work)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_reservoir_files(scale, capsys, good):
    """simulate --reservoirs with corrupted .npz reservoirs (missing keys, dtypes, shapes, NaN)."""
    res = good["reservoirs"]
    arrays = {"w1": res.fixed["w1"], "w2": res.fixed["w2"]}
    files = st.one_of(damaged_bytes(_npz_bytes(arrays)), damaged_arrays(arrays).map(_npz_bytes))

    @fuzz(scale, 40)
    @given(files)
    def case(data):
        with Workdir() as work:
            (work / "res.npz").write_bytes(data)
            check(capsys, ["simulate", "--robots", "4", "--duration", "0.5", "--reservoirs", "{work}/res.npz"], work)

    case()


def _png_bytes(values: np.ndarray, mode: str) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    if mode == "L":
        Image.fromarray(values.astype(np.uint8), "L").save(buf, format="PNG")
    elif mode == "I;16":
        Image.fromarray(values.astype(np.uint16)).save(buf, format="PNG")
    else:  # a colour image is not a light field
        Image.fromarray(np.stack([values.astype(np.uint8)] * 3, axis=-1), "RGB").save(buf, format="PNG")
    return buf.getvalue()


@st.composite
def field_files(draw):
    rows, cols = draw(st.integers(1, 30)), draw(st.integers(1, 30))
    values = draw(st.sampled_from([0.0, 1.0, 255.0, 300.0, -1.0])) * np.ones((rows, cols))
    values[0, 0] = draw(st.sampled_from([0.0, 128.0, 255.0, 256.0, math.nan, math.inf]))
    side = draw(st.sampled_from(["30", "0.5", "1e-9", "0", "-3", "nan", "inf", "1e400", "1e9", "abc", ""]))
    if draw(st.booleans()):
        arrays = damaged_arrays({"f": values})
        data = _npy_bytes(draw(arrays).get("f", np.zeros(0)))
        data = draw(damaged_bytes(data)) if draw(st.booleans()) else data
        return "field.npy", data, side
    mode = draw(st.sampled_from(["L", "I;16", "RGB"]))
    data = _png_bytes(np.nan_to_num(np.clip(values, 0, 255)), mode)
    data = draw(damaged_bytes(data)) if draw(st.booleans()) else data
    return "field.png", data, side


@pytest.mark.parametrize("scale", SCALES)
def test_field_files(scale, capsys):
    """simulate --arena FIELD.npy:SIDE / FIELD.png:SIDE with corrupted fields and bad sides (§2)."""

    @fuzz(scale, 40)
    @given(field_files())
    def case(file):
        name, data, side = file
        with Workdir() as work:
            (work / name).write_bytes(data)
            check(
                capsys,
                [
                    "simulate",
                    "--robots",
                    "4",
                    "--duration",
                    "0.5",
                    "--r-dist",
                    "0.5",
                    "--arena",
                    f"{{work}}/{name}:{side}",
                ],
                work,
            )

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_trace_files(scale, capsys, good):
    """view (and video) of corrupted traces: dtypes, shapes, missing arrays, NaN, time backwards."""
    arrays = {k: np.asarray(v) for k, v in good["trace"].items()}
    files = st.one_of(damaged_bytes(_npz_bytes(arrays)), damaged_arrays(arrays, time_key="time").map(_npz_bytes))

    @fuzz(scale, 60)
    @given(files, st.integers(0, 3))
    def case(data, which):
        with Workdir() as work:
            (work / "t.npz").write_bytes(data)
            if which == 0:
                check(
                    capsys,
                    ["video", "{work}/t.npz", "-o", "{work}/v.mp4", "--size", "64", "--speed", "20", "--no-progress"],
                    work,
                    seconds=30,
                )
            else:
                check(capsys, ["view", "{work}/t.npz", "-o", "{work}/r.html"], work)

    case()


def _load_answer(load, path):
    """A loader's answer to a file: a value, or a UserError (anything else is a traceback)."""
    try:
        load(path)
        _tally("loaded")
    except hs.UserError as exc:
        assert "\n" not in str(exc)
        _tally("UserError")


@pytest.mark.parametrize("scale", SCALES)
def test_controller_files(scale, good):
    """validate --controller's loader on corrupted controller .json: a controller or one UserError.

    Both layouts: "networks" {kind, n_groups, hidden, fixed} and the older "reservoirs" {w1, w2}."""
    valid = good["controller"]
    old = {k: v for k, v in json.loads(json.dumps(valid)).items() if k != "networks"}
    old["reservoirs"] = valid["networks"]["fixed"]  # a file written before controller kinds
    old["task"] = {k: v for k, v in old["task"].items() if k not in ("fitness", "controller", "robot")}
    for data in (valid, old):  # both layouts load, to the same controller
        with Workdir() as work:
            (work / "c.json").write_bytes(json_bytes(data))
            back = SavedController.load(work / "c.json")
            assert back.networks.kind == "reservoir" and back.task == hs.Task.from_dict(valid["task"])
            assert np.array_equal(back.networks.fixed["w1"], np.array(valid["networks"]["fixed"]["w1"]))
    keys = sorted(valid) + [
        "networks.kind",
        "networks.n_groups",
        "networks.hidden",
        "networks.fixed",
        "networks.fixed.w1",
        "networks.fixed.w2",
        "task.n_robots",
        "task.counts",
        "task.duration",
        "task.fitness",
        "task.controller",
        "task.robot",
        "task.robot.substeps",
    ]
    old_keys = sorted(old) + ["reservoirs.w1", "reservoirs.w2", "task.n_robots", "task.counts", "task.duration"]

    @st.composite
    def replaced(draw, start, keys):
        data = json.loads(json.dumps(start))
        for key in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3, unique=True)):
            *parents, name = key.split(".")
            target = data
            for parent in parents:
                target = target.get(parent) if isinstance(target, dict) else None
            if isinstance(target, dict):
                target[name] = draw(json_values)
        return json_bytes(data)

    @fuzz(scale, 40)
    @given(
        st.one_of(
            replaced(valid, keys),
            replaced(old, old_keys),
            damaged_bytes(json_bytes(valid)),
            damaged_bytes(json_bytes(old)),
            json_values.map(json_bytes),
        )
    )
    def case(data):
        with Workdir() as work:
            (work / "c.json").write_bytes(data)
            _load_answer(SavedController.load, work / "c.json")

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_regulator_files(scale):
    """The regulator file loader (validate --regulator FILE.toml) on generated and damaged TOML (§8.4)."""
    numbers = st.one_of(st.floats(-10, 300), st.sampled_from([math.nan, math.inf, 10**400, -1]), st.text(max_size=3))
    tables = st.fixed_dictionaries(
        {
            "thresholds": st.lists(numbers, max_size=4) | numbers,
            "p_green": st.lists(st.one_of(st.floats(-0.5, 1.5), numbers), max_size=5),
            "period": st.one_of(st.floats(0.0, 1e25), numbers),
        }
    )
    valid = toml_text({"thresholds": [229.0, 76.0], "p_green": [1.0, 0.75, 0.5], "period": 5.0}).encode()

    @fuzz(scale, 40)
    @given(
        st.one_of(tables.map(lambda t: toml_text(t).encode()), damaged_bytes(valid), st.just(b"\xef\xbb\xbf" + valid))
    )
    def case(data):
        with Workdir() as work:
            (work / "reg.toml").write_bytes(data)
            _load_answer(load_regulator, work / "reg.toml")

    case()


# --- the cases a tester reported (docs/reliability.md), one by one -------------------------------


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--duration", "1e20"], "≤ 86,400"),
        (["simulate", "--robots", "99999999999999999999"], "10,000"),
        (["simulate", "--robots", "10001"], "(placing the robots grows faster than N, and a heap of robots"),
        (["simulate", "--r-dist", "1e17"], "r_dist"),
        (["simulate", "--reps", "1000000000000"], "--reps"),
        (["simulate", "--reps", "900000", "--robots", "10000", "--duration", "1"], "1.48 TB"),
        (["simulate", "--seed", "99999999999999999999"], "--seed"),
        (["bench", "--threads", "0"], "--threads"),
        (["simulate", "--duration", "86400", "--trace", "/proc/version/t.npz"], "is a file"),
    ],
)
def test_reported_huge_numbers_are_one_line(capsys, argv, needle):
    """Numbers past a limit (limits.py) are refused up front, naming the limit or the memory."""
    code, _, err = run_guarded(capsys, argv, 10)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and needle in err, err


def test_trace_larger_than_the_limit_is_refused_with_the_option(capsys, tmp_path):
    """A trace estimated past --max-mb (200 MB) is refused before the episode, naming --max-mb."""
    code, _, err = run_cli(capsys, "simulate", "--duration", "86400", "--trace", str(tmp_path / "t.npz"))
    assert code == 2 and "314 MB" in err and "--max-mb" in err
    assert not list(tmp_path.iterdir())


def test_even_split_into_more_groups_than_robots_is_refused(capsys, tmp_path):
    """§5: K > N with an even split leaves groups empty silently: refused; explicit 20,0 is legitimate."""
    with pytest.raises(hs.UserError, match="cannot split 20 robots evenly into 25 groups"):
        load_config("smoke", {"n_groups": 25})
    assert load_config("smoke", {"counts": [20, 0]}).task.counts == [20, 0]
    code, _, err = run_cli(capsys, "evolve", "smoke", "--groups", "25", "--out", str(tmp_path / "r"))
    assert code == 2 and "evenly" in err


def test_regulator_thresholds_must_be_light_values():
    """§1, §8.4: thresholds cut the light range [0, 255]; a value outside it is an error."""
    with pytest.raises(hs.UserError, match=r"\[0, 255\]"):
        hs.Regulator((300.0, 76.0), (1.0, 0.75, 0.5))
    with pytest.raises(hs.UserError, match=r"\[0, 255\]"):
        hs.Regulator((229.0, -1.0), (1.0, 0.75, 0.5))
    with pytest.raises(hs.UserError, match="period"):
        hs.Regulator((229.0, 76.0), (1.0, 0.75, 0.5), period=1e20)


def test_spawn_gives_up_after_a_bounded_number_of_restarts(monkeypatch):
    """§2: after MAX_RESTARTS whole-set restarts the spawn stops with a UserError instead of looping."""
    from hetswarm.model import spawn

    monkeypatch.setattr(spawn, "spawn_box_side", lambda n: 0.1)  # no room for two robots 0.4 m apart
    monkeypatch.setattr(spawn, "MAX_TRIES", 32)
    with pytest.raises(hs.UserError, match="restarts"):
        spawn.place_robots(np.random.default_rng(0), np.array([15.0, 15.0]), 2)


def test_spawn_far_from_the_origin_is_refused():
    """§2: at 1e17 m every candidate rounds to one float, so no two robots could be 0.4 m apart."""
    from hetswarm.model.spawn import place_robots

    with pytest.raises(hs.UserError, match="too far"):
        place_robots(np.random.default_rng(0), np.array([1e17, 15.0]), 20)


def _trace_with(good, **changes):
    trace = {k: np.array(v) for k, v in good["trace"].items()}
    trace.update(changes)
    return trace


def test_trace_time_running_backwards_is_refused(good, tmp_path):
    """§6: trace times increase; backwards time used to give a 0-byte MP4 and exit 0."""
    from hetswarm.report.video import write_video

    trace = _trace_with(good, time=good["trace"]["time"][::-1].copy())
    with pytest.raises(hs.UserError, match="must increase"):
        write_video(trace, tmp_path / "v.mp4", size=64, progress=False)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "name, value",
    [("positions", np.nan), ("positions", np.inf), ("field", np.nan), ("headings", -np.inf), ("field", 300.0)],
)
def test_nan_or_out_of_range_trace_values_are_refused(good, tmp_path, name, value):
    """§1, §6: NaN/inf positions or headings, NaN fields, fields outside [0, 255] are not drawn."""
    from hetswarm.report.viewer import write_replay

    array = np.array(good["trace"][name], dtype=np.float64)
    array.reshape(-1)[3] = value
    with pytest.raises(hs.UserError, match=name):
        write_replay(_trace_with(good, **{name: array}), tmp_path / "r.html")


def test_gif_past_ten_times_the_mp4_is_refused(good, tmp_path, capsys):
    """A GIF estimated > 10× the MP4 of the same frames is refused, pointing to MP4; a short one is fine."""
    from hetswarm.report.video import gif_bytes, mp4_bytes

    assert gif_bytes(20, 240) < 10 * mp4_bytes(20, 240) and gif_bytes(2000, 720) > 10 * mp4_bytes(2000, 720)
    hs.save_trace(tmp_path / "t.npz", good["trace"])
    code, _, err = run_cli(
        capsys, "video", str(tmp_path / "t.npz"), "-o", str(tmp_path / "v.gif"), "--speed", "0.01", "--no-progress"
    )
    assert code == 2 and ".mp4" in err and "10×" in err
    assert not (tmp_path / "v.gif").exists()


def test_output_size_estimates_are_close_to_real_sizes(good, tmp_path):
    """The estimates behind --max-mb: a replay within 3× of its real size; an MP4 (content-dependent) within 6×."""
    from hetswarm.report.frames import episode_view
    from hetswarm.report.video import frame_count, mp4_bytes, write_video
    from hetswarm.report.viewer import replay_bytes, write_replay

    view = episode_view(good["trace"])
    replay = write_replay(good["trace"], tmp_path / "r.html")
    estimate = replay_bytes(len(view.time), 4, len(view.metric_time), 2)
    assert 1 / 3 < estimate / replay.stat().st_size < 3
    video = write_video(good["trace"], tmp_path / "v.mp4", fps=10, speed=1.0, size=240, progress=False)
    assert 1 / 6 < mp4_bytes(frame_count(view, 10, 1.0), 240, 4) / video.stat().st_size < 6


def test_limits_are_named_in_messages():
    """check_count / check_number name the value, the range and the unit of every limit."""
    with pytest.raises(hs.UserError, match="an integer of 401 digits"):
        limits.check_count("--reps", 10**400, 1, limits.MAX_REPS)
    with pytest.raises(hs.UserError, match="finite"):
        limits.check_number("duration", math.nan, 0, limits.MAX_DURATION)
    with pytest.raises(hs.UserError, match=r"3\.\d+ TB"):
        limits.check_memory("a batch of 1e9 episodes × 20 robots", limits.batch_bytes(10**9, 20))
