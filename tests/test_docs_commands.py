"""Every `hetswarm` command of the README and docs/ works from an empty directory on a fresh
install, as a new user types it, only scaled down (docs/reliability.md)."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HETSWARM = [sys.executable, "-m", "hetswarm"]
# in the order a reader meets them; later commands read what earlier ones wrote
DOCUMENTS = (
    "README.md",
    "docs/model.md",
    "docs/evolution.md",
    "docs/optimisers.md",
    "docs/validation.md",
    "docs/reproduce.md",
    "docs/replication.md",
    "docs/viewer.md",
    "docs/reliability.md",
    "docs/performance.md",
    "docs/tasks.md",
)
SKIPPED = ("tcp://", "$", "--dask")  # a cluster's address: docs/slurm.md, not runnable here


def documented_commands(document: str) -> list[str]:
    """The `hetswarm …` lines of the document's ```bash blocks (continuations joined, comments cut)."""
    text = (ROOT / document).read_text(encoding="utf-8")
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" # ")[0].strip()
            if line.startswith("pip install") and "&&" in line:
                line = line.split("&&", 1)[1].strip()  # the install is the test environment's own
            if line.startswith("hetswarm ") and not any(s in line for s in SKIPPED):
                commands.append(line)
    return commands


def _set(words: list[str], flag: str, value: str) -> list[str]:
    if flag in words:
        words[words.index(flag) + 1] = value
        return words
    return words + [flag, value]


def scaled_down(command: str) -> list[str]:
    """The same command at smoke scale: what it reads and writes, and its options, stay the same."""
    words = shlex.split(command)[1:]
    name = words[0]
    words = [w for w in words if w != "--open"]  # no browser here
    if name == "reproduce":
        words = _set(words, "--scale", "smoke")
    elif name == "replicate":
        # one seed: that the command runs as documented (two seeds and their pooling: tests/test_replicate.py)
        words = _set(_set(words, "--scale", "smoke"), "--seeds", "1")
    elif name == "evolve":
        if "--preset" in words:
            preset = words[words.index("--preset") + 1]
            if "--out" not in words:
                words += ["--out", f"runs/{preset}"]  # where the documented run lands, read by later commands
            words = _set(words, "--preset", "smoke")
        if "--generations" in words:
            words = _set(words, "--generations", "2")
        words = _set(words, "--duration", "10") + ["--quiet"]
    elif name == "validate":
        words = _set(_set(words, "--reps", "2"), "--duration", "10")
    elif name == "simulate":
        words = _set(words, "--duration", "20")
    elif name == "bench" and "--scaling" in words:
        words = _set(_set(_set(words, "--sizes", "10,20"), "--min-seconds", "0.01"), "--duration", "1")
        words = _set(words, "--repeats", "1")
    elif name == "bench":
        words += ["--repeats", "1", "--reference-steps", "5"]
    elif name == "video":
        words = _set(_set(words, "--speed", "60"), "--size", "120") + ["--no-progress"]
    return words


def run_documents(folder: Path, documents) -> list[str]:
    """Each command once: a command that several documents give (the same words, scaled down) runs
    where a reader first meets it; running it again would only resume what it wrote."""
    ran = []
    seen = set()
    (folder / "my.toml").write_text((ROOT / "src/hetswarm/presets/smoke.toml").read_text().replace('"smoke"', '"mine"'))
    for document in documents:
        for command in documented_commands(document):
            if " --controller best.json" in command and not (folder / "best.json").exists():
                shutil.copy(folder / "runs" / "paper" / "best.json", folder / "best.json")  # the user's own file
            words = scaled_down(command)
            if tuple(words) in seen:
                ran.append(command)
                continue
            seen.add(tuple(words))
            done = subprocess.run(HETSWARM + words, cwd=folder, capture_output=True, text=True, timeout=300)
            assert done.returncode == 0, f"{document}: `{command}` (run as {words}) failed:\n{done.stderr}"
            assert "Traceback" not in done.stderr, done.stderr
            ran.append(command)
    return ran


@pytest.mark.slow
def test_quick_start_runs_from_an_empty_directory(tmp_path):
    """The README's first command, at smoke scale, in a directory with nothing in it (no runs/)."""
    first = documented_commands("README.md")[0]
    assert first == "hetswarm reproduce --scale quick"
    done = subprocess.run(HETSWARM + scaled_down(first), cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1].endswith("report: runs/reproduce-smoke/report.html")
    assert (tmp_path / "runs" / "reproduce-smoke" / "report.html").is_file()


@pytest.mark.slow
def test_every_documented_command_runs_from_an_empty_directory(tmp_path):
    """README and docs/: each command in turn, in one empty directory, exit 0 and no traceback."""
    ran = run_documents(tmp_path, DOCUMENTS)
    assert len(ran) >= 25
    assert (tmp_path / "runs" / "paper" / "report.html").is_file()
