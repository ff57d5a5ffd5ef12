"""Ctrl-C (SIGINT) and SIGTERM stop a command promptly, with one line and exit 130 / 143, and
what is on disk resumes to the uninterrupted result (docs/reliability.md)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hetswarm.config import load_config
from hetswarm.evolve import finished_best, run_experiment
from hetswarm.experiments.validate import run_validation

PYTHON = [sys.executable, "-m", "hetswarm"]
SIGNALS = [pytest.param(signal.SIGINT, 130, id="SIGINT"), pytest.param(signal.SIGTERM, 143, id="SIGTERM")]
PROMPT_S = 3.0  # a kernel chunk is ≈ 0.3 s; the rest is a shared, noisy machine's slack


def start(args, cwd) -> subprocess.Popen:
    return subprocess.Popen(
        PYTHON + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def wait_for(condition, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"finished before the signal: {proc.communicate()}"
        assert time.monotonic() < deadline, "the command never reached the point to interrupt"
        time.sleep(0.01)


def interrupt(proc: subprocess.Popen, signum: int) -> tuple[float, str]:
    """Send `signum`; return the seconds until the process ended and its stderr."""
    sent = time.monotonic()
    proc.send_signal(signum)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the command did not stop within 30 s of the signal") from None
    return time.monotonic() - sent, err


def assert_one_line(err: str, signum: int, resumable: bool) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"interrupted by {signal.Signals(signum).name}: "), err
    assert ("run the same command again to resume" in lines[0]) == resumable, err
    assert "Traceback" not in err


def generations_done(out: Path, run: int = 0) -> int:
    try:
        return json.loads((out / "runs" / f"run_{run:03d}" / "status.json").read_text())["generations_done"]
    except (OSError, ValueError, KeyError):
        return 0


def no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.rglob(".*.tmp")]


@pytest.mark.parametrize("signum, code", SIGNALS)
def test_long_simulate_stops_inside_its_batch(tmp_path, signum, code):
    """A batch of ≈ 15 s of work answers the signal within a kernel chunk, writing nothing."""
    proc = start(
        ["simulate", "--reps", 400, "--duration", 1200, "--trace", tmp_path / "t.npz", "--trace-every", 100], tmp_path
    )
    time.sleep(4.0)  # imports and the kernel's cache load, then well inside the batch
    assert proc.poll() is None
    took, err = interrupt(proc, signum)
    assert proc.returncode == code
    assert took < PROMPT_S, f"took {took:.2f} s"
    assert_one_line(err, signum, resumable=False)
    assert not (tmp_path / "t.npz").exists() and no_temp_files(tmp_path)


@pytest.fixture(scope="module")
def evolve_config(tmp_path_factory):
    """A small experiment whose generations take ≈ 0.2 s, and its uninterrupted result."""
    folder = tmp_path_factory.mktemp("evolve")
    config = load_config(
        "smoke", {"name": "interrupted", "popsize": 8, "reps": 2, "generations": 8, "duration": 200.0, "seed": 5}
    )
    path = folder / "interrupted.toml"
    path.write_text(config.to_toml())
    run_experiment(config, folder / "reference", quiet=True)
    return path, folder / "reference"


@pytest.mark.parametrize("signum, code", SIGNALS)
def test_evolve_stops_and_resumes_bit_identical(tmp_path, evolve_config, signum, code):
    """§7: interrupted mid-run, the same command again ends with the uninterrupted run's files."""
    path, reference = evolve_config
    out = tmp_path / "out"
    args = ["evolve", path, "--out", out, "--quiet"]
    proc = start(args, tmp_path)
    wait_for(lambda: generations_done(out) >= 2, proc)
    took, err = interrupt(proc, signum)
    assert proc.returncode == code, err
    assert took < PROMPT_S, f"took {took:.2f} s"
    assert_one_line(err, signum, resumable=True)
    assert 2 <= generations_done(out) < 8 and no_temp_files(out)
    again = subprocess.run(PYTHON + [str(a) for a in args], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    for name in ("best.json", "runs/run_000/history.npz", "runs/run_000/best.json", "runs/run_000/progress.csv"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


@pytest.fixture(scope="module")
def evolved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evolved")
    run_experiment(load_config("smoke", {"seed": 3}), folder, quiet=True)
    return folder


@pytest.mark.parametrize("signum, code", SIGNALS)
def test_validate_stops_and_resumes_to_the_same_tables(tmp_path, evolved, signum, code):
    """§8: an interrupted validation keeps its finished conditions; re-running completes it to the
    tables an uninterrupted validation writes."""
    reference = tmp_path / "reference"
    settings = {"reps": 8, "seed": 1, "duration": 60.0, "only": "ratios", "echo": lambda _: None}
    run_validation(finished_best(evolved), reference, **settings)
    out = tmp_path / "val"
    args = ["validate", evolved, "--only", "ratios", "--reps", 8, "--seed", 1, "--duration", 60, "--out", out, "-q"]
    proc = start(args, tmp_path)
    wait_for(lambda: (out / "ratios" / "episodes.csv").is_file(), proc)
    took, err = interrupt(proc, signum)
    assert proc.returncode == code, err
    assert took < PROMPT_S, f"took {took:.2f} s"
    assert_one_line(err, signum, resumable=True)
    assert no_temp_files(out)
    again = subprocess.run(PYTHON + [str(a) for a in args], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    for name in ("ratios/episodes.csv", "ratios/summary.csv"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", SIGNALS)
def test_reproduce_stops_in_evolution_and_resumes(tmp_path, signum, code):
    """`reproduce` interrupted in its evolution stage resumes from there to the report."""
    out = tmp_path / "rp"
    args = ["reproduce", "--scale", "smoke", "--out", out, "-q"]
    proc = start(args, tmp_path)
    wait_for(lambda: generations_done(out) >= 1, proc)
    took, err = interrupt(proc, signum)
    assert proc.returncode == code, err
    assert took < PROMPT_S, f"took {took:.2f} s"
    assert err.strip().splitlines()[-1].startswith(f"interrupted by {signal.Signals(signum).name}: ")
    again = subprocess.run(PYTHON + [str(a) for a in args], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert (out / "report.html").is_file()


def test_in_process_main_restores_the_signal_handlers(capsys):
    """The CLI's handlers are the command's only: after it, Ctrl-C is the caller's again."""
    from hetswarm.cli import main

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit):
        main(["simulate", "--reps", "0"])
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    capsys.readouterr()


def test_an_internal_bug_keeps_its_traceback_and_asks_for_a_report(capsys, monkeypatch):
    """Not a user error: the traceback is shown, with a line asking to report it (exit 1)."""
    import hetswarm.sim.batch as batch
    from hetswarm.cli import main

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(batch, "run_batch", broken)
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--duration", "1"])
    err = capsys.readouterr().err
    assert exc.value.code == 1
    assert "Traceback" in err and "ZeroDivisionError: a bug" in err
    assert err.strip().splitlines()[-1].startswith("hetswarm: this is a bug in hetswarm")


def test_os_errors_are_one_line(capsys, monkeypatch):
    """Disk full and the like, wherever they surface, are one `error:` line and exit 2."""
    import errno

    import hetswarm.sim.batch as batch
    from hetswarm.cli import main

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/data/out.npz")

    monkeypatch.setattr(batch, "run_batch", full)
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--duration", "1"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err == "error: /data/out.npz: No space left on device\n"


def test_evolve_on_a_local_dask_cluster_stops_with_one_line(tmp_path, evolve_config):
    """With `--dask local:2` the workers leave Ctrl-C to the client: one line, no worker tracebacks,
    and the cluster listens on the loopback interface only."""
    path, reference = evolve_config
    out = tmp_path / "out"
    proc = start(["evolve", path, "--out", out, "--quiet", "--dask", "local:2", "--runs", 2], tmp_path)
    wait_for(lambda: generations_done(out) >= 1, proc)
    took, err = interrupt(proc, signal.SIGINT)
    assert proc.returncode == 130, err
    assert took < 10.0, f"took {took:.2f} s"  # includes closing the cluster
    assert_one_line(err, signal.SIGINT, resumable=True)


def test_local_dask_cluster_is_loopback_only():
    from hetswarm.evolve.evaluate import make_evaluator

    evaluator = make_evaluator("local:1")
    try:
        addresses = [evaluator.client.scheduler.address, *evaluator.client.nthreads()]
        assert all(a.startswith("tcp://127.0.0.1:") for a in addresses), addresses
    finally:
        evaluator.close()
