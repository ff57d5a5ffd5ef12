"""`report`: report.md + self-contained report.html, findings computed from the data (SPEC §8, §10)."""

import re
import time

import pytest

import hetswarm as h
from hetswarm.cli import main
from hetswarm.controller import SavedController
from hetswarm.experiments.findings import FAILS, HOLDS, fixed_vs_adaptive_findings, ratio_findings, specialisation
from hetswarm.report.report import report_directory
from hetswarm.seeds import generator
from hetswarm.studies.validation import validate_and_draw

TASK = {"arena": "circle", "n_robots": 20, "counts": [10, 10], "r_dist": 1.0, "duration": 2.0}


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    res = h.draw_reservoirs(generator(3), 2)
    ctrl = SavedController(generator(4).uniform(-1, 1, res.genome_length), res, task=h.Task.from_dict(TASK))
    validate_and_draw(ctrl, runs / "validation", reps=2, seed=1, echo=lambda s: None)
    md, page = report_directory(runs)
    return runs, md.read_text(), page.read_text()


def test_report_has_every_section_and_numeric_tables(reported):
    """§8: every experiment's table is in the report, with numbers in its cells (no placeholders)."""
    _, md, _ = reported
    for title in (
        "Re-test",
        "Ratio × distance",
        "Regulator derived",
        "Adaptive controller",
        "period sweep",
        "Scalability",
        "Robustness",
        "Aggregate",
        "Findings of the paper",
    ):
        assert title in md
    section = md.split("## Ratio × distance")[1].split("\n## ")[0]
    ratio_rows = [line for line in section.splitlines() if re.match(r"\| (0|0\.25|0\.5|0\.75|1|1\.25) \|", line)]
    assert len(ratio_rows) == 6
    for line in ratio_rows:
        cells = line.strip("|").split("|")[1:]
        assert len(cells) == 5 and all(re.search(r"\d\.\d{3}", c) for c in cells)
    assert not re.search(r"\bnan\b", md.lower())


def test_report_sets_the_papers_numbers_beside_ours(reported):
    """§10: the paper's numbers are printed next to ours (e.g. Table 3's 0.79, the aggregate's 0.40 ± 0.18)."""
    _, md, _ = reported
    assert "(0.79)" in md and "0.40 ± 0.18" in md and "0.35 ± 0.1" in md


def test_html_is_self_contained(reported):
    """report.html embeds its images and loads nothing from the network."""
    _, _, page = reported
    assert not re.search(r'(src|href)="https?://', page)
    assert "<script" not in page and "<link" not in page
    imgs = re.findall(r'<img src="([^"]{0,40})', page)
    assert imgs and all(src.startswith("data:image/png;base64,") for src in imgs)


def test_report_without_validation_is_a_user_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["report", str(tmp_path)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "no validation results" in err and err.count("\n") == 1
    assert not (tmp_path / "report.md").exists()


def _ratio_rows(best_share: dict) -> list[dict]:
    """Synthetic ratio rows: for each r_dist the ratio named in best_share scores 0.6, the others 0.3."""
    rows = []
    for r in (0.0, 0.25, 0.5, 0.75, 1.0, 1.25):
        for c in ("20:0", "15:5", "10:10", "5:15", "0:20"):
            for rep in range(4):
                f = (0.6 if c == best_share[r] else 0.3) * (1.5 - r) + 0.001 * rep
                rows.append(
                    {
                        "r_dist": r,
                        "counts": c,
                        "fitness": f,
                        "repetition": rep,
                        "order_g0": 0.3 + 0.01 * rep,
                        "order_g1": 0.6 + 0.02 * rep,
                        "fitness_g0": 0.5 + 0.01 * rep,
                        "fitness_g1": 0.2 + 0.03 * rep,
                    }
                )
    return rows


def test_mixed_ratio_finding_is_computed_from_the_data():
    """§10: 'mixed ratios beat the extremes far from the source' holds or not depending on the table alone."""
    mixed = _ratio_rows({0.0: "20:0", 0.25: "20:0", 0.5: "15:5", 0.75: "10:10", 1.0: "10:10", 1.25: "5:15"})
    extremes = _ratio_rows({r: "0:20" for r in (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)})
    assert ratio_findings(mixed)[1]["verdict"] == HOLDS
    assert ratio_findings(extremes)[1]["verdict"] == FAILS
    assert ratio_findings(mixed)[0]["verdict"] == HOLDS  # fitness falls with r_dist


def test_specialisation_finding_reads_group_order_and_light():
    """§10: distinct behaviours = the groups differ in order and in light (paired over the 10:10 episodes)."""
    found = specialisation(_ratio_rows({r: "10:10" for r in (0.0, 0.25, 0.5, 0.75, 1.0, 1.25)}))
    assert found["verdict"] == HOLDS and "more aligned group is red" in found["ours"]


def test_adaptive_findings_follow_the_t_tests():
    """§8.5–§8.7: 'adaptive beats fixed' holds only where the data say so."""

    def rows(gain):
        out = []
        for n in (10, 20, 50):
            for rep in range(10):
                base = 0.3 + 0.01 * rep
                out.append({"n_robots": n, "arena": "circle", "controller": "fixed", "regulator": "", "fitness": base})
                out.append(
                    {
                        "n_robots": n,
                        "arena": "circle",
                        "controller": "adaptive",
                        "regulator": "paper",
                        "fitness": base + gain,
                    }
                )
        return out

    rob = [dict(r, n_robots=20, arena=a) for a in ("bimodal", "linear", "banana") for r in rows(0.0)[:20]]
    good = fixed_vs_adaptive_findings(rows(0.2), rob)
    none = fixed_vs_adaptive_findings(rows(0.0), rob)
    assert good[0]["verdict"] == HOLDS and none[0]["verdict"] == FAILS
    assert none[-1]["verdict"] == FAILS


def test_a_figure_drawn_twice_is_the_same_bytes(tmp_path):
    """The same figure is the same file on every run (PNG and PDF alike), so a results folder's
    checksum list does not change when its figures are drawn again (docs/reliability.md)."""
    import matplotlib.pyplot as plt

    from hetswarm.report.style import save

    def draw(stem):
        fig, ax = plt.subplots()
        ax.plot([0, 1, 2], [0.3, 0.4, 0.35], label="fitness")
        ax.legend()
        paths = save(fig, stem)
        plt.close(fig)
        return {p.suffix: p.read_bytes() for p in paths}

    first = draw(tmp_path / "a")
    time.sleep(1.1)  # a creation date, were it written, would differ by a second
    assert draw(tmp_path / "b") == first
