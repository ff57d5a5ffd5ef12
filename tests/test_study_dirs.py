"""The replication and ablation directories as objects (docs/architecture.md, "Stored results are objects").

Each opens verified once, loads its table on first use, and is written through; a seed's or a
variant's report finds the study around it, or None. No evolution runs here: the tables are written
from rows made up for the purpose.
"""

from __future__ import annotations

import json

import pytest

from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.experiments.study_dirs import AblationDirectory, ReplicationDirectory
from hetswarm.report.ablation import write_ablation_report

SETTINGS = {"scale": "smoke", "seed": 0, "select": "training"}
ROWS = [{"model": "paper", "report": "paper/report.html", "verdicts": {"aggregate": "holds"}}]


def test_an_ablation_is_written_and_opened_through_its_object(tmp_path):
    """write_table records ablation.json and its pages in the checksums; open verifies them, rows load once."""
    page = write_ablation_report(AblationDirectory(tmp_path, SETTINGS), ROWS, SETTINGS)
    assert page == tmp_path / "ablation.html" and page.is_file()
    assert set(integrity.listed(tmp_path)) == set(AblationDirectory.FILES)
    opened = AblationDirectory.open(tmp_path)
    assert opened.rows == ROWS and AblationDirectory.looks_like(tmp_path)
    assert AblationDirectory.around(tmp_path / "paper").rows == ROWS


def test_a_run_directory_outside_a_study_has_none_around_it(tmp_path):
    assert AblationDirectory.around(tmp_path / "run") is None
    assert ReplicationDirectory.around(tmp_path / "seed-1") is None


def test_a_changed_ablation_table_is_one_line_naming_it(tmp_path):
    """A table changed after it was written fails its checksum; one accepted but not hetswarm's is 'damaged'."""
    write_ablation_report(tmp_path, ROWS, SETTINGS)
    (tmp_path / AblationDirectory.TABLE).write_text(json.dumps({"variants": "x"}))
    with pytest.raises(UserError, match="ablation.json"):
        AblationDirectory.open(tmp_path)
    integrity.accept(tmp_path, list(AblationDirectory.FILES))
    with pytest.raises(UserError, match="is damaged: not the ablation table"):
        _ = AblationDirectory.open(tmp_path).rows


def test_a_directory_without_a_table_is_refused_naming_the_file(tmp_path):
    with pytest.raises(UserError, match="holds no replication.json: run the same command again"):
        ReplicationDirectory.open(tmp_path)


def test_a_replication_is_prepared_writing_nothing_and_resumes_only_its_own_settings(tmp_path):
    """prepare: a fresh or empty folder is no resume; the same settings are; others and foreign folders are one line."""
    settings = {"scale": "smoke", "model": "paper", "seeds": [1, 2], "seed": 0, "select": "training"}
    out = tmp_path / "r"
    assert not ReplicationDirectory.prepare(out, settings).resuming and not out.exists()
    ReplicationDirectory(out, settings).write_settings()
    assert ReplicationDirectory.prepare(out, settings).resuming
    assert set(integrity.listed(out)) == {ReplicationDirectory.SETTINGS}
    with pytest.raises(UserError, match=r"other settings \(seeds: \[1, 2\] → \[1\]\)"):
        ReplicationDirectory.prepare(out, settings | {"seeds": [1]})
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "notes.txt").write_text("mine")
    with pytest.raises(UserError, match="not a replication directory"):
        ReplicationDirectory.prepare(tmp_path / "f", settings)


def test_a_replications_checksum_list_names_its_own_files_and_no_machine(tmp_path):
    """`hetswarm check` lists a study's own files without opening it; the machine is recorded in its members."""
    (scope,) = ReplicationDirectory.checksum_lists(tmp_path)
    assert scope.root == tmp_path and scope.files() == [] and scope.machine is None
    (tmp_path / "replicate.json").write_text("{}")
    (tmp_path / "seed-3").mkdir()
    assert scope.files() == ["replicate.json"] and ReplicationDirectory.members(tmp_path) == [tmp_path / "seed-3"]
