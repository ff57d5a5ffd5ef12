"""Statistics by name and the built-in tasks (docs/tasks.md; SPEC §6: measured after the move)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import hetswarm as hs
import hetswarm.sim.kernel as kernel
from conftest import random_genomes
from hetswarm.errors import UserError
from hetswarm.model import statistics
from hetswarm.model.fitness import FITNESS, EpisodeMeans, fitness, fitness_function
from hetswarm.model.statistics import STATISTICS, Periods, Statistic, aggregation, coverage, dispersion, light_late
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import simulate_states
from hetswarm.sim.step import SwarmBatch
from test_kernel import crowded_states
from test_lanes import _both

BUILT_IN = ("centroid_distance", "nearest_neighbour", "coverage", "late_light")
TASKS = ("aggregation", "dispersion", "coverage", "light-late", "light-and-coverage")
ALL = "test-every-statistic"  # one fitness reading all four: one kernel compiled for every check


@pytest.fixture(scope="module", autouse=True)
def every_statistic():
    @fitness(ALL, "the light, beside every built-in statistic (a test's)", BUILT_IN)
    def _all(m: EpisodeMeans):
        return m.light / 255.0, m.group_light / 255.0

    yield
    del FITNESS[ALL]


def _frames(x, y, network=None, light=None):
    """(T, N) positions as the arrays `add` sees, one period at a time."""
    x, y = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(y, float))
    network = np.zeros(x.shape, np.int64) if network is None else np.atleast_2d(np.asarray(network, np.int64))
    light = np.zeros(x.shape) if light is None else np.atleast_2d(np.asarray(light, float))
    return x, y, network, light


def _accumulate(stat: Statistic, task, k, x, y, network, light):
    """The statistic's value for one episode, `add` called on each period's state, and its reference."""
    c = stat.constants(task, k)
    acc = np.zeros(stat.width(task, k))
    head = np.zeros(x.shape[1])
    for t in range(x.shape[0]):
        stat.add(acc, c, t, x[t], y[t], head, network[t], light[t], np.zeros(x.shape[1]))
    swarm, groups = stat.value(acc[None], c)
    pos = np.stack([x, y], axis=-1)
    ref = stat.reference(Periods(pos, np.zeros(x.shape), network, light, np.zeros(x.shape)), c)
    return swarm[0], groups[0], ref


def test_the_registry_names_the_built_in_statistics_and_tasks():
    assert tuple(STATISTICS) == BUILT_IN
    for name in TASKS:
        assert all(s in STATISTICS for s in fitness_function(name).statistics)
    assert fitness_function("light").statistics == ()  # the paper's fitness reads none


def test_aggregation_is_the_mean_distance_to_the_centroid_in_sensing_ranges():
    """Four robots on the corners of a 2 m square: each √2 m from the centroid, 0.707 ranges (R = 2 m);
    group 1 (one robot) the same; aggregation = 1 / (1 + 0.707)."""
    task = hs.Task(n_robots=4, counts=(3, 1), duration=1.0)
    x, y, net, light = _frames([[0, 2, 0, 2]], [[0, 0, 2, 2]], [[0, 0, 0, 1]])
    swarm, groups, ref = _accumulate(aggregation.STATISTIC, task, 2, x, y, net, light)
    assert swarm == pytest.approx(math.sqrt(2) / 2 / task.n_steps)  # one period of T = 10
    assert groups == pytest.approx([math.sqrt(2) / 2] * 2)
    means = EpisodeMeans(
        np.zeros(1),
        np.zeros(1),
        np.zeros((1, 2)),
        np.zeros((1, 2)),
        {"centroid_distance": (np.array([math.sqrt(2) / 2]), groups[None])},
    )
    assert fitness_function("aggregation").of(means)[0] == pytest.approx(1 / (1 + math.sqrt(2) / 2))
    assert ref[0] == pytest.approx(math.sqrt(2) / 2) and ref[1] == pytest.approx(groups)


def test_dispersion_caps_each_robots_nearest_neighbour_at_the_sensing_range():
    """Robots at x = 0, 1, 5 (R = 2 m): nearest 1, 1 and 4 → capped 2: (0.5 + 0.5 + 1) / 3."""
    task = hs.Task(n_robots=3, counts=(2, 1), duration=0.1)
    x, y, net, light = _frames([[0, 1, 5]], [[3, 3, 3]], [[0, 0, 1]])
    swarm, groups, ref = _accumulate(dispersion.STATISTIC, task, 2, x, y, net, light)
    assert swarm == pytest.approx(2 / 3) and groups == pytest.approx([0.5, 1.0])
    assert ref[0] == pytest.approx(2 / 3) and ref[1] == pytest.approx([0.5, 1.0])


def test_coverage_counts_the_cells_visited_once_each_and_none_outside():
    """Two periods: robot 0 stays in one 0.5 m cell, robot 1 visits two, robot 2 is outside the arena:
    3 of the 60 × 60 cells; group 1 (robot 1) 2 of them; group 2 never had a robot: NaN."""
    task = hs.Task(n_robots=3, counts=(2, 1), duration=0.2)
    x, y, net, light = _frames(
        [[0.1, 1.1, -3.0], [0.2, 1.6, -3.0]], [[0.1, 0.1, 1.0], [0.3, 0.1, 1.0]], [[0, 1, 0], [0, 1, 0]]
    )
    swarm, groups, ref = _accumulate(coverage.STATISTIC, task, 3, x, y, net, light)
    assert swarm == pytest.approx(3 / 3600)
    assert groups[:2] == pytest.approx([1 / 3600, 2 / 3600]) and np.isnan(groups[2])
    assert ref[0] == pytest.approx(3 / 3600) and ref[1][:2] == pytest.approx(groups[:2]) and np.isnan(ref[1][2])


def test_light_late_reads_only_the_last_minute():
    """T = 700 periods (70 s): the first 100 at light 255, the last 600 at 51: 51 / 255 = 0.2."""
    task = hs.Task(n_robots=2, counts=(1, 1), duration=70.0)
    light = np.where(np.arange(700)[:, None] < 100, 255.0, 51.0).repeat(2, axis=1)
    x, y, net, light = _frames(np.ones((700, 2)), np.ones((700, 2)), np.tile([0, 1], (700, 1)), light)
    swarm, groups, ref = _accumulate(light_late.STATISTIC, task, 2, x, y, net, light)
    assert swarm == pytest.approx(0.2) and groups == pytest.approx([0.2, 0.2]) and ref[0] == pytest.approx(0.2)


def _batch(task, regulator=None, episodes=5):
    res = hs.draw_networks(task.controller, generator(1, 2), 2)
    genomes = random_genomes(res, episodes)
    pos0, head0 = crowded_states(episodes, task.n_robots, 4)
    draws = None
    if regulator is not None:
        from hetswarm.sim.batch import regulator_draws

        draws = regulator_draws(task, regulator, [seed_sequence(4, e) for e in range(episodes)])
    return res, genomes, pos0, head0, draws


@pytest.mark.parametrize("adaptive", [False, True])
def test_the_kernel_computes_every_statistic_as_the_reference_does(adaptive):
    """§6: each statistic of the state after each move, the kernel's against the NumPy reference's,
    with collisions, robots outside the arena, and (adaptive, §8.4) robots switching networks."""
    task = hs.Task(n_robots=12, counts=(6, 6), duration=8.0, fitness=ALL)
    regulator = hs.regulator_preset("paper").with_period(1.0) if adaptive else None
    res, genomes, pos0, head0, draws = _batch(task, regulator)

    def run(engine):
        return simulate_states(task, res, genomes, pos0, head0, regulator=regulator, draws=draws, engine=engine)

    ker, ref = run("kernel"), run("reference")
    assert set(ker.statistics) == set(BUILT_IN) == set(ref.statistics)
    for name in BUILT_IN:
        np.testing.assert_allclose(
            ker.statistics[name][0], ref.statistics[name][0], rtol=1e-12, atol=1e-15, err_msg=name
        )
        np.testing.assert_allclose(
            ker.statistics[name][1], ref.statistics[name][1], rtol=1e-12, atol=1e-15, err_msg=name
        )
        assert np.all((ker.statistics[name][0] >= 0) & (ker.statistics[name][0] <= 1)), name
    assert (
        ker.fitness.tobytes()
        == simulate_states(
            task.replace(fitness="light"), res, genomes, pos0, head0, regulator=regulator, draws=draws
        ).fitness.tobytes()
    )


def test_the_lanes_give_the_statistics_the_scalar_kernels_bits():
    """docs/performance.md, "Lanes": the statistics run lane by lane on the laned kernel's state."""
    task = hs.Task(n_robots=12, counts=(6, 6), duration=4.0, fitness=ALL)
    res, genomes, pos0, head0, _ = _batch(task, episodes=6)
    laned, scalar = _both(lambda: simulate_states(task, res, genomes, pos0, head0))
    for name in BUILT_IN:
        for a, b in zip(laned.statistics[name], scalar.statistics[name], strict=True):
            assert a.tobytes() == b.tobytes(), name


def test_each_task_s_fitness_is_its_statistic_as_documented():
    """Every built-in task's fitness from the statistics of one batch: within [0, 1], per group too."""
    task = hs.Task(n_robots=12, counts=(6, 6), duration=4.0, fitness=ALL)
    res, genomes, pos0, head0, _ = _batch(task)
    out = simulate_states(task, res, genomes, pos0, head0)
    means = EpisodeMeans(out.light * 255.0, out.order, out.group_light * 255.0, out.group_order, out.statistics)
    got = {name: fitness_function(name).of(means) for name in TASKS}
    assert got["aggregation"][0] == pytest.approx(1 / (1 + out.statistics["centroid_distance"][0]))
    assert got["dispersion"][0] is out.statistics["nearest_neighbour"][0]
    assert got["light-and-coverage"][0] == pytest.approx(0.5 * out.light + 0.5 * out.statistics["coverage"][0])
    for name, (swarm, groups) in got.items():
        assert np.all((swarm >= 0) & (swarm <= 1)) and np.all((groups >= 0) & (groups <= 1)), name


def test_the_step_api_rewards_add_up_to_t_times_the_fitness():
    """docs/rl.md: under a fitness other than the light, the team reward of period t is T·(F_t − F_{t−1}),
    so an episode's rewards add up to T × its fitness; `result()` gives the statistics."""
    task = hs.Task(n_robots=6, counts=(3, 3), duration=3.0, fitness=ALL)
    env = SwarmBatch(task, 2)
    env.reset([1, 2])
    rng = generator(5)
    total = np.zeros(2)
    for _ in range(task.n_steps):
        _, rewards, _, _, info = env.step(rng.uniform(-1, 1, (2, 6, 2)))
        total += info["team_reward"]
    assert set(env.result().statistics) == set(BUILT_IN)
    # the ALL fitness is the light: its rewards are l_t / 255, summing to T × the light fitness
    assert total == pytest.approx(task.n_steps * env.result().fitness, rel=1e-9)


@njit(cache=False)
def _heading_add(acc, c, t, x, y, h, network, light, phi):
    for i in range(x.shape[0]):
        acc[0] += math.cos(h[i]) / x.shape[0]


def test_a_plugin_statistic_is_compiled_per_process_and_read_by_its_fitness():
    """docs/tasks.md, "A new task in one file": a statistic and a fitness defined outside hetswarm."""
    stat = Statistic(
        "test_heading_east",
        "mean cos h over the episode",
        lambda task, k: np.array([float(task.n_steps)]),
        lambda task, k: 1,
        _heading_add,
        lambda acc, c: (acc[:, 0] / c[0], np.full((len(acc), 2), np.nan)),
        lambda periods, c: (float(np.cos(periods.headings).mean()), np.full(2, np.nan)),
    )
    statistics.register(stat)
    fitness("test-heading-east", "face east", ("test_heading_east",))(lambda m: m.statistics["test_heading_east"])
    try:
        task = hs.Task(n_robots=6, counts=(3, 3), duration=2.0, fitness="test-heading-east")
        res, genomes, pos0, head0, _ = _batch(task, episodes=2)
        ker = simulate_states(task, res, genomes, pos0, head0)
        ref = simulate_states(task, res, genomes, pos0, head0, engine="reference")
        np.testing.assert_allclose(ker.fitness, ref.fitness, rtol=1e-12)
        path = kernel.kernel_for(res.spec, (stat,)).laned
        assert type(path._cache).__name__ == "NullCache"  # not hetswarm's source: never cached
        with pytest.raises(UserError, match="already registered"):
            statistics.register(stat)
    finally:
        del STATISTICS["test_heading_east"], FITNESS["test-heading-east"]


def test_a_fitness_reading_an_unknown_statistic_is_one_line():
    fitness("test-reads-nothing-known", "broken", ("no_such_statistic",))(lambda m: (m.light, m.group_light))
    try:
        with pytest.raises(
            UserError, match=r"fitness 'test-reads-nothing-known' reads unknown statistic 'no_such_statistic'"
        ):
            hs.Task(fitness="test-reads-nothing-known")
    finally:
        del FITNESS["test-reads-nothing-known"]


def test_the_documented_plugin_task_runs_as_it_stands(tmp_path):
    """docs/tasks.md, "A new task in one file": its Python block, in a fresh process from an empty
    directory (a plugin statistic compiled once per process, kernel and reference agreeing)."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "tasks.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    script = tmp_path / "face_east.py"
    script.write_text(block, encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "face-east fitness:" in done.stdout


def test_episode_tables_keep_each_statistic_s_columns_and_refuse_damaged_ones(tmp_path):
    """docs/tasks.md: episodes.csv gains NAME, NAME_g0, NAME_g1 per statistic; they read back exactly,
    NaN for an empty group; a non-number in one is one line naming the file, the line and the column."""
    from types import SimpleNamespace

    from hetswarm.experiments.tidy import read_rows, statistic_columns, write_rows

    cond = SimpleNamespace(
        experiment="ratios", name="c", arena="circle", n_robots=20, counts_label="20:0", r_dist=1.0,
        controller="fixed", regulator="", period=float("nan"),
    )  # fmt: skip
    result = SimpleNamespace(
        fitness=np.array([0.25, 0.5]),
        group_fitness=np.array([[0.25, np.nan], [0.5, np.nan]]),
        order=np.array([0.1, 0.2]),
        group_order=np.array([[0.1, np.nan], [0.2, np.nan]]),
        statistics={"coverage": (np.array([0.25, 0.5]), np.array([[0.25, np.nan], [0.5, np.nan]]))},
    )
    from hetswarm.experiments.tidy import episode_rows

    rows = episode_rows(cond, 600.0, [seed_sequence(0, 1), seed_sequence(0, 2)], result, "coverage")
    write_rows(tmp_path / "episodes.csv", rows)
    back = read_rows(tmp_path / "episodes.csv")
    assert statistic_columns(back) == ("coverage", "coverage_g0", "coverage_g1")
    assert [r["coverage"] for r in back] == [0.25, 0.5] and math.isnan(back[1]["coverage_g1"])
    text = (tmp_path / "episodes.csv").read_text(encoding="utf-8").replace(",0.5,nan\n", ",lots,nan\n")
    (tmp_path / "episodes.csv").write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=r"line 3: column 'coverage_g0' is 'lots', not a number"):
        read_rows(tmp_path / "episodes.csv")


def test_simulate_prints_each_statistic_the_task_reads():
    """`hetswarm simulate --fitness coverage` shows the statistic beside the fitness (docs/tasks.md)."""
    from types import SimpleNamespace

    from hetswarm.commands.simulate import _summary

    task = hs.Task(n_robots=4, counts=(2, 2), duration=1.0, fitness="coverage")
    result = SimpleNamespace(
        fitness=np.array([0.25]),
        group_fitness=np.array([[0.1, 0.2]]),
        order=np.array([0.5]),
        statistics={"coverage": (np.array([0.25]), np.array([[0.1, np.nan]]))},
    )
    text = _summary(result, task)
    assert "fitness: coverage" in text and "coverage  0.2500  (groups 0.1000, —)" in text
