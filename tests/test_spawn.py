"""Spawn rule: spawn centre, then robots at ≥ 0.4 m in a box (SPEC §2)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from hetswarm.model.spawn import place_robots, spawn, spawn_box_side
from hetswarm.seeds import generator


def _min_pair_distance(pos):
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    return d[np.triu_indices(len(pos), 1)].min()


@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 60), seed=st.integers(0, 2**32 - 1))
def test_robots_are_0_4_m_apart_inside_the_box(n, seed):
    """§2: every pair ≥ 0.4 m, all inside the box of side 3·max(1, √(N/20)) around p0."""
    centre = np.array([10.0, 20.0])
    pos = place_robots(generator(seed), centre, n)
    half = spawn_box_side(n) / 2
    assert _min_pair_distance(pos) >= 0.4
    assert np.all(np.abs(pos - centre) <= half)


def test_box_is_3_m_up_to_20_robots_and_grows_with_sqrt_n():
    """§2: 3 m for N ≤ 20, the same density above."""
    assert spawn_box_side(1) == spawn_box_side(20) == 3.0
    assert spawn_box_side(80) == pytest.approx(6.0)
    assert spawn_box_side(1000) == pytest.approx(3 * math.sqrt(50))


@pytest.mark.parametrize("n", [50, 1000])
def test_large_swarms_spawn(n):
    """§2: 50 and 1000 robots can be placed (the authors' rule could not)."""
    pos = place_robots(generator(3), np.array([15.0, 15.0]), n)
    assert pos.shape == (n, 2) and _min_pair_distance(pos) >= 0.4


@pytest.mark.parametrize("r_dist", [0.0, 0.5, 1.0, 1.25])
def test_circle_spawn_centre_is_12_r_dist_from_the_centre(r_dist):
    """§2 circle: p0 = C + 12·r_dist·(cos α, sin α)."""
    for seed in range(5):
        p0 = hs.arena("circle").spawn_centre(generator(seed), r_dist)
        assert np.hypot(*(p0 - 15.0)) == pytest.approx(12 * r_dist)


@pytest.mark.parametrize("name", ["linear", "bimodal"])
@pytest.mark.parametrize("r_dist", [0.0, 0.5, 1.0])
def test_edge_spawn_centre_is_on_y_27_within_24_r_dist(name, r_dist):
    """§2 linear, bimodal: p0 = (15 + 24·r_dist·(U − 0.5), 27)."""
    xs = [hs.arena(name).spawn_centre(generator(s), r_dist) for s in range(20)]
    assert all(p[1] == 27.0 and abs(p[0] - 15.0) <= 12 * r_dist for p in xs)


def test_banana_spawn_centre_in_15_27_square():
    """§2 banana: p0 ~ U([15, 27]²)."""
    ps = np.array([hs.arena("banana").spawn_centre(generator(s), 1.0) for s in range(50)])
    assert ps.min() >= 15 and ps.max() <= 27 and ps.std(axis=0).min() > 1.0


def test_headings_are_wrapped_and_spawn_is_seeded():
    """§2 headings ~ U[0, 2π), stored wrapped to [−π, π); §9 same seed, same swarm."""
    a = spawn(hs.arena("circle"), 20, 1.0, generator(5))
    b = spawn(hs.arena("circle"), 20, 1.0, generator(5))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[1].min() >= -math.pi and a[1].max() < math.pi
