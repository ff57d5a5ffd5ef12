"""The repository speaks of itself: no "issue N" that only the project's tracker could resolve.

A reader of the repository has no tracker. What an issue number pointed at is written out instead:
a SPEC §, a docs/ page or section, a test, or the guarantee itself in plain words.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# folders and files checked, relative to the repository root: everything a reader of the repository reads
COVERED = ("src", "tests", "benchmarks", "docs", "README.md", "pyproject.toml")
MENTION = re.compile(r"\bissues?\s*#?\d+", re.I)
TEXT = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".yml", ".yaml", ".json", ".js", ".html", ".css", ".sh"}


def mentions(name: str, text: str) -> list[str]:
    """`name:line: words` for each "issue N" / "issues N" / "issue #N" in `text`."""
    return [f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}" for m in MENTION.finditer(text)]


def _generated(part: str) -> bool:
    """A folder that tools write, not the project: caches, build metadata, hidden folders."""
    return part == "__pycache__" or part.endswith(".egg-info") or part.startswith(".")


def covered_files() -> list[Path]:
    """The text files under COVERED, this file left out (it names the pattern it looks for)."""
    files = []
    for entry in COVERED:
        path = ROOT / entry
        found = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        files += [p for p in found if p.suffix in TEXT and not any(map(_generated, p.relative_to(ROOT).parts))]
    return [p for p in files if p.resolve() != Path(__file__).resolve()]


def test_no_file_names_an_issue_number():
    """Every file under COVERED says what it means instead of "issue N"."""
    assert all((ROOT / entry).exists() for entry in COVERED), COVERED
    bad = []
    for path in covered_files():
        bad += mentions(str(path.relative_to(ROOT)), path.read_text(encoding="utf-8", errors="replace"))
    assert not bad, "say what these point at (a SPEC §, a docs/ section, a test) instead:\n" + "\n".join(bad)


def test_the_check_finds_each_form_and_leaves_other_words():
    """Found, by line: "issue 8", "Issues 12", "issue #3"; left alone: "tissue 5", "issue-free", "issued 4"."""
    text = "a (issue 8)\nIssues 12 and 13\nsee issue #3\ntissue 5, an issue-free run, issued 4\n"
    assert mentions("f.md", text) == ["f.md:1: issue 8", "f.md:2: Issues 12", "f.md:3: issue #3"]
