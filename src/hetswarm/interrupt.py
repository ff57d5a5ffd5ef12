"""Ctrl-C and SIGTERM: stop promptly, in every thread, and say so (docs/reliability.md).

The CLI installs `handling()` around a command. A signal sets `STOP` and raises `Interrupted`
in the main thread; other threads (concurrent runs, Dask waits) and the kernel's chunk loop
call `check()` between units of work, so the whole command unwinds within a kernel chunk.
`Interrupted` is a BaseException: no `except Exception` on the way can swallow it, and every
atomic write on the way removes its temp file (hetswarm.io).
"""

from __future__ import annotations

import contextlib
import signal
import threading

STOP = threading.Event()
_received: list[int] = []


class Interrupted(BaseException):
    """The command was stopped by a signal; `exit_code` is 128 + the signal's number."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # 130 for SIGINT, 143 for SIGTERM

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def _handler(signum, frame) -> None:
    _received.append(signum)
    STOP.set()
    raise Interrupted(signum)


def check() -> None:
    """Raise `Interrupted` if a signal arrived: for threads and loops between units of work."""
    if STOP.is_set():
        raise Interrupted(_received[0] if _received else signal.SIGINT)


@contextlib.contextmanager
def handling():
    """SIGINT and SIGTERM raise `Interrupted` while the block runs; the old handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    STOP.clear()
    _received.clear()
    old = {sig: signal.signal(sig, _handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        STOP.clear()
        _received.clear()
