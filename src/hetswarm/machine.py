"""Where a run or validation directory was made: DIR/machine.json (docs/reliability.md, "The machine in the record").

The numbers CMA-ES evolves depend on the BLAS kernel numpy runs (docs/reliability.md), so a directory
records the machine and the versions of every session that wrote it:

    {"format": "hetswarm-machine", "version": 1,
     "sessions": [{"command": "evolve", "at": "2026-12-17T06:40:12Z",
                   "cpu": {"model": "AMD EPYC 7763", "machine": "x86_64", "cores": 16, "flags": ["avx2", …]},
                   "blas": [{"owner": "numpy", "library": "openblas", "version": "0.3.31", "kernel": "Zen", …}],
                   "numpy_simd": ["AVX2", …], "versions": {"python": "3.11.9", "hetswarm": "0.1.0", …},
                   "os": {"system": "Linux", "release": "6.1.0", "platform": "…"}, "environment": {…}}]}

The first session is where the directory was made and is never rewritten; a later session (a resume)
is appended when its machine differs from the last one recorded (`differences`). `"unrecorded_before":
true` marks a directory an older hetswarm made: its first sessions are not known. The file is written
through hetswarm.integrity, so it is in the directory's checksums.json like every other file.

Only the directories' objects read and write it (`read`, `note`): RunDirectory and Run's checkpoint
(hetswarm.evolve.directory), ValidationDirectory (hetswarm.experiments.validation_dir); the report and
`hetswarm check` take the record from them.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.io import json_bytes, read_json

FILE = "machine.json"
FORMAT, VERSION = "hetswarm-machine", 1
PACKAGES = ("hetswarm", "numpy", "numba", "cma", "scipy")
# variables that choose a BLAS kernel, its threads or numpy's SIMD paths: recorded when set, not compared
# (their effect is: the kernel and the SIMD features are)
ENVIRONMENT = (
    "OPENBLAS_CORETYPE",
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "MKL_CBWR",
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
    "NUMBA_NUM_THREADS",
)
_SHOWN_FLAGS = 6  # names of differing CPU flags shown in one line; the file keeps them all


# ---- this process's machine ----------------------------------------------------------------


def _cpuinfo() -> dict[str, str]:
    """The first processor's block of /proc/cpuinfo (Linux); {} elsewhere or if unreadable."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    info = {}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, sep, value = line.partition(":")
        if sep:
            info.setdefault(key.strip(), value.strip())
    return info


def _cpu() -> dict:
    info = _cpuinfo()
    # x86 says "model name" and "flags", ARM "Features" (and often no model name)
    model = info.get("model name") or info.get("Hardware") or platform.processor() or platform.machine()
    flags = (info.get("flags") or info.get("Features") or "").split()
    return {"model": model, "machine": platform.machine(), "cores": os.cpu_count(), "flags": sorted(set(flags))}


def _blas() -> list[dict]:
    """The BLAS libraries loaded by numpy and scipy, as threadpoolctl reads them from the running process:
    which library, its version and the kernel it chose for this CPU (OpenBLAS's core type)."""
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's: the statistics use it; loaded so every process sees both)
    from threadpoolctl import threadpool_info

    found = []
    for lib in threadpool_info():
        if lib.get("user_api") != "blas":
            continue
        path = Path(lib.get("filepath") or "")
        found.append(
            {
                "owner": path.parent.name.removesuffix(".libs").removeprefix("."),  # numpy.libs → numpy
                "library": lib.get("internal_api"),
                "version": lib.get("version"),
                "kernel": lib.get("architecture"),
                "threads": lib.get("num_threads"),
                "file": path.name,
            }
        )
    return sorted(found, key=lambda b: (str(b["owner"]), str(b["file"])))


def _numpy_simd() -> list[str]:
    """The SIMD features numpy's dispatch found usable here (after NPY_DISABLE_CPU_FEATURES)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy 1.x keeps it under numpy.core
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return sorted(name for name, on in features.items() if on)


def _versions() -> dict[str, str]:
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # hetswarm run from a source tree that is not installed
            found[name] = "not installed"
    return found


def describe() -> dict:
    """This process's machine: CPU, BLAS and its kernel, numpy's SIMD features, versions, OS."""
    return {
        "cpu": _cpu(),
        "blas": _blas(),
        "numpy_simd": _numpy_simd(),
        "versions": _versions(),
        "os": {"system": platform.system(), "release": platform.release(), "platform": platform.platform()},
        "environment": {k: os.environ[k] for k in ENVIRONMENT if k in os.environ},
    }


@functools.cache
def current() -> dict:
    """`describe()` once per process: the machine does not change while it runs (≈ 5 ms, plus scipy's import)."""
    return describe()


# ---- comparing two machines ----------------------------------------------------------------


def _blas_text(blas) -> str:
    return ", ".join(
        f"{b.get('owner')}: {b.get('library')} {b.get('version')} ({b.get('kernel') or 'no'} kernel)" for b in blas
    )


def _listed(names) -> str:
    names = sorted(names)
    more = f", … {len(names) - _SHOWN_FLAGS} more" if len(names) > _SHOWN_FLAGS else ""
    return ", ".join(names[:_SHOWN_FLAGS]) + more


def differences(then: dict, now: dict) -> list[str]:
    """One phrase per fact that may change the numbers ("under numpy 2.2.6; this process has 2.4.6"):
    each version, the CPU model and flags, the BLAS libraries and kernels, numpy's SIMD features, the OS.
    Cores, thread counts and the OS release are recorded, not compared: they differ between most pairs of
    computers, and the numbers are meant not to depend on them (docs/reliability.md)."""
    lines = []
    old_v, new_v = then.get("versions", {}), now.get("versions", {})
    for name in dict.fromkeys([*new_v, *old_v]):
        if old_v.get(name) != new_v.get(name):
            lines.append(f"under {name} {old_v.get(name, 'unknown')}; this process has {new_v.get(name, 'none')}")
    old_c, new_c = then.get("cpu", {}), now.get("cpu", {})
    if (old_c.get("model"), old_c.get("machine")) != (new_c.get("model"), new_c.get("machine")):
        lines.append(
            f"on another CPU: {old_c.get('model')} ({old_c.get('machine')}); "
            f"this one is {new_c.get('model')} ({new_c.get('machine')})"
        )
    gone, new = (
        set(old_c.get("flags", [])) - set(new_c.get("flags", [])),
        set(new_c.get("flags", [])) - set(old_c.get("flags", [])),
    )
    if gone or new:
        parts = ([f"{len(gone)} that this one lacks ({_listed(gone)})"] if gone else []) + (
            [f"{len(new)} it did not have ({_listed(new)})"] if new else []
        )
        lines.append(f"on a CPU with other flags: {' and '.join(parts)}")
    if _blas_facts(then.get("blas", [])) != _blas_facts(now.get("blas", [])):
        lines.append(
            f"with BLAS {_blas_text(then.get('blas', [])) or 'unknown'}; "
            f"this process has {_blas_text(now.get('blas', [])) or 'none found'}"
        )
    if then.get("numpy_simd") != now.get("numpy_simd"):
        lines.append(
            f"with numpy SIMD features {_listed(then.get('numpy_simd') or ['none'])}; "
            f"this process has {_listed(now.get('numpy_simd') or ['none'])}"
        )
    if then.get("os", {}).get("system") != now.get("os", {}).get("system"):
        lines.append(f"on {then.get('os', {}).get('system')}; this is {now.get('os', {}).get('system')}")
    return lines


def _blas_facts(blas) -> list[tuple]:
    return sorted(
        (str(b.get("owner")), str(b.get("library")), str(b.get("version")), str(b.get("kernel"))) for b in blas
    )


def summary(session: dict) -> str:
    """One line: CPU, BLAS kernels, versions and OS of a session, and what it ran when."""
    cpu, v = session.get("cpu", {}), session.get("versions", {})
    kernels = ", ".join(dict.fromkeys(f"{b.get('library')} {b.get('kernel')}" for b in session.get("blas", [])))
    versions = ", ".join(f"{k} {val}" for k, val in v.items())
    return (
        f"{cpu.get('model')} ({cpu.get('machine')}, {cpu.get('cores')} cores), BLAS {kernels or 'unknown'}, "
        f"{session.get('os', {}).get('system')}; {versions} ({session.get('command')}, {when(session)})"
    )


def when(session: dict) -> str:
    return str(session.get("at", "?")).replace("T", " ").removesuffix("Z")[:16] + " UTC"


# ---- the record in a directory -------------------------------------------------------------


def read(root) -> dict | None:
    """ROOT/machine.json, or None if there is none (an older hetswarm); UserError if it is damaged."""
    path = Path(root) / FILE
    if not path.is_file():
        return None
    data = read_json(path)
    sessions = data.get("sessions") if isinstance(data, dict) and data.get("format") == FORMAT else None
    if not (isinstance(sessions, list) and sessions and all(_valid_session(s) for s in sessions)):
        raise UserError(f"{str(path)!r} is damaged: not the machine record hetswarm writes")
    return data


def _valid_session(s) -> bool:
    return (
        isinstance(s, dict)
        and isinstance(s.get("versions"), dict)
        and isinstance(s.get("cpu"), dict)
        and isinstance(s.get("cpu").get("flags", []), list)
        and isinstance(s.get("blas"), list)
        and all(isinstance(b, dict) for b in s["blas"])
        and isinstance(s.get("os", {}), dict)
    )


def note(root, command: str, *, older: bool = False) -> bool:
    """Record this session's machine in ROOT/machine.json, unless the last session recorded is the same
    machine (then nothing is written). `older`: ROOT holds work of sessions that recorded nothing (an
    older hetswarm). Returns whether it wrote. Cheap enough for every checkpoint: a small file read."""
    record = read(root)
    now = current()
    if record is not None and not differences(record["sessions"][-1], now):
        return False
    if record is None:
        record = {"format": FORMAT, "version": VERSION, "sessions": []}
        if older:
            record["unrecorded_before"] = True
    at = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    record["sessions"].append({"command": command, "at": at, **now})
    integrity.write_file(root, FILE, json_bytes(record))
    return True


def report_lines(record: dict | None) -> list[str]:
    """What `hetswarm check` says after a directory's path, from its record (`read`, which the directory's
    object does: hetswarm.evolve.directory, hetswarm.experiments.validation_dir): where it was made, the
    later sessions' machines, then one line per difference between each recorded machine and this process's."""
    if record is None:
        return [f"has no {FILE}: where it was made is not recorded (an older hetswarm made it)"]
    sessions, now = record["sessions"], current()
    first = "was made on" if not record.get("unrecorded_before") else "was made by an older hetswarm; first recorded on"
    lines = [f"{first} {summary(sessions[0])}"] + [f"was written again on {summary(s)}" for s in sessions[1:]]
    for i, session in enumerate(sessions):
        verb = "was made" if i == 0 else f"was written again ({session.get('command')}, {when(session)})"
        lines += [f"{verb} {line}" for line in differences(session, now)]
    return lines


__all__ = ["FILE", "current", "describe", "differences", "note", "read", "report_lines", "summary"]


if __name__ == "__main__":  # python -m hetswarm.machine: this machine, as a directory would record it
    json.dump(current(), sys.stdout, indent=2)
    print()
