"""Dask faults (docs/reliability.md, "Dask faults"): a real scheduler and workers on 127.0.0.1.

A scheduler killed mid-run, workers killed mid-run, or no worker at all: `hetswarm evolve --dask`
stops with one `error:` line (exit 2), no traceback and no line of distributed's; the run
directory is intact and resuming without Dask ends bit-identical to an uninterrupted run. Every
process a test starts is killed in its `finally`, and every wait is bounded.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import run_cli
from hetswarm.errors import UserError
from hetswarm.evolve.dask_watch import DaskLost, Watchdog, check_timeout, quiet_distributed

START_S = 60.0  # the longest a scheduler, a worker or a run's first generations may take to appear
STOP_S = 60.0  # the longest a stopped evolve may take to exit
# smoke, shrunk: 2 runs of short generations (~0.3 s each on one worker), many enough to be mid-run
SMALL = ["--runs", "2", "--popsize", "4", "--reps", "2", "--duration", "10", "--seed", "3"]
WAITING = (  # the address and the timeout go in; the seconds waited come out
    r"waiting for a Dask worker: none has been connected to {} for ([0-9.]+) s; "
    r"stopping after {} s without one \(--dask-timeout\)"
)
COMPARED = ("best.json", "runs/run_000/history.npz", "runs/run_001/history.npz", "runs/run_001/progress.csv")


def wait_until(condition, what: str, timeout: float = START_S, procs=()) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        dead = [p for p in procs if p.poll() is not None]
        assert not dead, f"{what}: a process ended first ({[p.args[:4] for p in dead]})"
        assert time.monotonic() < deadline, f"{what}: not after {timeout:.0f} s"
        time.sleep(0.02)


class Cluster:
    """`dask scheduler` and `dask worker` processes on 127.0.0.1, all killed by `close`."""

    def __init__(self, tmp_path: Path):
        self.tmp, self.procs, self.workers = tmp_path, [], []
        file = tmp_path / "scheduler.json"
        self.scheduler = self._start(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", file], "scheduler"
        )
        wait_until(lambda: file.is_file() and file.stat().st_size > 0, "the scheduler's address", procs=self.procs)
        wait_until(lambda: _address(file) is not None, "the scheduler's address", procs=self.procs)
        self.address = _address(file)
        assert self.address.startswith("tcp://127.0.0.1:"), self.address

    def _start(self, args: list, name: str) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
        env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
        proc = subprocess.Popen([sys.executable, "-m", "dask", *map(str, args)], stdout=log, stderr=log, env=env)
        self.procs.append(proc)
        return proc

    def add_worker(self) -> subprocess.Popen:
        args = ["worker", self.address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"]
        args += ["--preload", "hetswarm.evolve.dask_worker"]  # hetswarm imported while evolve starts, not after
        self.workers.append(self._start(args, f"worker{len(self.workers)}"))
        return self.workers[-1]

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
        for proc in self.procs:
            proc.wait(timeout=STOP_S)


def _address(file: Path) -> str | None:
    try:
        return json.loads(file.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.fixture
def cluster(tmp_path):
    made = Cluster(tmp_path)
    try:
        yield made
    finally:
        made.close()


def evolve(tmp_path: Path, out: Path, *args) -> subprocess.Popen:
    """`hetswarm evolve --preset smoke` in its own process; its stdout and stderr in files beside `out`."""
    argv = [sys.executable, "-m", "hetswarm", "evolve", "--preset", "smoke", "--out", out, "--quiet", *SMALL, *args]
    stdout, stderr = open(tmp_path / "evolve.out", "wb"), open(tmp_path / "evolve.err", "wb")  # noqa: SIM115
    proc = subprocess.Popen(list(map(str, argv)), stdout=stdout, stderr=stderr)
    stdout.close(), stderr.close()
    return proc


def finished(proc: subprocess.Popen, tmp_path: Path) -> tuple[int, str]:
    """Wait (bounded) for `proc`; return its exit code and its stderr."""
    try:
        proc.wait(timeout=STOP_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"evolve did not stop within {STOP_S:.0f} s: {(tmp_path / 'evolve.err').read_text()}")
    return proc.returncode, (tmp_path / "evolve.err").read_text()


def generations_done(out: Path, run: int = 0) -> int:
    try:
        return json.loads((out / "runs" / f"run_{run:03d}" / "status.json").read_text())["generations_done"]
    except (OSError, ValueError, KeyError):
        return 0


def assert_clean(err: str) -> None:
    """No traceback, no bug report, no line of distributed's logging."""
    assert "Traceback" not in err and "this is a bug" not in err, err
    assert "distributed." not in err and " - ERROR - " not in err and " - INFO - " not in err, err


def assert_lost_scheduler(code: int, err: str, address: str, kept: Path) -> None:
    """Exit 2 and one clean line naming the scheduler and the directory whose generations are kept."""
    assert code == 2, err
    assert_clean(err)
    assert err.count("\n") == 1, err
    assert err.startswith(
        f"error: lost the connection to the Dask scheduler at {address}; the finished generations are kept in {kept}:"
    ), err


def assert_intact(capsys, out: Path) -> None:
    code, stdout, err = run_cli(capsys, "check", str(out))
    assert code == 0 and "intact" in stdout, stdout + err


def keeps_and_resumes(capsys, tmp_path: Path, out: Path, generations: int) -> None:
    """The run directory is intact; the same command without --dask resumes it to the files of an
    uninterrupted local run (SPEC §9: where an episode ran does not change its numbers)."""
    assert_intact(capsys, out)
    argv = ["evolve", "--preset", "smoke", *SMALL, "--generations", str(generations), "--quiet"]
    assert run_cli(capsys, *argv, "--out", str(out))[0] == 0
    assert run_cli(capsys, *argv, "--out", str(tmp_path / "uninterrupted"))[0] == 0
    for name in COMPARED:
        assert (out / name).read_bytes() == (tmp_path / "uninterrupted" / name).read_bytes(), name


@pytest.mark.slow
def test_a_scheduler_killed_mid_run_is_one_line_and_a_local_resume_is_bit_identical(tmp_path, capsys, cluster):
    cluster.add_worker()
    out, generations = tmp_path / "run", 12
    proc = evolve(tmp_path, out, "--generations", generations, "--dask", cluster.address)
    try:
        wait_until(lambda: generations_done(out) >= 2, "two generations on Dask", procs=[proc])
        cluster.scheduler.kill()  # SIGKILL: no goodbye to the client
        code, err = finished(proc, tmp_path)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert_lost_scheduler(code, err, cluster.address, out)
    assert err.split(f"kept in {out}:", 1)[1].startswith(" run the same command again to resume"), err
    assert "without --dask" in err
    assert 2 <= generations_done(out) < generations
    keeps_and_resumes(capsys, tmp_path, out, generations)


@pytest.mark.slow
def test_workers_killed_mid_run_wait_with_a_line_then_stop_at_the_timeout(tmp_path, capsys, cluster):
    worker = cluster.add_worker()
    out, generations = tmp_path / "run", 12
    proc = evolve(tmp_path, out, "--generations", generations, "--dask", cluster.address, "--dask-timeout", 2)
    try:
        wait_until(lambda: generations_done(out) >= 2, "two generations on Dask", procs=[proc])
        worker.terminate()  # what `kill` or the end of a batch job's walltime sends
        killed = time.monotonic()
        code, err = finished(proc, tmp_path)
        took = time.monotonic() - killed
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 2, err
    assert_clean(err)
    lines = err.splitlines()
    assert len(lines) >= 2, err
    assert all(re.fullmatch(WAITING.format(re.escape(cluster.address), "2"), line) for line in lines[:-1]), err
    assert lines[-1].startswith(
        f"error: no Dask worker has been connected to {cluster.address} for 2 s (--dask-timeout); "
        f"the finished generations are kept in {out}"
    ), err
    assert took < 2 + 10, f"stopped {took:.1f} s after the workers"  # the timeout, and closing the client
    assert 2 <= generations_done(out) < generations
    assert_intact(capsys, out)


@pytest.mark.slow
def test_a_scheduler_without_workers_is_waited_for_then_given_up(tmp_path, cluster):
    """No worker ever: lines at intervals (every half timeout when it is short), then the one error."""
    out = tmp_path / "run"
    started = time.monotonic()
    code, err = finished(
        evolve(tmp_path, out, "--generations", 3, "--dask", cluster.address, "--dask-timeout", 2), tmp_path
    )
    assert code == 2, err
    assert_clean(err)
    *waiting, last = err.splitlines()
    said = [float(re.fullmatch(WAITING.format(re.escape(cluster.address), "2"), line).group(1)) for line in waiting]
    assert len(said) >= 2 and said == sorted(said) and said[0] >= 0.5, err  # every quarter of a short timeout
    assert last.startswith(f"error: no Dask worker has been connected to {cluster.address} for 2 s"), err
    assert time.monotonic() - started < 2 + 30  # the wait, the CLI's start-up and closing
    assert not (out / "runs" / "run_000" / "history.npz").exists()


@pytest.mark.parametrize("command", ["evolve", "reproduce", "replicate", "ablate"])
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "86401", "soon"])
def test_bad_dask_timeouts_are_one_line_before_anything_is_written(tmp_path, capsys, command, value):
    out = tmp_path / "never"
    first = ["--preset", "smoke"] if command == "evolve" else ["--scale", "smoke"]
    code, _, err = run_cli(capsys, command, *first, "--out", str(out), "--dask", "local:1", "--dask-timeout", value)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
    assert "--dask-timeout" in err and not out.exists()


def test_the_timeout_is_a_positive_finite_number_of_seconds():
    assert check_timeout(0.5) == 0.5 and check_timeout(86_400) == 86_400.0
    for bad in (0, -3.0, math.nan, math.inf, 86_401, True, "5"):
        with pytest.raises(UserError, match="--dask-timeout must be a finite number > 0"):
            check_timeout(bad)


class FakeClient:
    """What the watchdog asks of a `distributed.Client`: its status and its workers' threads."""

    def __init__(self, workers: int = 0):
        self.status, self.workers = "running", workers

    def nthreads(self) -> dict:
        return {f"tcp://127.0.0.1:{9000 + i}": 1 for i in range(self.workers)}


def test_the_watchdog_says_it_waits_says_when_workers_are_back_and_trips_once_for_every_thread():
    notes: list[str] = []
    client = FakeClient(workers=0)
    watch = Watchdog(client, "tcp://127.0.0.1:1", 0.8, notes.append)
    try:
        wait_until(lambda: notes, "a waiting line", timeout=5)
        assert notes[0].startswith("waiting for a Dask worker: none has been connected to tcp://127.0.0.1:1")
        client.workers = 2
        wait_until(lambda: len(notes) == 2, "workers back", timeout=5)
        assert notes[1] == "2 Dask workers connected to tcp://127.0.0.1:1: going on"
        watch.check()  # workers again: nothing to raise
        client.workers = 0
        deadline = time.monotonic() + 5
        with pytest.raises(DaskLost, match="no Dask worker has been connected") as first:
            while time.monotonic() < deadline:
                watch.check()
                time.sleep(0.02)
        with pytest.raises(DaskLost) as again:
            watch.check()
        assert again.value is first.value  # concurrent runs stop with the same line
    finally:
        watch.close()


def test_a_lost_connection_and_workers_that_all_died_are_the_clusters_other_errors_are_ours():
    from distributed import KilledWorker

    client = FakeClient(workers=1)
    watch = Watchdog(client, "tcp://127.0.0.1:1", 60.0, lambda line: None)
    try:
        assert watch.explain(ZeroDivisionError()) is None  # a bug in a chunk keeps its traceback
        worker = type("W", (), {"address": "tcp://127.0.0.1:2"})()
        lost = watch.explain(KilledWorker("hetswarm-x-run0-gen3-chunk1", worker, 3))
        assert "every Dask worker that ran hetswarm-x-run0-gen3-chunk1 died" in str(lost)
        assert lost.keeping(Path("runs/x")).kept == Path("runs/x") and "kept in runs/x:" in str(lost.keeping("runs/x"))
    finally:
        watch.close()
    client = FakeClient(workers=1)
    watch = Watchdog(client, "tcp://127.0.0.1:1", 60.0, lambda line: None)
    try:
        client.status = "connecting"  # what distributed sets when the scheduler's connection drops
        with pytest.raises(DaskLost, match="lost the connection to the Dask scheduler at tcp://127.0.0.1:1"):
            watch.check()
    finally:
        watch.close()


def test_distributed_is_silent_inside_the_block_and_as_before_after():
    import distributed  # noqa: F401 - its import sets up the loggers and their handlers

    seen: list[str] = []

    class Collect(logging.Handler):  # stands for the stderr handlers distributed's config adds
        def emit(self, record):
            seen.append(record.getMessage())

    names = ("distributed", "distributed.client", "tornado.application")
    collect = Collect()
    for name in names:
        logging.getLogger(name).addHandler(collect)
    client_log = logging.getLogger("distributed.client")
    before = (client_log.disabled, logging.getLogger("distributed").propagate)
    try:
        with quiet_distributed():
            client_log.error("inside")
            logging.getLogger("distributed.comm.made_inside").error("inside too")
            logging.getLogger("tornado.application").error("inside as well")
        assert seen == []
        assert (client_log.disabled, logging.getLogger("distributed").propagate) == before
        client_log.error("after")
        assert "after" in seen
    finally:
        for name in names:
            logging.getLogger(name).removeHandler(collect)


@pytest.mark.slow
def test_a_killed_scheduler_is_one_line_for_replicate_too(tmp_path, capsys, cluster):
    """reproduce, replicate and ablate evolve through the same loop: the same line, their own directory."""
    cluster.add_worker()
    out = tmp_path / "rep"
    argv = [sys.executable, "-m", "hetswarm", "replicate", "--scale", "smoke", "--seeds", "1", "--out", out, "--quiet"]
    err_file = tmp_path / "evolve.err"
    with open(err_file, "wb") as stderr:
        proc = subprocess.Popen([*map(str, argv), "--dask", cluster.address], stdout=subprocess.DEVNULL, stderr=stderr)
    try:
        seed_dir = next_seed_dir(out, proc)
        wait_until(lambda: generations_done(seed_dir) >= 1, "a generation on Dask", procs=[proc])
        cluster.scheduler.kill()
        code, err = finished(proc, tmp_path)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert_lost_scheduler(code, err, cluster.address, seed_dir)
    assert_intact(capsys, seed_dir)


def next_seed_dir(out: Path, proc: subprocess.Popen) -> Path:
    wait_until(lambda: any(out.glob("seed-*")), "a seed's run directory", procs=[proc])
    return next(out.glob("seed-*"))
