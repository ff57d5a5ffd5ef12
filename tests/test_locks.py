"""Two writers, one directory (docs/reliability.md): a second process that writes, or reads what is being
written, is refused in one line naming the other (hetswarm.locks). The other is a real process."""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pytest

from conftest import OUT, made_directory, run_cli
from hetswarm import locks

EVOLVE = ("evolve", "smoke", "--duration", "5", "--generations", "2", "-q")
VALIDATE = ("--reps", "2", "--duration", "2", "--only", "ratios", "-q")
LIMIT_S = 120  # the holding process is killed after this, whatever happens in the test


def cli(capsys, *args):
    return run_cli(capsys, *[str(a) for a in args])


@contextmanager
def held_elsewhere(directory: Path, stage: str, shared: bool = False):
    """Another process holding DIRECTORY's lock (as `hetswarm STAGE` would) until the block ends; its pid."""
    code = (
        "import sys\nfrom hetswarm import locks\n"
        f"held = locks.hold({str(directory)!r}, {stage!r}, shared={shared})\n"
        "print('held', flush=True)\nsys.stdin.read()\n"  # until the test closes its stdin
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    timer = threading.Timer(LIMIT_S, proc.kill)
    timer.start()
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc.pid
    finally:
        proc.stdin.close()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        timer.cancel()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    return made_directory(tmp_path_factory, "locks", [*EVOLVE, "--out", OUT], ["validate", OUT, *VALIDATE])


@pytest.fixture
def copy(made, tmp_path) -> Path:
    target = tmp_path / "r"
    shutil.copytree(made, target)
    return target


def files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_validate_and_report_are_refused_while_a_validate_writes_the_validation(copy, capsys):
    val = copy / "validation"
    with held_elsewhere(val, "validate") as pid:
        before = files(copy)
        for argv in (("validate", copy, *VALIDATE), ("report", copy)):
            code, _, err = cli(capsys, *argv)
            assert code == 2 and err.count("\n") == 1, (argv, err)
            assert f"another `hetswarm validate` (pid {pid}) is writing {str(val)!r}; wait for it to finish" in err
        assert files(copy) == before  # the refused commands wrote nothing, not even the lock's note
    assert cli(capsys, "report", copy)[0] == 0  # the other one ended: the lock went with it
    assert cli(capsys, "validate", copy, *VALIDATE)[0] == 0


def test_a_validation_is_refused_while_evolve_writes_the_run_directory(copy, capsys):
    with held_elsewhere(copy, "evolve") as pid:
        for argv in (("validate", copy, *VALIDATE), ("report", copy), (*EVOLVE, "--out", copy)):
            code, _, err = cli(capsys, *argv)
            assert code == 2 and err.count("\n") == 1, (argv, err)
            assert f"another `hetswarm evolve` (pid {pid}) is writing {str(copy)!r}" in err, (argv, err)
    assert cli(capsys, *EVOLVE, "--out", copy)[0] == 0


def test_readers_go_together_and_keep_evolve_out(copy, capsys):
    """A `validate` reading the run directory (a shared lock) lets a report read it too; `evolve` waits."""
    with held_elsewhere(copy, "validate", shared=True):
        code, _, err = cli(capsys, *EVOLVE, "--out", copy)
        assert code == 2 and f"{str(copy)!r} is being read by another hetswarm command" in err, err
        assert cli(capsys, "report", copy)[0] == 0


def test_the_note_names_the_cli_command_the_process_runs(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["/usr/local/bin/hetswarm", "reproduce", "--scale", "quick"])
    assert locks.command_line("evolve") == "hetswarm reproduce"  # its evolution stage is reproduce's
    monkeypatch.setattr(sys, "argv", ["-c"])
    assert locks.command_line("evolve") == "hetswarm evolve"


def test_a_validation_written_into_the_run_directory_itself_does_not_refuse_its_own_process(copy, capsys):
    """`--out RUNS_DIR`: the reader's lock and the writer's would be one file; the writer's covers both."""
    code, _, err = cli(capsys, "validate", copy, "--out", copy, *VALIDATE)
    assert code == 0, err
    code, _, err = cli(capsys, "report", copy, "--validation", copy)
    assert code == 0, err
