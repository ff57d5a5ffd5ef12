"""Fitness and order (SPEC §6)."""

import math

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.model.metrics import order_per_robot
from hetswarm.model.sensors import neighbours
from hetswarm.model.spawn import spawn
from hetswarm.seeds import SPAWN, generator, seed_sequence

STILL = hs.RobotParams(speed_offset=0.0, speed_scale=0.0, turn_scale=0.0)


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_fitness_of_a_swarm_that_stands_still_is_its_spawn_light(engine, reservoirs, genome):
    """§6: f = (1/T) Σ_t l_t / 255; a swarm that never moves keeps its spawn light."""
    task = hs.Task(duration=3.0, r_dist=0.5, robot=STILL)
    seeds = [seed_sequence(5, e) for e in range(3)]
    result = hs.run_batch(task, reservoirs, genome, seeds, engine=engine)
    for e, seed in enumerate(seeds):
        pos, _ = spawn(task.field, 20, 0.5, generator(seed, SPAWN))
        light = task.field.light(pos)
        assert result.fitness[e] == pytest.approx(light.mean() / 255, rel=1e-12)
        assert result.group_fitness[e] == pytest.approx([light[:10].mean() / 255, light[10:].mean() / 255])


def test_order_is_1_for_a_tight_aligned_group():
    """§6: Φ = 1 when every robot sees others and all share one heading."""
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5]])
    phi = order_per_robot(np.full(4, 0.7), neighbours(pos, 2.0))
    assert phi == pytest.approx(np.ones(4))


def test_order_of_an_isolated_robot_is_0():
    """§6: φ_n = 0 when P_n is empty, even though |e^{jh}| = 1."""
    pos = np.array([[0.0, 0.0], [5.0, 0.0], [5.5, 0.0]])
    phi = order_per_robot(np.array([0.0, 1.0, 1.0 + math.pi]), neighbours(pos, 2.0))
    assert phi[0] == 0.0
    assert phi[1:] == pytest.approx([0.0, 0.0], abs=1e-12)  # two opposite headings cancel


def test_order_counts_my_heading_once_with_my_neighbours():
    """§6: φ_n = |e^{jh_n} + Σ_p e^{jh_p}| / (|P_n| + 1)."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    phi = order_per_robot(np.array([0.0, math.pi / 2]), neighbours(pos, 2.0))
    assert phi == pytest.approx([math.sqrt(2) / 2] * 2)


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_an_empty_group_has_nan_fitness(engine, reservoirs, genome):
    """§6: per-group fitness over an empty group is undefined → NaN."""
    task = hs.Task(duration=1.0, counts=(20, 0))
    result = hs.run_batch(task, reservoirs, genome, [1], engine=engine)
    assert math.isnan(result.group_fitness[0, 1]) and math.isnan(result.group_order[0, 1])
    assert result.group_fitness[0, 0] == pytest.approx(result.fitness[0])
