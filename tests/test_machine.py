"""The machine in the record (docs/reliability.md, "The machine in the record"): machine.json in every
run and validation directory, tracked by its checksums, kept on resume, shown by the report and `check`."""

from __future__ import annotations

import copy as _copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import OUT, made_directory, run_cli
from hetswarm import integrity, machine
from hetswarm.evolve import rundir

EVOLVE = ("evolve", "smoke", "--duration", "5", "--generations", "2", "-q")
VALIDATE = ("--reps", "2", "--duration", "2", "--only", "ratios", "-q")


def cli(capsys, *args):
    return run_cli(capsys, *[str(a) for a in args])


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A smoke run directory (1 run, 2 generations) with a validation of the ratios only."""
    return made_directory(tmp_path_factory, "machine", [*EVOLVE, "--out", OUT], ["validate", OUT, *VALIDATE])


@pytest.fixture
def copy(made, tmp_path) -> Path:
    target = tmp_path / "r"
    shutil.copytree(made, target)
    return target


def elsewhere() -> dict:
    """This machine with another numpy and another OpenBLAS kernel: a machine the directory was not made on."""
    other = _copy.deepcopy(machine.current())
    other["versions"]["numpy"] = "2.2.6"
    for blas in other["blas"]:
        blas["kernel"] = "Sandybridge"
    return other


def test_a_run_and_its_validation_record_where_they_were_made_in_their_checksums(made):
    for root, command in ((made, "evolve"), (made / "validation", "validate")):
        record = json.loads((root / machine.FILE).read_text())
        assert record["format"] == "hetswarm-machine" and "unrecorded_before" not in record
        (session,) = record["sessions"]
        assert session["command"] == command and session["versions"]["numpy"] == np.__version__
        assert session["versions"]["cma"] == "4.5.0" and set(machine.PACKAGES) <= set(session["versions"])
        assert session["cpu"]["model"] and session["os"]["system"]
        assert any(b["owner"] == "numpy" and b["library"] for b in session["blas"])
        assert machine.FILE in integrity.listed(root) and integrity.verify(root) == []


def test_a_resume_keeps_the_first_record_and_adds_another_machine_once(copy, capsys, monkeypatch):
    first = {root: json.loads((root / machine.FILE).read_text()) for root in (copy, copy / "validation")}
    assert cli(capsys, *EVOLVE, "--out", copy)[0] == 0  # the same machine: nothing is added
    assert json.loads((copy / machine.FILE).read_text()) == first[copy]
    other = elsewhere()
    monkeypatch.setattr(machine, "current", lambda: other)
    for _ in range(2):  # twice on the other machine: one session added
        assert cli(capsys, *EVOLVE, "--out", copy)[0] == 0
        assert cli(capsys, "validate", copy, *VALIDATE)[0] == 0
    for root, command in ((copy, "evolve"), (copy / "validation", "validate")):
        sessions = json.loads((root / machine.FILE).read_text())["sessions"]
        assert sessions[0] == first[root]["sessions"][0] and len(sessions) == 2
        assert sessions[1]["versions"]["numpy"] == "2.2.6" and sessions[1]["command"] == command
        assert integrity.verify(root) == []
    code, out, _ = cli(capsys, "check", copy)  # this process has the other machine: the first sessions differ
    assert code == 0 and out.count(f"was made under numpy {np.__version__}; this process has 2.2.6") == 2


def test_check_names_each_difference_from_the_machine_a_directory_was_made_on(copy, capsys):
    record = json.loads((copy / machine.FILE).read_text())
    made_on = record["sessions"][0]
    made_on["versions"]["numpy"], made_on["versions"]["cma"] = "1.26.4", "4.0.0"
    made_on["blas"][0]["kernel"] = "Zen"
    made_on["cpu"]["flags"] = sorted(set(made_on["cpu"]["flags"]) | {"avx512f"})
    (copy / machine.FILE).write_text(json.dumps(record))
    code, out, _ = cli(capsys, "check", copy)
    assert code == 2 and "machine.json' is shorter than hetswarm wrote it" in out  # an edit is not trusted
    integrity.accept(copy, rundir.ROOT_FILES)  # what `hetswarm check --accept` does: the user vouches
    code, out, err = cli(capsys, "check", copy)
    assert code == 0 and "intact" in out, err
    lines = [line for line in out.splitlines() if line.startswith(repr(str(copy)) + " was made ")]
    assert f"{str(copy)!r} was made under numpy 1.26.4; this process has {np.__version__}" in lines
    assert f"{str(copy)!r} was made under cma 4.0.0; this process has 4.5.0" in lines
    assert any("was made with BLAS" in line and "(Zen kernel)" in line for line in lines)
    assert any("was made on a CPU with other flags: 1 that this one lacks (avx512f)" in line for line in lines)
    assert len(lines) == 1 + 4  # where it was made, then one line per difference
    assert not [line for line in out.splitlines() if "validation' was made under" in line]  # its own machine


def test_the_report_says_where_the_evolution_and_the_validation_were_made(copy, capsys):
    code, _, err = cli(capsys, "report", copy)
    assert code == 0, err
    section = (copy / "report.md").read_text().split("## Made on")[1].split("\n## ")[0]
    assert "| evolution, made |" in section and "| validation, made |" in section
    assert machine.current()["cpu"]["model"] in section and np.__version__ in section
    assert "Made on" in (copy / "report.html").read_text()


def test_a_directory_without_a_machine_record_still_works_and_says_so(copy, capsys):
    """An older hetswarm wrote no machine.json: check says so, the report says so, nothing fails; the
    next session's record is marked as not the first."""
    for root in (copy, copy / "validation"):
        (root / machine.FILE).unlink()
    assert cli(capsys, "check", copy, "--accept")[0] == 0  # as an older directory's lists are
    code, out, err = cli(capsys, "check", copy)
    assert code == 0 and out.count("has no machine.json: where it was made is not recorded") == 2, out + err
    code, _, err = cli(capsys, "report", copy)
    assert code == 0 and "Not recorded for the evolution" in (copy / "report.md").read_text(), err
    assert cli(capsys, *EVOLVE, "--out", copy)[0] == 0
    assert cli(capsys, "validate", copy, *VALIDATE)[0] == 0
    for root in (copy, copy / "validation"):
        assert json.loads((root / machine.FILE).read_text())["unrecorded_before"] is True
    code, out, _ = cli(capsys, "check", copy)
    assert code == 0 and out.count("was made by an older hetswarm; first recorded on") == 2


def test_a_damaged_machine_record_is_one_line_everywhere(copy, capsys):
    (copy / machine.FILE).write_text('{"format": "hetswarm-machine", "sessions": []}\n')
    integrity.accept(copy, rundir.ROOT_FILES)
    for argv in (("check", copy), ("report", copy), (*EVOLVE, "--out", copy)):
        code, out, err = cli(capsys, *argv)
        assert code == 2 and err.count("\n") == 1 and "machine.json' is damaged" in out + err, (argv, err)


def test_the_description_needs_no_proc_cpuinfo(monkeypatch):
    """macOS and Windows have no /proc/cpuinfo: the CPU is then platform's words, without flags."""
    monkeypatch.setattr(machine, "_cpuinfo", lambda: {})
    cpu = machine.describe()["cpu"]
    assert cpu["model"] and cpu["flags"] == [] and cpu["cores"] >= 1
