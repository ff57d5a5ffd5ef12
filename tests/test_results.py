"""The copies of the studies' small files (hetswarm.experiments.results) and the page written from
them, docs/findings.md (examples/verdict.py): the copies are what hetswarm wrote, byte for byte, and
every number of the page is read from them, none typed (docs/results/README.md)."""

from __future__ import annotations

import csv
import importlib.util
import json
import re
from pathlib import Path

import pytest

from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.experiments import results

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
COPIES = sorted(p.parent for p in RESULTS.rglob(results.RECORD))


def _verdict():
    spec = importlib.util.spec_from_file_location("verdict", ROOT / "examples" / "verdict.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True)  # NaN written as NaN on both sides


# ---- the documented copies --------------------------------------------------------------------


def test_docs_results_holds_the_copies_the_page_is_written_from():
    names = {p.relative_to(RESULTS).as_posix() for p in COPIES}
    assert "paper" in names and any(n.startswith("periods/") for n in names)


@pytest.mark.parametrize("copy", COPIES, ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_each_copy_is_byte_for_byte_what_hetswarm_wrote(copy):
    """Every copied file matches the checksum list its study wrote beside it (docs/reliability.md)."""
    assert results.problems(copy) == []


@pytest.mark.parametrize("copy", [p for p in COPIES if (p / "replicate.json").is_file()], ids=lambda p: p.name)
def test_a_copied_replication_re_derives_its_seeds_and_its_table(copy):
    """The per-seed verdicts and effects recomputed from the copied episodes.csv files are those of
    the replication's own replication.json once it is complete (docs/replication.md)."""
    from hetswarm.experiments.replication import summarise

    settings, records = results.replication_records(copy)
    assert records, "a copied replication with no validated seed"
    assert [r["seed"] for r in records] == settings["seeds"][: len(records)]
    if (copy / "replication.json").is_file():
        table = json.loads((copy / "replication.json").read_text(encoding="utf-8"))
        assert canonical(records) == canonical(table["seeds"])
        assert canonical(summarise(records)) == canonical(table["summary"])


def test_findings_page_and_readme_are_their_templates_filled_from_the_copies():
    """docs/findings.md and the README's "What we found" are exactly what `examples/verdict.py render`
    writes from docs/results/ now."""
    verdict = _verdict()
    values = verdict.context()
    assert (ROOT / "docs" / "findings.md").read_text(encoding="utf-8") == verdict.page_text(values)
    assert (ROOT / "README.md").read_text(encoding="utf-8") == verdict.readme_text(values)


@pytest.mark.parametrize("template", ["findings.template.md", "readme.template.md"])
def test_the_template_types_no_result(template):
    """Every result on the page comes through a placeholder: the template's own text holds no decimal
    number, no percentage and no 'k of n' (the paper's numbers, too, come from experiments.paper)."""
    text = (RESULTS / template).read_text(encoding="utf-8")
    prose = re.sub(r"\{\{[^}]*\}\}", "", text)
    prose = re.sub(r"§\d+(\.\d+)*", "", prose)
    for pattern in (r"\d[.,]\d", r"\d\s*%", r"\d+ of \d+", r"[+−-]\d"):
        assert not re.search(pattern, prose), (pattern, re.search(pattern, prose).group(0))
    verdict = _verdict()
    names = set(re.findall(r"\{\{([^}]*)\}\}", text))
    assert names <= set(verdict.context()), names - set(verdict.context())


def test_an_unknown_placeholder_is_an_error_not_a_blank():
    verdict = _verdict()
    with pytest.raises(KeyError, match="nothing_like_this"):
        verdict.fill("a {{nothing_like_this}} b", {})
    assert verdict.fill("x {{a.b}} y", {"a.b": "1"}) == "x 1 y"


# ---- export and problems on a small study ---------------------------------------------------------


def _study(root: Path) -> Path:
    """A directory of the shape hetswarm writes: checksum lists at two levels, tables and bulk."""
    integrity.write_files(root, {"settings.json": b"{}", "figures/forest.png": b"png", "figures/forest.pdf": b"pdf"})
    integrity.write_files(
        root / "seed-1",
        {"best.json": b"{}", "runs/run_000/history.npz": b"npz", "validation/a/episodes.csv": b"x\n1\n"},
    )
    integrity.write_files(root / "seed-1" / "validation", {"retest/replay.html": b"<html>", "summary.md": b"# s\n"})
    (root / "seed-1" / "report.html").write_text("not in a checksum list")
    return root


def test_export_copies_the_tables_and_lists_and_leaves_the_bulk(tmp_path):
    source = _study(tmp_path / "study")
    copied = results.export(source, tmp_path / "copy")
    assert copied == sorted(
        [
            "checksums.json",
            "settings.json",
            "figures/forest.png",
            "seed-1/checksums.json",
            "seed-1/best.json",
            "seed-1/validation/a/episodes.csv",
            "seed-1/validation/checksums.json",
            "seed-1/validation/summary.md",
        ]
    )
    assert results.problems(tmp_path / "copy") == []
    for rel in copied:
        assert (tmp_path / "copy" / rel).read_bytes() == (source / rel).read_bytes()


def test_export_again_leaves_an_unchanged_copy_as_it_was(tmp_path):
    """Exporting a study again rewrites nothing, its record's date included, until a file changes:
    a repository that keeps the copy sees only what the study changed."""
    source = _study(tmp_path / "study")
    results.export(source, tmp_path / "copy")
    record = tmp_path / "copy" / results.RECORD
    before = {p: p.read_bytes() for p in (tmp_path / "copy").rglob("*") if p.is_file()}
    stamped = json.loads(record.read_text(encoding="utf-8"))
    stamped["copied"] = "2000-01-01T00:00:00Z"  # as if copied long ago
    record.write_text(json.dumps(stamped), encoding="utf-8")
    before[record] = record.read_bytes()
    results.export(source, tmp_path / "copy")
    assert {p: p.read_bytes() for p in (tmp_path / "copy").rglob("*") if p.is_file()} == before
    integrity.write_files(source / "seed-1", {"best.json": b'{"fitness": 1}'})
    results.export(source, tmp_path / "copy")
    assert json.loads(record.read_text(encoding="utf-8"))["copied"] != "2000-01-01T00:00:00Z"
    assert (tmp_path / "copy" / "seed-1" / "best.json").read_bytes() == b'{"fitness": 1}'
    assert results.problems(tmp_path / "copy") == []


def test_export_without_figures_copies_the_tables_alone(tmp_path):
    """A copy kept for one experiment's numbers (docs/physics.md's transfer re-tests) leaves out even
    the figures the top checksum list names, and still proves itself."""
    source = _study(tmp_path / "study")
    copied = results.export(source, tmp_path / "copy", figures=False)
    assert "figures/forest.png" not in copied and "seed-1/validation/a/episodes.csv" in copied
    assert results.problems(tmp_path / "copy") == []
    assert ".png" not in json.loads((tmp_path / "copy" / results.RECORD).read_text(encoding="utf-8"))["rule"]


def test_problems_names_a_changed_a_missing_and_a_stray_file(tmp_path):
    results.export(_study(tmp_path / "study"), tmp_path / "copy")
    copy = tmp_path / "copy"
    (copy / "seed-1" / "best.json").write_bytes(b"{ }")
    (copy / "settings.json").unlink()
    (copy / "seed-1" / "notes.txt").write_text("mine")
    assert sorted(results.problems(copy)) == [
        "seed-1/best.json: not the bytes its checksum list records",
        "seed-1/notes.txt: not part of the copy",
        "settings.json: missing",
    ]
    assert results.problems(tmp_path) == [f"{str(tmp_path)!r} is no copy of a study (no results.json)"]


def test_export_again_brings_a_copy_up_to_date_and_drops_what_the_study_dropped(tmp_path):
    source = _study(tmp_path / "study")
    results.export(source, tmp_path / "copy")
    integrity.write_files(source / "seed-1", {"best.json": b'{"new": 1}'})
    manifest = integrity.read_manifest(source)
    del manifest["settings.json"]
    integrity._save(source, manifest)
    (source / "settings.json").unlink()
    results.export(source, tmp_path / "copy")
    assert (tmp_path / "copy" / "seed-1" / "best.json").read_bytes() == b'{"new": 1}'
    assert not (tmp_path / "copy" / "settings.json").exists()
    assert results.problems(tmp_path / "copy") == []


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing", "does not exist"),
        ("inside", "must lie outside the study"),
        ("occupied", "holds files that are no copy of a study"),
        ("unlisted", "holds no checksum list"),
        ("pending", "is being written"),
    ],
)
def test_export_refuses_with_one_line_and_writes_nothing(tmp_path, case, message):
    source = _study(tmp_path / "study")
    dest = tmp_path / "copy"
    if case == "missing":
        source = tmp_path / "nowhere"
    elif case == "inside":
        dest = source / "copy"
    elif case == "occupied":
        dest.mkdir()
        (dest / "mine.txt").write_text("keep me")
    elif case == "unlisted":
        source = tmp_path / "plain"
        source.mkdir()
        (source / "a.csv").write_text("x\n")
    else:
        manifest = integrity.read_manifest(source / "seed-1")
        manifest["best.json"]["pending"] = manifest["best.json"].pop("sha256") and integrity.UNKNOWN
        integrity._save(source / "seed-1", manifest)
    with pytest.raises(UserError, match=message) as err:
        results.export(source, dest)
    assert "\n" not in str(err.value)
    if case == "occupied":
        assert [p.name for p in dest.iterdir()] == ["mine.txt"]
    elif case != "inside":
        assert not dest.exists()


def read_csv_rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _signed(x: float) -> str:
    return f"{x:+.3f}".replace("-", "−")  # docs/physics.md writes a minus sign


@pytest.mark.parametrize("copy", sorted((RESULTS / "transfer").glob("*-seed-*")), ids=lambda p: p.name)
def test_the_transfer_tables_of_docs_physics_are_the_copied_summaries(copy):
    """Each row of docs/physics.md's measured transfer gap (fitness and order, kinematic and mujoco,
    the paired gap with its interval and p) is the copied `transfer/summary.csv` of its re-test."""
    rows = {(r["variant"], r["metric"]): r for r in read_csv_rows(copy / "transfer" / "summary.csv")}
    page = (ROOT / "docs" / "physics.md").read_text(encoding="utf-8")
    for variant in dict.fromkeys(v for v, _ in rows):
        cells = []
        for metric in ("fitness", "order"):
            r = {k: float(v) for k, v in rows[(variant, metric)].items() if k not in ("variant", "metric")}
            if metric == "fitness":
                cells += [
                    f"{r['kinematic_mean']:.3f} ± {r['kinematic_sd']:.3f}",
                    f"{r['mujoco_mean']:.3f} ± {r['mujoco_sd']:.3f}",
                ]
            cells.append(
                f"{_signed(r['gap'])} [{_signed(r['gap_low'])}, {_signed(r['gap_high'])}], {r['p_paired']:#.2g}"
            )
        row = f"| {variant} | " + " | ".join(cells) + " |"
        assert row in page, row


@pytest.mark.parametrize("seed_dir", ["paper/seed-3", "released/seed-1"])
def test_a_documented_seed_evolves_again_to_its_first_generation(capsys, tmp_path, seed_dir):
    """§9: run 0 of a documented paper-scale seed, evolved again here from its own config.toml, gives
    its first generation's row of progress.csv character for character: the copies are this code's
    numbers (the replication ran on earlier trees of the same bits), on whatever CPU runs the test."""
    from conftest import run_cli

    folder = RESULTS / seed_dir
    code, _, err = run_cli(
        capsys,
        "evolve",
        str(folder / "config.toml"),
        "--generations",
        "1",
        "--runs",
        "1",
        "--out",
        str(tmp_path / "r"),
        "-q",
    )
    assert code == 0, err
    again = (tmp_path / "r" / "runs" / "run_000" / "progress.csv").read_text(encoding="utf-8").splitlines()
    documented = (folder / "runs" / "run_000" / "progress.csv").read_text(encoding="utf-8").splitlines()
    assert again == documented[:2]
