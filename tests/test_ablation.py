"""`hetswarm ablate` and `--model` through the pipeline (docs/fidelity.md)."""

import json

import pytest

from conftest import run_cli
from hetswarm.errors import UserError
from hetswarm.experiments.ablation import FINDINGS, holds_under, parse_aspects, table_markdown, variants
from hetswarm.experiments.tidy import read_rows
from hetswarm.model.fidelity import ASPECTS


def test_the_variants_are_the_paper_each_aspect_alone_and_all_together():
    assert variants() == ["paper", *(f"paper+{a}" for a in ASPECTS), "released"]
    assert variants(parse_aspects("spawn,network")) == ["paper", "paper+network", "paper+spawn", "paper+network+spawn"]
    assert variants(parse_aspects("wheels")) == ["paper", "paper+wheels"]


@pytest.mark.parametrize(
    "text, message",
    [("bogus", "unknown aspect 'bogus'"), ("spawn,spawn", "named twice"), (",", "no aspect")],
)
def test_bad_aspect_lists_are_one_error(text, message):
    with pytest.raises(UserError, match=message):
        parse_aspects(text)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["ablate", "--aspects", "wheels,bogus"], "unknown aspect 'bogus'"),
        (["ablate", "--scale", "huge"], "unknown scale 'huge'"),
        (["ablate", "--select", "best"], "select"),
        (["validate", "nowhere", "--model", "paper+nope"], "nope"),
        (["reproduce", "--model", "sideways"], "unknown model 'sideways'"),
        (["evolve", "--preset", "smoke", "--model", "released", "--controller", "mlp"], "controller kind 'released'"),
    ],
)
def test_bad_ablation_and_model_options_exit_2_writing_nothing(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and err.count("error:") == 1 and message in err
    assert not (tmp_path / "runs").exists()


def _row(model, **verdicts):
    return {"model": model, "report": f"{model}/report.html", "verdicts": verdicts, "best_training_fitness": 0.3}


def test_holds_under_lists_the_variants_by_verdict():
    rows = [
        _row("paper", specialisation="holds", aggregate="does not hold"),
        _row("paper+spawn", specialisation="partly", aggregate="holds"),
        _row("released", specialisation="holds"),
    ]
    lines = holds_under(rows)
    assert lines["specialisation"] == "holds under: paper, released; partly under: paper+spawn"
    assert lines["aggregate"] == "holds under: paper+spawn"
    assert lines["mixed_far"] == "holds under: none"
    text = table_markdown(rows)
    assert "[paper+spawn](paper+spawn/report.html)" in text
    assert all(claim in text for claim in FINDINGS.values())


@pytest.mark.slow
def test_ablate_smoke_evolves_validates_and_tabulates_each_variant_and_resumes(capsys, tmp_path, monkeypatch):
    """Two variants end to end: each a full run directory under its model, the table, the HTML page,
    "holds under" in each variant's report, `check` intact, and a second call that only re-reads."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "ablate", "--scale", "smoke", "--aspects", "light_cell", "-q")
    assert code == 0, err
    root = tmp_path / "runs" / "ablate-smoke"
    table = json.loads((root / "ablation.json").read_text())
    assert [r["model"] for r in table["variants"]] == ["paper", "paper+light_cell"]
    for row in table["variants"]:
        run = root / row["model"]
        assert json.loads((run / "best.json").read_text())["task"]["model"] == row["model"]
        rows = read_rows(run / "validation" / "ratios" / "episodes.csv")
        assert {r["model"] for r in rows} == {row["model"]}
        assert "adaptive_diff" in row and "retest_training" in row and "specialisation" in row["verdicts"]
        report = (run / "report.md").read_text()
        assert f"- Model `{row['model']}`" in report and "across the ablation" in report
    assert "[paper+light_cell](paper+light_cell/report.html)" in (root / "ablation.md").read_text()
    page = (root / "ablation.html").read_text()
    assert "<table>" in page and "<script" not in page
    assert run_cli(capsys, "check", str(root))[0] == 0
    before = (root / "paper" / "runs" / "run_000" / "history.npz").read_bytes()
    code, out, err = run_cli(capsys, "ablate", "--scale", "smoke", "--aspects", "light_cell")
    assert code == 0, err
    assert "done earlier, skipped" in out
    assert (root / "paper" / "runs" / "run_000" / "history.npz").read_bytes() == before
    # another validation seed on the same directory is refused before anything runs
    code, _, err = run_cli(capsys, "ablate", "--scale", "smoke", "--aspects", "light_cell", "--seed", "3")
    assert code == 2 and "other settings" in err


@pytest.mark.slow
def test_reproduce_under_the_released_model_records_it_everywhere(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "reproduce", "--scale", "smoke", "--model", "released", "-q", "--out", "r")
    assert code == 0, err
    manifest = json.loads((tmp_path / "r/validation/manifest.json").read_text())
    assert manifest["model"] == "released" and manifest["training"]["controller"] == "released"
    assert manifest["regulator"]["label"] == "released" and manifest["regulator"]["period"] == 0.1
    assert "[model]" in (tmp_path / "r/config.toml").read_text()
    rows = read_rows(tmp_path / "r/validation/scalability/episodes.csv")
    models = {r["n_robots"]: r["model"] for r in rows}
    assert models == {10: "released", 20: "released", 50: "released-spawn"}  # N = 50: the paper's spawn
    report = (tmp_path / "r/report.md").read_text()
    assert "- Model `released`: the authors' released code in network, wheels" in report
    # validating the same run under another network is refused; under the paper's wheels it runs
    code, _, err = run_cli(capsys, "validate", "r", "--model", "paper", "--out", "r/v2", "--reps", "2")
    assert code == 2 and "keep the network aspect" in err
