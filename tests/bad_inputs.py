"""Helpers of tests/test_bad_inputs.py: a guarded in-process CLI run, and generators of bad values,
command lines, TOML texts and corrupted files (hypothesis strategies, no global RNG)."""

from __future__ import annotations

import json
import math
import os
import signal
import string
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from conftest import run_cli


class Hang(BaseException):
    """Raised by the alarm in the main thread: a case ran past its time (BaseException, so that no
    `except Exception` in the code under test can turn it into a user error)."""


def _alarm(signum, frame):
    raise Hang()


def run_guarded(capsys, argv, seconds: float = 20.0):
    """run_cli under a wall-clock alarm; (exit code, stdout, stderr). An escaping exception is a traceback."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return run_cli(capsys, *[str(a) for a in argv])
    except Hang:
        raise AssertionError(f"hang: no answer within {seconds:g} s for {argv}") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def assert_clean_answer(code, err, argv) -> None:
    """Exit 0, or exit 2 with exactly one `error:` line on stderr; never a traceback."""
    assert "Traceback" not in err, (argv, err)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
    else:
        assert "error:" not in err, (argv, err)


def leftovers(folder: Path) -> list[Path]:
    """Temporary files a write left behind (io's `.NAME.*.tmp`, the video's `.STEM.*.mp4`); a run
    directory's `.lock` is its own and stays."""
    return [p for p in Path(folder).rglob(".*") if p.is_file() and p.name != ".lock"]


class Workdir:
    """A fresh folder per generated case, with a file in it to use as a 'folder' (a bad output path)."""

    def __enter__(self) -> Path:
        self._tmp = tempfile.TemporaryDirectory(prefix="hetswarm-bad-")
        path = Path(self._tmp.name)
        (path / "file").write_text("a file, not a folder")
        self._cwd = os.getcwd()
        os.chdir(path)  # relative outputs ('run', '') land here, where they are checked, not in the checkout
        return path

    def __exit__(self, *exc):
        os.chdir(self._cwd)
        self._tmp.cleanup()


def fill(argv, work: Path) -> list[str]:
    return [str(a).replace("{work}", str(work)) for a in argv]


HUGE = "<5001 digits>"  # written as 10**5000 (hypothesis cannot print such an int, so it travels as this)
HUGE_DIGITS = "1" + "0" * 5000


# --- values ---------------------------------------------------------------------------------------

# text that is never a number (click's int() accepts '1_0' and Unicode digits: those stay out)
junk_text = st.one_of(
    st.sampled_from(["", " ", "abc", "--", "-", "½", "1,5", "0x10", "1e", "none", "True", "\x00"]),
    st.text(alphabet=string.ascii_letters + string.punctuation.replace("-", "") + " ", max_size=8),
)
junk_number = st.sampled_from(
    [
        "nan",
        "inf",
        "-inf",
        "NaN",
        "1e400",
        "-1e400",
        "1e20",
        "-1e20",
        "-0.5",
        "99999999999999999999999",
        "-99999999999999999999999",
        str(2**63),
        str(2**64),
    ]
)
junk = st.one_of(junk_text, junk_number)


def ints(valid: st.SearchStrategy, low: int, high: int) -> st.SearchStrategy:
    """A cheap valid integer, or one outside [low, high], or junk, as CLI text."""
    outside = st.one_of(st.integers(max_value=low - 1), st.integers(min_value=high + 1))
    return st.one_of(valid.map(str), outside.map(str), junk)


def floats(valid: st.SearchStrategy, low: float, high: float) -> st.SearchStrategy:
    """A cheap valid float, or one outside [low, high] (NaN and inf too), or junk, as CLI text."""
    outside = st.one_of(
        st.floats(max_value=low, exclude_max=True),
        st.floats(min_value=high, exclude_min=True),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    )
    return st.one_of(valid.map(repr), outside.map(repr), junk)


def options(table: dict[str, st.SearchStrategy], min_size: int = 0) -> st.SearchStrategy:
    """Some of the flags in `table`, each with a generated value, as a flat argv list."""
    names = sorted(table)
    return (
        st.lists(st.sampled_from(names), unique=True, min_size=min_size)
        .flatmap(lambda chosen: st.tuples(*[table[n].map(lambda v, n=n: [n, v]) for n in chosen]))
        .map(lambda pairs: [x for pair in pairs for x in pair])
    )


# output paths: a fresh folder (made on write), a file used as a folder, /proc, a folder as the file
def out_paths(name: str) -> st.SearchStrategy:
    return st.sampled_from(
        [
            f"{{work}}/{name}",
            f"{{work}}/new/deeper/{name}",
            f"{{work}}/file/{name}",
            f"/proc/version/{name}",
            f"/proc/no-such-dir/{name}",
            "{work}",
            "",
            name.rsplit(".")[0],
        ]
    )


# --- command lines --------------------------------------------------------------------------------

SIMULATE = {
    "--robots": ints(st.integers(1, 8), 1, 10_000),
    "--groups": st.one_of(
        st.lists(st.integers(-2, 10), min_size=1, max_size=4).map(lambda c: ",".join(map(str, c))), junk
    ),
    "--r-dist": floats(st.floats(0.0, 3.0), 0.0, 100.0),
    "--duration": floats(st.sampled_from([0.1, 0.5, 1.0]), 0.0, 86_400.0) | st.sampled_from(["0.123", "0.05"]),
    "--seed": ints(st.integers(0, 2**63 - 1), 0, 2**63 - 1),
    "--reps": ints(st.integers(1, 3), 1, 1_000_000),
    "--trace-every": ints(st.integers(1, 20), 1, 10**9),
    "--max-mb": floats(st.floats(1e-3, 1e3), 0.0, 1e9),
    "--arena": st.one_of(
        st.sampled_from(["circle", "linear", "bimodal", "banana", "moon", "x.npy:3", ":3", "x.npy:", "{work}/file:3"]),
        junk_text,
    ),
    "--trace": out_paths("t.npz") | st.just("{work}/t.txt"),
    "--controller": st.sampled_from(["reservoir", "mlp", "", "MLP", "rnn"]),
    "--fitness": st.sampled_from(["light", "flocking", "", "Light", "nope"]),
    "--hidden": ints(st.integers(1, 12), 1, 1_000),
    "--engine": st.sampled_from(["kinematic", "mujoco", "", "MuJoCo", "isaac"]),  # docs/physics.md
    "--workers": ints(st.just(1), 1, 1024),  # one process: a spawned pool costs seconds an example
}
BENCH_BAD = {  # only bad values: a valid bench runs for minutes
    "--repeats": st.one_of(
        st.integers(max_value=0).map(str), st.integers(min_value=1001).map(str), junk_text, junk_number
    ),
    "--reference-steps": st.one_of(
        st.integers(max_value=0).map(str), st.integers(min_value=6001).map(str), junk_text, junk_number
    ),
    "--threads": st.one_of(
        st.integers(max_value=0).map(str), st.integers(min_value=1025).map(str), junk_text, junk_number
    ),
}
VIEW = {
    "--episode": ints(st.just(0), 0, 0),
    "--title": st.text(max_size=20) | st.just("x" * 2000),
    "--output": out_paths("r.html") | st.just("{work}/r.png"),
    "--max-mb": floats(st.floats(1.0, 1e3), 0.0, 1e9),
}
VIDEO = {
    "--fps": floats(st.integers(1, 10), 1.0, 120.0),
    "--speed": floats(st.floats(5.0, 50.0), 0.0, 1e6) | st.just("1e-9"),
    "--size": ints(st.just(64), 64, 4096) | st.sampled_from(["65", "4098", "64.0"]),
    "--episode": ints(st.just(0), 0, 0),
    "--output": out_paths("v.mp4") | st.sampled_from(["{work}/v.gif", "{work}/v.avi", "{work}/v"]),
    "--max-mb": floats(st.floats(1.0, 1e3), 0.0, 1e9) | st.just("0.01"),
}
EVOLVE = {
    "--generations": ints(st.just(1), 1, 100_000),
    "--runs": ints(st.just(1), 1, 1_000),
    "--popsize": ints(st.integers(2, 3), 2, 10_000),
    "--reps": ints(st.just(1), 1, 100_000),
    "--groups": st.sampled_from(["1", "2", "2,2", "4,0", "0", "5", "25", "-1", "2,-2", "a", "", "99999999999"]),
    "--duration": floats(st.sampled_from([0.5, 1.0]), 0.0, 86_400.0),
    "--seed": ints(st.integers(0, 10), 0, 2**63 - 1),
    "--dask-timeout": floats(st.just(5.0), 0.0, 86_400.0),
    "--controller": st.sampled_from(["reservoir", "mlp", "", "MLP", "rnn"]),
    "--fitness": st.sampled_from(["light", "flocking", "", "Light", "nope"]),
    "--out": out_paths("run"),
}

# --- TOML configs ---------------------------------------------------------------------------------

CHEAP_CONFIG = {  # one generation of 2 candidates × 1 episode of 0.5 s with 4 robots
    "name": "bad",
    "seed": 1,
    "runs": 1,
    "task": {"arena": "circle", "n_robots": 4, "counts": [2, 2], "r_dist": 1.0, "duration": 0.5},
    "robot": {"substeps": 2},
    "controller": {"kind": "reservoir", "n_groups": 2, "hidden": 9},
    "optimiser": {"popsize": 2, "sigma0": 1.0, "bounds": [-5.0, 5.0], "generations": 1, "reps": 1},
}
# the same, evolved with MAP-Elites: its own options instead of CMA-ES's sigma0
CHEAP_QD_CONFIG = {
    **CHEAP_CONFIG,
    "optimiser": {"kind": "map-elites", "popsize": 2, "bounds": [-5.0, 5.0], "generations": 1, "reps": 1},
}
_huge = st.sampled_from([10**12, 10**30, 2**63, -(2**63) - 1, 10**400, HUGE])
_special = st.sampled_from([math.nan, math.inf, -math.inf, -1, 0, -0.0, 1e300, -1e300])
wrong_type = st.one_of(
    st.text(max_size=6),
    st.booleans(),
    st.lists(st.integers(0, 3), max_size=3),
    st.dictionaries(st.sampled_from(["a", "b"]), st.integers(0, 3), max_size=2),
)
CONFIG_VALUES = {  # per key: cheap valid values, and values that are wrong for it
    "name": st.sampled_from(["ok", "", "a/b", "x" * 200, "-lead", "ü"]),
    "seed": st.one_of(st.integers(0, 10), st.integers(max_value=-1), st.floats(0.5, 2.0)),
    "runs": st.sampled_from([1, 0, -1, 1001, 10**12, 1.0]),
    "task.arena": st.sampled_from(["circle", "linear", "moon", "", "x.npy:3"]),
    "task.n_robots": st.sampled_from([4, 0, -5, 10**8, 10**20, 4.0]),
    "task.counts": st.sampled_from([[2, 2], [4, 0], [], [4], [2, -2], [2.0, 2], [10**20, 0], [1] * 200]),
    "task.r_dist": st.one_of(st.floats(0.0, 2.0), st.sampled_from([-1.0, 1e17, 101.0])),
    "task.duration": st.sampled_from([0.5, 1, 0, -1.0, 1e20, 0.123, 86400.5]),
    "task.fitness": st.sampled_from(["light", "flocking", "", "Light", "nope"]),
    "robot.substeps": st.sampled_from([2, 1, 0, 1000, 1001, 2.5]),
    "robot.radius": st.sampled_from([0.055, 0.0, -1.0, 10.5]),
    "controller.kind": st.sampled_from(["reservoir", "mlp", "", "MLP", "rnn"]),
    "controller.n_groups": st.sampled_from([2, 0, 3, 10**9, 25]),
    "controller.hidden": st.sampled_from([3, 9, 0, 1001, 100_000_000]),
    "optimiser.popsize": st.sampled_from([2, 3, 1, 0, 10**11, 100_000_000_000]),
    "optimiser.sigma0": st.one_of(st.floats(0.1, 2.0), st.sampled_from([0.0, -1.0, 1e10])),
    "optimiser.bounds": st.sampled_from([[-5.0, 5.0], [5.0, -5.0], [math.nan, 1.0], [1.0], [-1e300, 1e300], [0, 0]]),
    "optimiser.generations": st.sampled_from([1, 0, 10**12, 100_001]),
    "optimiser.reps": st.sampled_from([1, 0, 10**12, 100_001]),
    # map-elites' options (refused for cma, an option of another kind)
    "optimiser.descriptors": st.sampled_from([["order"], ["order", "light_g1"], [], ["light_g2"], ["order"] * 2, [1]]),
    "optimiser.cells": st.sampled_from([[3], [3, 4], [0], [10**9], [], [2.0]]),
    "optimiser.ranges": st.sampled_from([[[0.0, 1.0]], [[1.0, 0.0]], [[0.0, math.inf]], [[0.0]], []]),
    "optimiser.emitter": st.sampled_from(["gaussian", "iso-line", "cma-me", "", "CMA-ME", "cma"]),
    "optimiser.emitters": st.sampled_from([1, 2, 0, 3, 10**9]),
    "optimiser.sigma": st.sampled_from([0.5, 0.0, -1.0, math.nan, 1e10]),
}


def toml_value(value) -> str:
    """A TOML literal (inline tables for dicts), NaN and inf included."""
    if value == HUGE:
        return HUGE_DIGITS
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_text(config: dict) -> str:
    lines = [f"{k} = {toml_value(v)}" for k, v in config.items() if not isinstance(v, dict)]
    for section, table in config.items():
        if isinstance(table, dict):
            lines += ["", f"[{section}]"] + [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


@st.composite
def configs(draw) -> bytes:
    """A cheap valid config with some values replaced, unknown keys added, and the bytes damaged."""
    config = json.loads(json.dumps(CHEAP_QD_CONFIG if draw(st.integers(0, 2)) == 0 else CHEAP_CONFIG))
    for key in draw(st.lists(st.sampled_from(sorted(CONFIG_VALUES)), unique=True, max_size=4)):
        value = draw(
            st.one_of(CONFIG_VALUES[key], wrong_type, _huge, _special) if draw(st.booleans()) else CONFIG_VALUES[key]
        )
        *section, name = key.split(".")
        (config[section[0]] if section else config)[name] = value
    if draw(st.integers(0, 5)) == 0:
        where = draw(st.sampled_from([None, "task", "robot", "controller", "optimiser"]))
        (config[where] if where else config)[draw(st.sampled_from(["bogus", "populationsize", "Seed"]))] = 1
    if draw(st.integers(0, 8)) == 0:
        config[draw(st.sampled_from(["task", "optimiser"]))] = draw(wrong_type)  # a section that is no table
    data = toml_text(config).encode("utf-8")
    damage = draw(st.sampled_from(["none"] * 6 + ["bom", "latin1", "bytes", "truncate", "nul", "deep"]))
    if damage == "bom":
        data = b"\xef\xbb\xbf" + data
    elif damage == "latin1":
        data = data.replace(b"circle", "cîrcle".encode("latin-1"))
    elif damage == "bytes":
        data = draw(st.binary(max_size=200))
    elif damage == "truncate":
        data = data[: draw(st.integers(0, len(data)))]
    elif damage == "nul":
        data = data.replace(b"\n", b"\n\x00", 1)
    elif damage == "deep":
        data = b"x = " + b"[" * 100_000 + b"]" * 100_000 + b"\n" + data
    return data


# --- corrupted files ------------------------------------------------------------------------------


@st.composite
def damaged_bytes(draw, data: bytes) -> bytes:
    """Truncation, byte flips, random bytes, an empty file or garbage appended."""
    kind = draw(st.sampled_from(["truncate", "flip", "random", "empty", "append"]))
    if kind == "truncate":
        return data[: draw(st.integers(0, max(0, len(data) - 1)))]
    if kind == "flip":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(out) - 1))
            out[i] ^= draw(st.integers(1, 255))
        return bytes(out)
    if kind == "random":
        return draw(st.binary(max_size=300))
    if kind == "empty":
        return b""
    return data + draw(st.binary(min_size=1, max_size=50))


@st.composite
def damaged_arrays(draw, arrays: dict[str, np.ndarray], time_key: str | None = None) -> dict[str, np.ndarray]:
    """Missing keys, wrong dtypes, wrong shapes, NaN/inf values, time running backwards."""
    out = dict(arrays)
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(sorted(out)))
        a = np.asarray(out[name])
        if a.dtype.kind not in "biuf":  # a string array from an earlier step: keep damaging its shape
            a = np.zeros(a.shape)
        kind = draw(
            st.sampled_from(
                [
                    "drop",
                    "str",
                    "complex",
                    "bool",
                    "int8",
                    "shape",
                    "empty",
                    "scalar",
                    "nan",
                    "inf",
                    "huge",
                    "backwards",
                ]
            )
        )
        if kind == "drop":
            del out[name]
            if not out:
                break
        elif kind == "str":
            out[name] = a.astype(str)
        elif kind == "complex":
            out[name] = a.astype(np.complex128)
        elif kind == "bool":
            out[name] = a.astype(bool)
        elif kind == "int8":
            with np.errstate(invalid="ignore", over="ignore"):
                out[name] = a.astype(np.int8)
        elif kind == "shape":
            out[name] = a.reshape(-1)[: draw(st.integers(0, a.size))] if a.size else np.zeros((2, 3))
        elif kind == "empty":
            out[name] = np.zeros((0,) + a.shape[1:], dtype=a.dtype) if a.ndim else np.zeros(0)
        elif kind == "scalar":
            out[name] = np.asarray(7)
        elif kind in ("nan", "inf", "huge") and a.size and a.dtype.kind == "f":
            b = a.astype(np.float64).copy()
            b.reshape(-1)[draw(st.integers(0, b.size - 1))] = {"nan": np.nan, "inf": np.inf, "huge": 1e300}[kind]
            out[name] = b
        elif kind == "backwards" and time_key in out and np.asarray(out[time_key]).size > 1:
            out[time_key] = np.asarray(out[time_key])[::-1].copy()
    return out


json_values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(),
        st.floats(),
        st.text(max_size=5),
        st.sampled_from([10**400, -(10**400), HUGE]),
    ),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=20,
)


def json_bytes(value) -> bytes:
    """JSON with NaN/inf literals, and HUGE as a 5 001-digit number (which Python's reader refuses)."""
    return json.dumps(value, allow_nan=True).replace(json.dumps(HUGE), HUGE_DIGITS).encode()
