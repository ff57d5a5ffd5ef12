"""`reproduce`: evolve + validate + report in one command (docs/reproduce.md)."""

import re
import subprocess
import sys

import pytest

from hetswarm.cli import main
from hetswarm.experiments.scales import VALIDATION_SCALES
from hetswarm.experiments.tidy import read_rows

HETSWARM = [sys.executable, "-m", "hetswarm"]  # the installed package, whichever venv runs the tests


def test_every_scale_has_a_validation_scale_and_a_config():
    """The scales of `reproduce` are the config presets, and paper uses SPEC §8's 60 repetitions."""
    from hetswarm.config import load_config

    assert set(VALIDATION_SCALES) == {"smoke", "quick", "paper"}
    assert VALIDATION_SCALES["paper"].reps == 60 and VALIDATION_SCALES["paper"].duration is None
    for name in VALIDATION_SCALES:
        assert list(load_config(name).task.counts) == [10, 10]  # validation needs a 2-group controller


def test_unknown_scale_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--scale", "huge", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "unknown scale 'huge'" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_reproduce_smoke_end_to_end(tmp_path):
    """smoke: evolution, validation and report; tables hold numbers; the last line names the report."""
    out = tmp_path / "smoke"
    done = subprocess.run(
        [*HETSWARM, "reproduce", "--scale", "smoke", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert last.endswith(f"report: {out / 'report.html'}")
    md = (out / "report.md").read_text()
    assert (out / "report.html").is_file() and (out / "best.json").is_file()
    table_lines = [line for line in md.splitlines() if line.startswith("| ") and not line.startswith("|---")]
    assert len(table_lines) > 40
    numeric = [line for line in table_lines if re.search(r"\d\.\d{2,3}", line)]
    assert len(numeric) > 30 and not re.search(r"\bnan\b", md.lower())
    assert "Evolution (§7" in md  # the evolution section (numbers from progress.csv, Figure 5 when available)
    assert len(read_rows(out / "validation" / "ratios" / "episodes.csv")) == 30 * VALIDATION_SCALES["smoke"].reps
