"""Other CPUs, seen from one machine: the same evolution under every BLAS kernel, SIMD dispatch, C library build and thread count.

SPEC §9: same seed, same numbers, whatever the machine. A user's processor changes four things under
hetswarm: which OpenBLAS kernel numpy's BLAS runs (OPENBLAS_CORETYPE forces one: Haswell, Zen,
Sandybridge, Nehalem, Prescott), which SIMD loops numpy's ufuncs take (NPY_DISABLE_CPU_FEATURES turns
the dispatched ones off), which build of the C library's math functions glibc picks (GLIBC_TUNABLES
without AVX2 and FMA: the SSE2 build, whose sin, cos, tanh, exp and log round differently) and how
many threads BLAS and numba use. Each variant runs tests/cross_cpu_probe.py in a subprocess; every
digest must equal the one recorded in tests/data/golden_paper_path.json (docs/reliability.md, "The
same numbers on every machine").

By default two variants run: every difference at once (the oldest kernel, no SIMD dispatch, glibc's
SSE2 build, one thread) and two threads. `pytest -m cpus` runs each difference on its own as well,
every kernel this processor can run among them (≈ 5 more minutes on 2 cores).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
PROBE = HERE / "cross_cpu_probe.py"
GOLDEN = json.loads((HERE / "data" / "golden_paper_path.json").read_text())

# OpenBLAS kernel → the CPU flags it needs (/proc/cpuinfo names)
CORETYPES = {
    "Haswell": {"avx2", "fma"},
    "Zen": {"avx2"},
    "SkylakeX": {"avx512f"},
    "Sandybridge": {"avx"},
    "Nehalem": {"sse4_2"},
    "Prescott": {"pni"},  # SSE3
}


def cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.partition(":")[2].split())
    return set()


def openblas() -> bool:
    """numpy's BLAS is OpenBLAS (the wheels'), on x86-64: OPENBLAS_CORETYPE means something."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    return "openblas" in str(blas.get("name", "")).lower()


def coretypes() -> list[str]:
    """The OpenBLAS kernels this processor can run."""
    if not openblas():
        return []
    flags = cpu_flags()
    return [name for name, needs in CORETYPES.items() if needs <= flags]


def dispatched() -> str:
    """numpy's SIMD targets that this processor takes: NPY_DISABLE_CPU_FEATURES with them all turns them off."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


# glibc's math functions without their AVX2/FMA builds (the names of glibc < 2.33 and ≥ 2.33 both)
NO_FMA_LIBM = "glibc.cpu.hwcaps=-AVX2_Usable,-FMA_Usable,-AVX2,-FMA"


def glibc() -> bool:
    return platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"


def clean_env(**changes: str) -> dict[str, str]:
    """This process's environment without the variables under test, then `changes`."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("OPENBLAS_", "NPY_", "NUMBA_NUM_THREADS", "GLIBC_TUNABLES"))
    }
    env.update(changes)
    return env


def probe(env: dict[str, str], *names: str, timeout: float = 600) -> dict:
    done = subprocess.run(
        [sys.executable, str(PROBE), *names], env=env, capture_output=True, text=True, timeout=timeout, cwd=HERE
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def most_different() -> dict[str, str]:
    """Every difference this machine can emulate at once: Prescott's kernel, numpy without SIMD
    dispatch, glibc's SSE2 math and one thread."""
    env = clean_env(OPENBLAS_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    if coretypes():
        env["OPENBLAS_CORETYPE"] = "Prescott"
    if dispatched():
        env["NPY_DISABLE_CPU_FEATURES"] = dispatched()
    if glibc():
        env["GLIBC_TUNABLES"] = NO_FMA_LIBM
    return env


def variants() -> dict[str, dict[str, str]]:
    """Name → environment: each kernel this CPU runs, numpy without SIMD dispatch, glibc's SSE2
    math, 1 and 2 threads, each alone."""
    out = {f"OPENBLAS_CORETYPE={name}": clean_env(OPENBLAS_CORETYPE=name) for name in coretypes()}
    if dispatched():
        out["NPY_DISABLE_CPU_FEATURES"] = clean_env(NPY_DISABLE_CPU_FEATURES=dispatched())
    if glibc():
        out["GLIBC_TUNABLES (no FMA)"] = clean_env(GLIBC_TUNABLES=NO_FMA_LIBM)
    for threads in ("1", "2"):
        out[f"{threads} BLAS and numba threads"] = clean_env(OPENBLAS_NUM_THREADS=threads, NUMBA_NUM_THREADS=threads)
    return out


def default_variants() -> dict[str, dict[str, str]]:
    return {
        "every difference at once": most_different(),
        "2 BLAS and numba threads": clean_env(OPENBLAS_NUM_THREADS="2", NUMBA_NUM_THREADS="2"),
    }


def run_all(envs: dict[str, dict[str, str]], *names: str) -> dict[str, dict]:
    with ThreadPoolExecutor(max_workers=2) as pool:  # two at a time: the machines have two cores
        futures = {label: pool.submit(probe, env, *names) for label, env in envs.items()}
        return {label: f.result() for label, f in futures.items()}


QD = find_spec("ribs") is not None
EVOSAX = find_spec("evosax") is not None


def expected(*names: str) -> dict:
    return {name: GOLDEN["optimiser_probes"][name] if name != "smoke" else GOLDEN["smoke_history"] for name in names}


def test_the_variants_cover_the_kernels_and_dispatch_of_this_machine():
    """On an x86-64 OpenBLAS machine at least Prescott and Nehalem run, glibc's SSE2 build is among the
    variants on glibc, and the thread counts always vary."""
    names = variants()
    assert "1 BLAS and numba threads" in names and "2 BLAS and numba threads" in names
    if openblas() and "sse4_2" in cpu_flags():
        assert {"OPENBLAS_CORETYPE=Prescott", "OPENBLAS_CORETYPE=Nehalem"} <= set(names)
    if glibc():
        assert names["GLIBC_TUNABLES (no FMA)"]["GLIBC_TUNABLES"] == NO_FMA_LIBM
        assert most_different()["GLIBC_TUNABLES"] == NO_FMA_LIBM


def test_evolution_is_bit_identical_on_the_most_different_machine_and_with_two_threads():
    """§9: the smoke evolution, 300 CMA-ES generations at the paper's size and 100 of CMA-ME give the
    recorded digests with every difference at once, and with two threads."""
    names = ("smoke", "cma", "cma-me") if QD else ("smoke", "cma")
    want = expected(*names)
    for label, got in run_all(default_variants(), *names).items():
        assert got == want, label


@pytest.mark.cpus
def test_evolution_is_bit_identical_under_each_blas_kernel_simd_dispatch_libm_and_thread_count():
    """§9: the same probes under each difference alone (`pytest -m cpus`)."""
    names = ("smoke", "cma", "cma-me") if QD else ("smoke", "cma")
    want = expected(*names)
    for label, got in run_all(variants(), *names).items():
        assert got == want, label


@pytest.mark.slow
@pytest.mark.skipif(not EVOSAX, reason="evosax (the evosax extra) is not installed")
def test_evosax_strategies_are_bit_identical_on_the_most_different_machine():
    """§9: SNES and CMA_ES (its eigendecomposition in fixed order, XLA compiled for SSE4.2) give the
    recorded digests with every difference at once."""
    assert probe(most_different(), "evosax-snes", "evosax-cma") == expected("evosax-snes", "evosax-cma")


@pytest.mark.slow
def test_a_quick_preset_run_is_bit_identical_on_the_most_different_machine_we_can_emulate():
    """§9: run 0 of the quick preset (50 generations of λ 20) with every difference at once gives the
    recorded history."""
    assert probe(most_different(), "quick")["quick"] == GOLDEN["quick_run0"]
