"""When a Dask cluster fails under a running command: one line of ours, not distributed's tracebacks.

docs/reliability.md ("Dask faults"): a scheduler that goes away, no worker for `--dask-timeout`
seconds, or a chunk whose workers all died stop the command with one `error:` line (exit 2) that
names the scheduler, what is kept and how to resume. `Watchdog` looks at the scheduler from a
thread of its own, so that a scheduler that stops answering cannot hang the evaluation threads;
they only read what it saw (`check`), every `evaluate.WAIT_S`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time

from hetswarm import limits
from hetswarm.errors import UserError

DEFAULT_TIMEOUT = 300.0  # seconds without a worker (or the scheduler's answer) before a command stops
CONNECT_S = 10.0  # seconds the scheduler has to answer the first time (a mistyped address fails fast)
NOTE_S = 30.0  # say that we wait for workers every NOTE_S seconds (or every quarter timeout, if sooner)
POLL_S = 1.0  # seconds between looks at the scheduler's workers
NOISY = ("distributed", "tornado")  # loggers whose lines say, in tracebacks, what our one line says


def check_timeout(value) -> float:
    """--dask-timeout as seconds: a finite number > 0 and at most a day."""
    return limits.check_number("--dask-timeout", value, 0.0, limits.MAX_DASK_TIMEOUT, low_open=True, why="seconds")


class DaskLost(UserError):
    """Evaluation on Dask cannot go on; the finished generations are on disk and a rerun resumes them.

    `problem` says what happened, `kept` (set by the loop, which knows the run directory) where
    the finished work is.
    """

    def __init__(self, problem: str, kept=None):
        self.problem, self.kept = problem, kept
        where = f" in {kept}" if kept is not None else ""
        super().__init__(
            f"{problem}; the finished generations are kept{where}: run the same command again to resume, "
            "with --dask once the cluster is back or without --dask (the same numbers, locally)"
        )

    def keeping(self, out_dir) -> DaskLost:
        return self if self.kept is not None else DaskLost(self.problem, out_dir)


def _drop(record: logging.LogRecord) -> bool:
    return False


@contextlib.contextmanager
def quiet_distributed():
    """distributed's and tornado's log lines off for the block, restored after.

    Each of their configured loggers has its own stderr handler (distributed's config), so the
    handlers are filtered as well as the loggers disabled: a logger created inside the block
    propagates to a filtered handler, and no further.
    """
    import distributed  # noqa: F401 - importing it configures the loggers and handlers to silence

    manager = logging.Logger.manager.loggerDict
    prefixes = tuple(f"{name}." for name in NOISY)
    loggers = [logging.getLogger(name) for name in NOISY]
    loggers += [
        lg for name, lg in list(manager.items()) if isinstance(lg, logging.Logger) and name.startswith(prefixes)
    ]
    saved = [(lg, lg.disabled, lg.propagate) for lg in loggers]
    handlers = {h for lg in loggers for h in lg.handlers}
    for lg in loggers:
        lg.disabled = True
    for lg in loggers[: len(NOISY)]:
        lg.propagate = False
    for h in handlers:
        h.addFilter(_drop)
    try:
        yield
    finally:
        for h in handlers:
            h.removeFilter(_drop)
        for lg, disabled, propagate in saved:
            lg.disabled, lg.propagate = disabled, propagate


class Watchdog:
    """The health of one client's cluster: is the scheduler there, and has it a worker?

    A thread asks the scheduler for its workers every POLL_S and says, every NOTE_S, that it is
    waiting while there is none; `check` (from the evaluation threads) raises `DaskLost` once the
    connection is gone or the wait has lasted `timeout` seconds. The first reason found is every
    thread's reason, so concurrent runs stop with the same line.
    """

    def __init__(self, client, address: str, timeout: float, notify, threads: int = 1):
        self.client, self.address, self.timeout, self.notify = client, address, timeout, notify
        self.threads = max(1, threads)  # worker threads when last there were workers: how to chunk
        self.lost: DaskLost | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        now = time.monotonic()
        self._answered = now  # the scheduler's last answer
        self._staffed = now  # the last time a worker was connected
        self._notes = 0  # waiting lines said since a worker was last seen
        self._thread = threading.Thread(target=self._run, name="hetswarm-dask-watch", daemon=True)
        self._thread.start()

    @property
    def note_every(self) -> float:
        return min(NOTE_S, self.timeout / 4)  # a short --dask-timeout still says, more than once, that it waits

    @property
    def poll_every(self) -> float:
        return min(POLL_S, self.timeout / 20)  # several looks between a short timeout's notes

    def _run(self) -> None:
        while not self._stop.wait(self.poll_every):
            if self.client.status != "running":
                return  # `check` reports it; asking a closed client would only fail
            try:
                threads = self.client.nthreads()
            except Exception:  # noqa: BLE001 - no answer is what `_answered` measures
                continue
            self._seen(len(threads), sum(threads.values()), time.monotonic())

    def _seen(self, workers: int, threads: int, now: float) -> None:
        self._answered = now
        if workers:
            self.threads = max(1, threads)
            if self._notes:
                self.notify(f"{workers} Dask worker{'s' if workers > 1 else ''} connected to {self.address}: going on")
            self._staffed, self._notes = now, 0
            return
        waited = now - self._staffed
        if waited >= (self._notes + 1) * self.note_every and waited < self.timeout:
            self._notes += 1
            self.notify(
                f"waiting for a Dask worker: none has been connected to {self.address} for {_seconds(waited)} s; "
                f"stopping after {self.timeout:g} s without one (--dask-timeout)"
            )

    def check(self) -> None:
        """Raise `DaskLost` if the scheduler is gone, or silent or without workers for `timeout` seconds."""
        if self.lost is None:
            now = time.monotonic()
            if self.client.status != "running":
                self.trip(f"lost the connection to the Dask scheduler at {self.address}")
            elif now - self._answered > self.timeout:
                self.trip(
                    f"the Dask scheduler at {self.address} has not answered for {self.timeout:g} s (--dask-timeout)"
                )
            elif now - self._staffed > self.timeout:
                self.trip(
                    f"no Dask worker has been connected to {self.address} for {self.timeout:g} s (--dask-timeout)"
                )
        if self.lost is not None:
            raise self.lost

    def explain(self, exc: BaseException) -> DaskLost | None:
        """The `DaskLost` behind an exception a Dask call raised, or None if it is not the cluster's."""
        from distributed import KilledWorker

        if self.lost is not None:
            return self.lost
        if isinstance(exc, KilledWorker):
            return self.trip(
                f"every Dask worker that ran {exc.task} died while running it (see the workers' logs: out of memory?)"
            )
        connection = (OSError, TimeoutError, asyncio.CancelledError)  # CommClosedError is an OSError
        if self.client.status != "running" or isinstance(exc, connection) or _cancelled(exc):
            return self.trip(f"lost the connection to the Dask scheduler at {self.address}")
        return None

    def trip(self, problem: str) -> DaskLost:
        with self._lock:
            if self.lost is None:
                self.lost = DaskLost(problem)
            return self.lost

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2 * self.poll_every)  # a thread stuck in a call to a dead scheduler is a daemon


def _seconds(value: float) -> str:
    return f"{value:.0f}" if value >= 10 else f"{value:.1f}"


def _cancelled(exc: BaseException) -> bool:
    from concurrent.futures import CancelledError

    return isinstance(exc, CancelledError)
