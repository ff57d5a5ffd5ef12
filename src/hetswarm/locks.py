"""One writer per directory (docs/reliability.md, "Two writers, one directory"): an flock on DIR/.lock.

A writer holds the lock exclusively and writes its pid and command into the file, so that a command it
refuses can name it: `evolve` in its run directory, `validate` and `report` in a validation directory
(the report draws the validation's figures there). A reader holds it shared: `validate` and `report` in
the run directory they read, so that they never read a checkpoint half-way and `evolve` never rewrites
what they are reading; any number of readers go together. The lock is taken without waiting: the
second command is refused at once, in one line. The OS releases a lock when its process ends, even on
SIGKILL; the file's content is only a note for that line, and stays behind.
"""

from __future__ import annotations

import json
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from hetswarm.errors import UserError

try:
    import fcntl
except ImportError:  # Windows has no flock: directories are not locked there
    fcntl = None

LOCK = ".lock"


def command_line(stage: str) -> str:
    """`hetswarm WORD` of this process when it is the hetswarm CLI (`reproduce` for its evolution stage),
    else `hetswarm STAGE` (a library call, a test)."""
    argv = sys.argv or [""]
    first = Path(argv[0])
    if first.name in ("hetswarm", "hetswarm.exe") or (first.name == "__main__.py" and first.parent.name == "hetswarm"):
        words = [a for a in argv[1:] if not a.startswith("-")]
        if words:
            return f"hetswarm {words[0]}"
    return f"hetswarm {stage}"


def _holder(path: Path) -> str:
    """ "`hetswarm validate` (pid 1234)" from the lock file, or "hetswarm process" when its note is
    missing, unreadable, or names a process that has ended."""
    try:
        note = json.loads(path.read_text(encoding="utf-8"))
        pid, command = int(note["pid"]), str(note["command"])
    except (OSError, ValueError, KeyError, TypeError):
        return "hetswarm process"
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return "hetswarm process"
    except PermissionError:  # it exists, as another user
        pass
    return f"`{command}` (pid {pid})"


def _readers_only(handle) -> bool:
    """Whether the lock an exclusive request could not get is held by readers only (a shared lock is
    still granted then)."""
    try:
        fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return False
    fcntl.flock(handle, fcntl.LOCK_UN)
    return True


def _open(path: Path, shared: bool):
    """The lock file, opened for an flock; None for a reader of a directory it cannot write (a
    read-only copy of someone's results: no writer can be there either)."""
    try:
        return open(path, "a", encoding="utf-8")
    except PermissionError:
        if shared and path.is_file():
            return open(path, encoding="utf-8")
        if shared:
            return None
        raise


def hold(directory, stage: str, *, shared: bool = False, hint: str = "wait for it to finish"):
    """The lock of DIRECTORY for this process, exclusive (a writer) or shared (a reader); UserError
    naming the other process if it cannot be had now. Close the returned handle to release it."""
    directory = Path(directory)
    path = directory / LOCK
    handle = _open(path, shared)
    if handle is None or fcntl is None:
        return handle
    try:
        fcntl.flock(handle, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
    except OSError:
        readers = not shared and _readers_only(handle)
        handle.close()
        if readers:
            raise UserError(
                f"{str(directory)!r} is being read by another hetswarm command (a `validate` or `report` of it); {hint}"
            ) from None
        raise UserError(f"another {_holder(path)} is writing {str(directory)!r}; {hint}") from None
    if not shared:  # the note a refused command reads to name this one
        note = {"pid": os.getpid(), "command": command_line(stage), "argv": sys.argv[:12]}
        handle.seek(0)
        handle.truncate()
        handle.write(json.dumps(note) + "\n")
        handle.flush()
    return handle


@contextmanager
def holding(directory, stage: str, *, shared: bool = False, hint: str = "wait for it to finish"):
    """`hold` for the length of a `with` block."""
    handle = hold(directory, stage, shared=shared, hint=hint)
    try:
        yield
    finally:
        if handle is not None:
            handle.close()


__all__ = ["LOCK", "command_line", "hold", "holding"]
