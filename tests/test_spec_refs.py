"""Every "SPEC §N" in the code, the tests and the docs names a section of docs/spec.md that exists.

docs/spec.md numbers its sections with `## N.` headings; a subsection N.M is the M-th item of a
numbered list at the start of a line inside section N (§8's "4. **Adaptive controller**" is §8.4), or
a `### N.M` heading. References to the paper's own sections ("paper §3.5, §4.2", "the paper's §3.5 /
§4.2") are not SPEC's and are skipped: a run of references right after "paper" or "paper's".
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "docs" / "spec.md"
S = "\N{SECTION SIGN}"  # written as an escape so this file's own examples are not read as references

_SECTION = re.compile(r"^##\s+(\d+)\.\s", re.M)
_SUBHEADING = re.compile(r"^###\s+(\d+)\.(\d+)\b")
_ITEM = re.compile(r"^(\d+)\.\s")
_REF = S + r"(\d+(?:\.\d+)*)"
# a run of references joined by ",", "/", "–", "and", …: "§3–§6", "§8.2, §8.4–§8.6", "§7 / §9"
_RUN = re.compile(_REF + r"(?:\s*(?:,|/|–|-|&|and|or)\s*" + _REF + r")*")
_ONE = re.compile(_REF)
_PAPER = re.compile(r"\bpaper(?:'s|’s)?\s*$", re.I)


def spec_sections(text: str) -> set[str]:
    """The section numbers a spec text defines: "5" for `## 5.`, "8.4" for the 4th numbered item of §8."""
    found: set[str] = set()
    section = None
    for line in text.splitlines():
        if m := _SECTION.match(line):
            section = m.group(1)
            found.add(section)
        elif m := _SUBHEADING.match(line):
            found.add(f"{m.group(1)}.{m.group(2)}")
        elif section is not None and (m := _ITEM.match(line)):
            found.add(f"{section}.{m.group(1)}")
    return found


def spec_references(text: str) -> list[tuple[int, str]]:
    """(line, number) of every SPEC reference in a text, in order; the paper's own sections left out."""
    refs = []
    for run in _RUN.finditer(text):
        before = text[max(0, run.start() - 40) : run.start()]
        if _PAPER.search(before):
            continue
        line = text.count("\n", 0, run.start()) + 1
        for ref in _ONE.finditer(run.group(0)):
            refs.append((line + run.group(0).count("\n", 0, ref.start()), ref.group(1)))
    return refs


def unresolved(sections: set[str], name: str, text: str) -> list[str]:
    """`name:line: §X` for each reference of `text` that is not among `sections`."""
    return [f"{name}:{line}: {S}{ref}" for line, ref in spec_references(text) if ref not in sections]


def _citing_files() -> list[Path]:
    files = sorted((ROOT / "src" / "hetswarm").rglob("*.py"))
    files += sorted((ROOT / "tests").glob("*.py"))
    files += [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    return files


def test_spec_has_sections_1_to_11_in_order():
    """docs/spec.md keeps the brief's numbering: `## 1.` … `## 11.`, and §8's items 8.1 … 8.7."""
    text = SPEC.read_text(encoding="utf-8")
    assert [int(n) for n in _SECTION.findall(text)] == list(range(1, 12))
    assert {f"8.{i}" for i in range(1, 8)} <= spec_sections(text)


def test_every_spec_reference_resolves_to_a_section_of_docs_spec_md():
    """Each § in src/hetswarm, tests, README.md and docs/*.md is a heading or §8 item of docs/spec.md."""
    sections = spec_sections(SPEC.read_text(encoding="utf-8"))
    bad = []
    for path in _citing_files():
        bad += unresolved(sections, str(path.relative_to(ROOT)), path.read_text(encoding="utf-8"))
    assert not bad, "SPEC references with no section in docs/spec.md:\n" + "\n".join(bad)


def test_the_check_reports_a_missing_section_and_a_missing_item():
    """A synthetic spec with sections 1 and 2 (items 2.1, 2.2): a missing section and item are reported by line."""
    spec = "# t\n\n## 1. One\n\ntext\n\n## 2. Two\n\n1. **a** x\n2. **b** y\n   3. indented, not an item\n"
    assert spec_sections(spec) == {"1", "2", "2.1", "2.2"}
    source = (
        f"x = 1  # {S}1: fine\n"
        f'"""{S}2.2 and {S}3."""\n'
        f"# {S}1–{S}2.3, and the paper {S}3.5, {S}4.2 is not SPEC's\n"
        f"the paper's {S}3.5 /\n{S}4.2 neither, but SPEC {S}7 is\n"
    )
    assert unresolved(spec_sections(spec), "f.py", source) == [
        f"f.py:2: {S}3",
        f"f.py:3: {S}2.3",
        f"f.py:5: {S}7",
    ]


def test_a_subsection_heading_counts_as_a_subsection():
    """`### 8.4 …` defines §8.4 as a numbered item would."""
    assert spec_sections("## 8. V\n\n### 8.4 Adaptive\n") == {"8", "8.4"}
