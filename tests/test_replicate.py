"""`hetswarm replicate` (docs/replication.md): the statistics, the verdicts across seeds, the report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from conftest import run_cli
from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.experiments import meta
from hetswarm.experiments.replication import EFFECTS, FOREST, default_seeds, parse_seeds, summarise


def _draws(seed: int, n: int, loc: float, scale: float) -> np.ndarray:
    return np.random.default_rng(np.random.SeedSequence(seed)).normal(loc, scale, n)


def test_welch_interval_is_scipys():
    """The per-seed interval of adaptive − fixed: Welch's, the very one scipy's ttest_ind gives."""
    a, b = _draws(1, 30, 0.40, 0.10), _draws(2, 25, 0.35, 0.05)
    e = meta.welch(a, b)
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert e.estimate == pytest.approx(a.mean() - b.mean(), abs=1e-15)
    assert (e.low, e.high) == (pytest.approx(ci.low, abs=1e-12), pytest.approx(ci.high, abs=1e-12))
    assert e.method == "Welch" and e.n == 25


def test_paired_interval_is_scipys():
    """The group differences (same episodes): the paired t interval of scipy's ttest_rel."""
    a, b = _draws(3, 20, 0.5, 0.1), _draws(4, 20, 0.45, 0.1)
    e = meta.paired(a, b)
    ci = stats.ttest_rel(a, b).confidence_interval(0.95)
    assert (e.low, e.high) == (pytest.approx(ci.low, abs=1e-12), pytest.approx(ci.high, abs=1e-12))
    assert e.df == 19


def test_dersimonian_laird_two_seeds_by_hand():
    """y = (0, 4), s = (1, 1): Q = 8, τ² = (8 − 1)/(2 − 1) = 7, w* = 1/8, μ = 2, I² = 7/8,
    Var_HK = Σw*(y − μ)²/((k − 1)Σw*) = 1/(1/4) = 4 (= 1/Σw*), interval 2 ± t(0.975, 1)·2."""
    p = meta.random_effects([0.0, 4.0], [1.0, 1.0])
    assert (p.mean, p.q, p.tau2, p.i2, p.k) == (pytest.approx(2.0), pytest.approx(8.0), pytest.approx(7.0), 0.875, 2)
    assert p.se == pytest.approx(2.0)
    assert p.high - p.mean == pytest.approx(12.706204736 * 2.0, rel=1e-9)


def test_no_heterogeneity_gives_tau2_zero_and_the_corrected_hk_floor():
    """y = (0, 1), s = (1, 1): Q = 0.5 < k − 1, so τ² = 0, I² = 0, μ = 0.5; plain HK would give
    Var = 0.5/2 = 0.25, narrower than the fixed-effect 1/Σw = 0.5: the ad-hoc correction takes 0.5."""
    p = meta.random_effects([0.0, 1.0], [1.0, 1.0])
    assert (p.tau2, p.i2, p.mean) == (0.0, 0.0, pytest.approx(0.5))
    assert p.se == pytest.approx(math.sqrt(0.5))


def test_dersimonian_laird_against_a_direct_evaluation_of_its_formulas():
    """Five seeds of unequal precision: every quantity against the formulas written out term by term."""
    y = [0.038, -0.027, 0.050, 0.008, 0.012]
    s = [0.012, 0.015, 0.02, 0.011, 0.014]
    w = [1 / x**2 for x in s]
    yw = sum(wi * yi for wi, yi in zip(w, y)) / sum(w)
    q = sum(wi * (yi - yw) ** 2 for wi, yi in zip(w, y))
    tau2 = max(0.0, (q - 4) / (sum(w) - sum(wi**2 for wi in w) / sum(w)))
    ws = [1 / (x**2 + tau2) for x in s]
    mu = sum(wi * yi for wi, yi in zip(ws, y)) / sum(ws)
    var = max(sum(wi * (yi - mu) ** 2 for wi, yi in zip(ws, y)) / (4 * sum(ws)), 1 / sum(ws))
    p = meta.random_effects(y, s)
    assert tau2 > 0 and p.tau2 == pytest.approx(tau2, rel=1e-12) and p.q == pytest.approx(q, rel=1e-12)
    assert p.mean == pytest.approx(mu, rel=1e-12) and p.se == pytest.approx(math.sqrt(var), rel=1e-12)
    assert p.i2 == pytest.approx((q - 4) / q, rel=1e-12)
    assert p.low == pytest.approx(mu - stats.t.ppf(0.975, 4) * math.sqrt(var), rel=1e-12)


@pytest.mark.parametrize("draw", range(5))
def test_the_pooled_mean_ignores_the_seed_order_and_lies_among_the_seeds(draw):
    """Random effects over any 3–8 seeds: a permutation changes nothing; μ lies within [min y, max y];
    τ² ≥ 0, 0 ≤ I² < 1; the interval is never narrower than the fixed-effect one (the HK correction)."""
    rng = np.random.default_rng(np.random.SeedSequence([14, draw]))
    k = int(rng.integers(3, 9))
    y, s = rng.normal(0.0, 0.05, k), rng.uniform(0.005, 0.04, k)
    p, q = meta.random_effects(y, s), meta.random_effects(y[::-1], s[::-1])
    assert (p.mean, p.se, p.tau2) == (pytest.approx(q.mean), pytest.approx(q.se), pytest.approx(q.tau2))
    assert y.min() <= p.mean <= y.max() and p.tau2 >= 0 and 0 <= p.i2 < 1
    assert p.se >= math.sqrt(1 / np.sum(1 / s**2)) - 1e-15


def test_one_seed_pools_to_itself_and_missing_seeds_are_left_out():
    p = meta.random_effects([0.1, float("nan")], [0.02, 0.03])
    assert p.k == 1 and p.mean == 0.1 and p.low == pytest.approx(0.1 - 1.959963985 * 0.02)
    assert meta.random_effects([], []).k == 0


@pytest.mark.parametrize(
    "verdicts, text, fragile",
    [
        (["holds", "holds", "partly"], "holds in 2 of 3", True),
        (["does not hold"] * 4, "holds in 0 of 4", False),
        (["holds", None, "holds"], "holds in 2 of 2", False),
        (["similar", "differs"], "holds in 1 of 2", True),
    ],
)
def test_holds_in_k_of_n_and_fragile_when_the_seeds_disagree(verdicts, text, fragile):
    """§10's findings across seeds: a finding is fragile when its verdicts differ between seeds."""
    c = meta.consistency(verdicts)
    assert (c["text"], c["fragile"]) == (text, fragile)


def test_default_seeds_are_the_scales_own_then_small_integers():
    assert default_seeds(5, 2024) == (2024, 1, 2, 3, 4)
    assert default_seeds(3, 2) == (2, 1, 3) and default_seeds(1, 7) == (7,)
    assert parse_seeds("5", 2024) == (2024, 1, 2, 3, 4) and parse_seeds("1, 2,7", 2024) == (1, 2, 7)


@pytest.mark.parametrize(
    "text, message",
    [
        ("0", "--seeds must be a positive integer"),
        ("1,1", "names 1 more than once"),
        ("1,x", "got 'x'"),
        ("-1", "got '-1'"),
        ("1.5", "got '1.5'"),
        ("2,-3", "got '-3'"),
        (str(limits.MAX_REPLICATES + 1), f"≤ {limits.MAX_REPLICATES}"),
        (",".join(map(str, range(limits.MAX_REPLICATES + 1))), f"at most {limits.MAX_REPLICATES}"),
        (f"1,{2**64}", "an evolution seed"),
    ],
)
def test_bad_seed_lists_are_one_error(text, message):
    with pytest.raises(UserError, match=message):
        parse_seeds(text, 2024)


def _tree(root) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seeds", "0"], "--seeds must be a positive integer"),
        (["--seeds", "3,3"], "more than once"),
        (["--seeds", "a,b"], "comma-separated"),
        (["--seeds", "-2"], "--seeds"),
        (["--seeds", "1000"], "≤ 100"),
        (["--scale", "huge"], "unknown scale 'huge'"),
        (["--model", "sideways"], "unknown model 'sideways'"),
        (["--seed", "-1"], "--seed"),
    ],
)
def test_bad_replicate_options_exit_2_writing_nothing(capsys, tmp_path, argv, message):
    code, _, err = run_cli(capsys, "replicate", "--scale", "smoke", "--out", str(tmp_path / "r"), *argv)
    assert code == 2 and err.count("\n") == 1 and err.startswith("error:") and message in err, err
    assert not (tmp_path / "r").exists()


def test_a_directory_of_other_settings_or_not_a_replication_is_refused(capsys, tmp_path):
    """Resume only what the same settings made: another scale, seed list or model is one line, nothing written."""
    from hetswarm.experiments.study_dirs import ReplicationDirectory

    SETTINGS = ReplicationDirectory.SETTINGS

    out = tmp_path / "r"
    out.mkdir()
    settings = {"scale": "smoke", "model": "paper", "seeds": [2024, 1], "seed": 0, "select": "training"}
    (out / SETTINGS).write_text(json.dumps(settings))
    before = _tree(out)
    for argv, what in (
        (["--seeds", "3"], "seeds: [2024, 1] → [2024, 1, 2]"),
        (["--seeds", "2", "--model", "released"], "model: 'paper' → 'released'"),
        (["--seeds", "2", "--seed", "4"], "seed: 0 → 4"),
    ):
        code, _, err = run_cli(capsys, "replicate", "--scale", "smoke", "--out", str(out), *argv)
        assert code == 2 and "other settings" in err and what in err and err.count("\n") == 1, err
    assert _tree(out) == before
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    code, _, err = run_cli(capsys, "replicate", "--scale", "smoke", "--seeds", "2", "--out", str(foreign))
    assert code == 2 and "not a replication directory" in err and _tree(foreign) == {"notes.txt": b"mine"}


def _record(seed: int, shift: float, verdict: str) -> dict:
    effects = {
        k: {"estimate": shift + 0.01 * i, "se": 0.01, "low": shift + 0.01 * i - 0.02, "high": shift + 0.01 * i + 0.02}
        for i, k in enumerate(EFFECTS)
    }
    return {
        "seed": seed,
        "report": f"seed-{seed}/report.html",
        "regulator": "derived",
        "best_training_fitness": 0.3,
        "adaptive_p": 0.04,
        "verdicts": {"adaptive_training": verdict, "specialisation": "holds"},
        "effects": effects,
        "best_ratio_far": {"1": "10:10"},
    }


def test_the_report_and_forest_plot_are_written(tmp_path):
    """replication.md/.html/.json and figures/forest.png/.pdf: per finding the seeds' verdicts and 'fragile',
    per effect the pooled row; the page is self-contained (the plot inline, no script)."""
    from hetswarm.report.replication import write_replication_report

    records = [_record(2024, 0.03, "holds"), _record(1, -0.01, "does not hold"), _record(2, 0.02, "holds")]
    summary = summarise(records)
    settings = {"scale": "smoke", "model": "paper", "seeds": [2024, 1, 2], "seed": 0, "select": "training"}
    page = write_replication_report(tmp_path, records, summary, settings)
    md = (tmp_path / "replication.md").read_text()
    assert "holds in 2 of 3 | **fragile**" in md and "holds in 3 of 3 | stable" in md
    assert "pooled (random effects)" in md and "DerSimonian–Laird" in md
    for ext in ("png", "pdf"):
        assert (tmp_path / "figures" / f"forest.{ext}").stat().st_size > 5_000
    html = page.read_text()
    assert "data:image/png;base64" in html and "<script" not in html
    data = json.loads((tmp_path / "replication.json").read_text())
    assert set(FOREST) <= set(data["summary"]["pooled"]) and data["summary"]["findings"]["adaptive_training"]["fragile"]
    assert data["summary"]["pooled"]["aggregate"]["paper"] == pytest.approx(0.05)


@pytest.mark.slow
def test_replicate_smoke_two_seeds_equals_reproduce_per_seed_and_resumes_after_ctrl_c(capsys, tmp_path, monkeypatch):
    """Each seed directory is a `reproduce --evolution-seed s` bit for bit (§7, §9: same seed → same
    numbers); Ctrl-C in the second seed, then the same command finishes it and skips the first."""
    import signal

    from hetswarm.interrupt import Interrupted
    from hetswarm.studies.reproduction import Reproduction

    out = tmp_path / "rep"
    real, calls = Reproduction.run, []

    def interrupted_at_second(study, **kwargs):
        calls.append(study.target.name)
        if len(calls) == 2:
            raise Interrupted(signal.SIGINT)  # what the Ctrl-C handler raises (hetswarm.interrupt)
        return real(study, **kwargs)

    monkeypatch.setattr(Reproduction, "run", interrupted_at_second)
    argv = ["replicate", "--scale", "smoke", "--seeds", "2", "--out", str(out), "-q"]
    code, _, err = run_cli(capsys, *argv)
    assert code == 130 and "run the same command again to resume" in err
    monkeypatch.setattr(Reproduction, "run", real)
    code, stdout, err = run_cli(capsys, *argv[:-1])  # not quiet: the skipped stages say so
    assert code == 0, err
    assert "done earlier, skipped" in stdout and sorted(p.name for p in out.glob("seed-*")) == ["seed-1", "seed-2024"]
    single = tmp_path / "single"
    code, _, err = run_cli(capsys, "reproduce", "--scale", "smoke", "--evolution-seed", "1", "--out", str(single), "-q")
    assert code == 0, err
    names = ["best.json", "config.toml", "runs/run_000/history.npz"]
    names += [f"validation/{e}/episodes.csv" for e in ("ratios", "adaptive", "scalability", "robustness")]
    for name in names:
        assert (out / "seed-1" / name).read_bytes() == (single / name).read_bytes(), name
    assert (out / "seed-2024" / "best.json").read_bytes() != (single / "best.json").read_bytes()
    data = json.loads((out / "replication.json").read_text())
    assert [r["seed"] for r in data["seeds"]] == [2024, 1] and data["settings"]["seeds"] == [2024, 1]
    assert data["summary"]["pooled"]["adaptive_training"]["k"] == 2
    assert (out / "figures" / "forest.png").is_file() and (out / "replication.html").is_file()
    assert "| across the evolution seeds |" in (out / "seed-1" / "report.md").read_text()  # each seed's report
    assert run_cli(capsys, "check", str(out))[0] == 0
    # the small files alone (docs/results/README.md) prove themselves and give the same table
    from hetswarm.experiments import results

    results.export(out, tmp_path / "copy")
    assert results.problems(tmp_path / "copy") == []
    assert not list((tmp_path / "copy").rglob("history.npz"))
    settings, records = results.replication_records(tmp_path / "copy")
    assert json.dumps(records, sort_keys=True) == json.dumps(data["seeds"], sort_keys=True)
    assert json.dumps(summarise(records), sort_keys=True) == json.dumps(data["summary"], sort_keys=True)


@pytest.mark.parametrize("value", ["0", "1,1", "x"])
def test_ablate_with_bad_seeds_exits_2_writing_nothing(capsys, tmp_path, value):
    code, _, err = run_cli(capsys, "ablate", "--scale", "smoke", "--seeds", value, "--out", str(tmp_path / "a"))
    assert code == 2 and err.count("\n") == 1 and "--seeds" in err
    assert not (tmp_path / "a").exists()


def test_the_seeds_ablation_table_shows_k_of_n_and_pooled_effects():
    """`ablate --seeds`: per variant the pooled effect with its interval and I², per finding 'k of n'."""
    from hetswarm.experiments.ablation import seeds_table_markdown

    pooled = {"mean": 0.012, "low": -0.004, "high": 0.028, "i2": 0.31}
    rows = [
        {
            "model": "paper",
            "report": "paper/replication.html",
            "pooled": {"adaptive_training": pooled},
            "holds": {"adaptive_training": [1, 3, True], "mixed_far": [3, 3, False]},
        },
        {
            "model": "released",
            "report": "released/replication.html",
            "pooled": {},
            "holds": {"adaptive_training": [0, 3, False]},
        },
    ]
    text = seeds_table_markdown(rows)
    assert "+0.012 [-0.004, +0.028], I² 31 %" in text and "[released](released/replication.html)" in text
    assert "| 1 of 3 (fragile) | 0 of 3 |" in text and "| 3 of 3 | – |" in text


@pytest.mark.slow
def test_ablate_seeds_runs_each_variant_over_the_same_seeds(capsys, tmp_path):
    """Each variant a replication over seeds 2024 and 1; the table says k of n; `check` is intact; the
    paper variant's seed 1 is `reproduce --evolution-seed 1`'s, as replicate's is (the same seeds, §9)."""
    out = tmp_path / "abl"
    code, _, err = run_cli(
        capsys, "ablate", "--scale", "smoke", "--aspects", "light_cell", "--seeds", "2024,1", "--out", str(out), "-q"
    )
    assert code == 0, err
    table = json.loads((out / "ablation.json").read_text())
    assert [r["model"] for r in table["variants"]] == ["paper", "paper+light_cell"]
    assert all(r["seeds"] == [2024, 1] and r["holds"]["adaptive_training"][1] == 2 for r in table["variants"])
    md = (out / "ablation.md").read_text()
    assert "finding: holds in" in md and "[paper+light_cell](paper+light_cell/replication.html)" in md
    assert (out / "paper+light_cell" / "seed-1" / "report.html").is_file()
    assert run_cli(capsys, "check", str(out))[0] == 0
    single = tmp_path / "single"  # replicate's seed directories are single reproduces (the test above)
    code, _, err = run_cli(capsys, "reproduce", "--scale", "smoke", "--evolution-seed", "1", "--out", str(single), "-q")
    assert code == 0, err
    name = "validation/adaptive/episodes.csv"
    assert (out / "paper" / "seed-1" / name).read_bytes() == (single / name).read_bytes()
