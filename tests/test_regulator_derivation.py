"""The regulator: derivation rule (§8.3), its file, and the adaptive controller's switching (§8.4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as h
from hetswarm.errors import UserError
from hetswarm.experiments import paper
from hetswarm.experiments.registry import RATIO_SHARES, split
from hetswarm.experiments.regulator import (
    best_ratio,
    derive_regulator,
    load_regulator,
    regulator_toml,
    save_regulator,
    training_thresholds,
)
from hetswarm.seeds import generator, seed_sequence

COUNTS = [split(20, s) for s in RATIO_SHARES]


def test_paper_table_gives_the_papers_regulator():
    """§8.3: SPEC §10's table → bands pick 20:0, 15:5, 15:5, 10:10, 10:10 (P_green 1, .75, .75, .5, .5)."""
    reg, picks = derive_regulator(paper.RATIOS, COUNTS, training_thresholds("circle"))
    assert [COUNTS[i] for i in picks] == [(20, 0), (15, 5), (15, 5), (10, 10), (10, 10)]
    assert reg.p_green == (1.0, 0.75, 0.75, 0.5, 0.5)
    assert reg.period == 5.0


def test_circle_thresholds_are_the_analytic_field_at_the_spawn_radii():
    """§8.3: for `circle` the thresholds are G at 12·{0.125, 0.375, 0.625, 0.875} m: 229.5, 178.5, 127.5, 76.5."""
    assert training_thresholds("circle") == (229.5, 178.5, 127.5, 76.5)


def test_ties_within_0_005_go_to_the_more_even_split():
    """§8.3: means within 0.005 of the best are tied; the more even split wins."""
    assert best_ratio([0.700, 0.6960, 0.6951, 0.5, 0.5], COUNTS) == 2
    assert best_ratio([0.700, 0.6949, 0.6940, 0.5, 0.5], COUNTS) == 0
    assert best_ratio([0.1, 0.4, 0.2, 0.4, 0.1], COUNTS) == 1  # equally even: first listed at equal means


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=5, max_size=5))
def test_best_ratio_is_within_the_tie_band_of_the_maximum(means):
    """§8.3: the pick is never worse than the best by more than 0.005, and no tied split is more even."""
    i = best_ratio(means, COUNTS)
    assert means[i] >= max(means) - 0.005 - 1e-12
    tied = [j for j, m in enumerate(means) if m >= max(means) - 0.005 - 1e-12]
    assert all(abs(COUNTS[i][0] - COUNTS[i][1]) <= abs(COUNTS[j][0] - COUNTS[j][1]) for j in tied)


def test_regulator_file_round_trips(tmp_path):
    """§8.3: the TOML file holds thresholds, P_green per band and the period, exactly."""
    reg = h.Regulator((229.5, 178.5, 127.5, 76.5), (1.0, 0.75, 0.75, 0.5, 0.5), 10.0)
    save_regulator(tmp_path / "r.toml", reg, "a comment")
    back = load_regulator(tmp_path / "r.toml")
    assert (back.thresholds, back.p_green, back.period) == (reg.thresholds, reg.p_green, reg.period)
    assert "thresholds = [229.5" in regulator_toml(reg)


@pytest.mark.parametrize(
    "text, words",
    [
        ("thresholds = [76.0, 229.0]\np_green = [1.0, 0.75, 0.5]\n", "decreasing"),
        ("thresholds = [229.0, 76.0]\np_green = [1.0, 1.5, 0.5]\n", "[0, 1]"),
        ("thresholds = [229.0, 76.0]\np_green = [1.0, 0.5]\n", "one P_green more"),
        ("thresholds = [229.0]\np_green = [1.0, 0.5]\nperiod = 0\n", "period"),
        ("thresholds = [229.0]\n", "p_green"),
        ("thresholds = [229.0]\np_green = [1.0, 0.5]\nperiod = 0.25\n", "multiple of the control period"),
        ("thresholds = [229.0\n", "TOML"),
        ("thresholds = ['a']\np_green = [1.0, 0.5]\n", "numbers"),
    ],
)
def test_bad_regulator_files_are_user_errors(tmp_path, text, words):
    """§8.3: a regulator file with bad thresholds or probabilities is refused with a message."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(UserError, match=None) as info:
        load_regulator(path)
    assert words in str(info.value) and "bad.toml" in str(info.value)


@pytest.fixture(scope="module")
def swarm():
    res = h.draw_reservoirs(generator(11), 2)
    genome = generator(12).uniform(-1, 1, res.genome_length)
    seeds = [seed_sequence(3, 9, e) for e in range(3)]
    return res, genome, seeds


@pytest.mark.parametrize("p, counts", [(1.0, (20, 0)), (0.0, (0, 20))])
def test_constant_regulator_equals_a_pure_swarm(swarm, p, counts):
    """§8.4: P_green ≡ 1 is bit-identical to a pure group-0 swarm, ≡ 0 to a pure group-1 swarm."""
    res, genome, seeds = swarm
    task = h.Task(n_robots=20, counts=counts, r_dist=0.5, duration=8.0)
    pure = h.run_batch(task, res, genome, seeds)
    reg = h.Regulator((200.0, 100.0), (p, p, p), 1.0)
    adaptive = h.run_batch(
        h.Task(n_robots=20, counts=(10, 10), r_dist=0.5, duration=8.0), res, genome, seeds, regulator=reg
    )
    assert np.array_equal(pure.fitness, adaptive.fitness)
    assert np.array_equal(pure.order, adaptive.order)


@pytest.mark.parametrize("period", [0.5, 1.0, 3.0])
def test_switching_happens_only_at_multiples_of_the_period(swarm, period):
    """§8.4: a robot's network changes only at t = 0, period, 2·period, … (trace frame s shows control step s − 1)."""
    res, genome, seeds = swarm
    task = h.Task(n_robots=20, counts=(10, 10), r_dist=0.6, duration=9.0)
    reg = h.Regulator((170.0,), (0.5, 0.5), period)
    net = h.run_batch(task, res, genome, seeds[:1], regulator=reg, trace=True).trace["network"][0]
    steps = int(round(period / 0.1))
    changed = np.nonzero((net[2:] != net[1:-1]).any(axis=1))[0] + 1  # control steps where a robot switched
    assert changed.size > 0
    assert np.all(changed % steps == 0)


def test_a_preset_name_means_the_preset_even_beside_a_folder_of_that_name(tmp_path, monkeypatch):
    """`--regulator paper` in a directory that holds `paper/` (a replication's output, say) is the
    paper's preset, not "regulator file 'paper' does not exist"; `./paper.toml` is still a file."""
    from hetswarm.experiments.regulator import resolve_regulator
    from hetswarm.model.regulator import PRESETS

    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    (tmp_path / "released").write_text("not a regulator", encoding="utf-8")
    assert resolve_regulator("paper") == ("paper", PRESETS["paper"])
    assert resolve_regulator("released") == ("released", PRESETS["released"])
    with pytest.raises(UserError, match="regulator file"):
        resolve_regulator("./released")
