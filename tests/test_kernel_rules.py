"""SPEC rules stated on the numba kernel itself, and the kernel held to the reference on tiny episodes.

tests/test_spec_rules.py pins the reference to SPEC; here the kernel's own copies of each rule
(cell lookup, quadrants, range, regulator bands, draws, metrics) are pinned directly, and short
episodes (a few robots, a few control periods) hold every other line of the kernel to the
reference, bit for bit where they share arithmetic. Small enough to run with NUMBA_DISABLE_JIT=1,
which is how benchmarks/mutation.py runs them for every kernel mutant (benchmarks/mutation.md).
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import hetswarm as hs
import hetswarm.sim.batch as batch
from conftest import random_genomes
from hetswarm.model.metrics import G_MAX
from hetswarm.model.reference import run_episode
from hetswarm.model.sensors import quadrant
from hetswarm.seeds import generator
from hetswarm.sim.batch import simulate_states
from hetswarm.sim.kernel import (
    Means,
    Switching,
    Trace,
    World,
    _arcs,
    _light,
    _quadrant,
    kernel_for,
    robot_vector,
    spawned_state,
)
from hetswarm.sim.kernel import _collide as _collide_pairs
from hetswarm.sim.kernel import sense as kernel_sense


def test_kernel_cell_lookup_is_floor_rows_are_y_and_outside_is_0():
    """§1: c = floor(x/0.04), r = floor(y/0.04); 0 outside [0, L)², as the reference reads it."""
    grid = np.arange(750 * 750, dtype=np.float64).reshape(750, 750) % 251
    cell = 0.04
    inside = [(0.0, 0.0), (0.04, 0.0), (0.0399, 0.08), (29.999, 29.999), (0.5, 20.0), (20.0, 0.5)]
    expected = [grid[0, 0], grid[0, 1], grid[2, 0], grid[749, 749], grid[500, 12], grid[12, 500]]
    assert [_light(grid, cell, False, x, y) for x, y in inside] == expected
    outside = [(-1e-12, 5.0), (5.0, -1e-12), (30.0, 5.0), (5.0, 30.0), (-5.0, -5.0), (40.0, 40.0)]
    assert [_light(grid, cell, False, x, y) for x, y in outside] == [0.0] * 6
    wide = np.ones((2, 3))  # a non-square grid: columns bound x, rows bound y
    assert [_light(wide, 1.0, False, x, y) for x, y in ((2.5, 1.5), (1.5, 2.5), (3.0, 0.5))] == [1.0, 0.0, 0.0]


_DIAGONALS = [
    (1.0, 1.0),
    (1.0, -1.0),
    (-1.0, 1.0),
    (-1.0, -1.0),
    (1.0, 0.0),
    (0.0, 1.0),
    (-1.0, 0.0),
    (0.0, -1.0),
    (-1.0, -0.0),
    (2.5, 2.5),
    (-3.0, 3.0),
    (0.5, 0.5),
    (-0.5, 0.5),
    (0.5, -0.5),
    (-0.5, -0.5),
    (0.25, -0.25),
    (-0.25, 0.25),
    (1e-3, 1e-3),
    (-1e-3, 1e-3),
]


@pytest.mark.parametrize("fx, fy", _DIAGONALS)
def test_kernel_quadrant_of_each_edge_ray_is_the_interval_that_starts_there(fx, fy):
    """§4: a neighbour exactly on a quadrant edge belongs where its interval starts, like atan2 in the reference."""
    assert _quadrant(fx, fy) == quadrant(np.array(math.atan2(fy, fx) if (fx, fy) != (-1.0, 0.0) else -math.pi))


@settings(max_examples=300, deadline=None)
@given(fx=st.floats(-5, 5, allow_nan=False), fy=st.floats(-5, 5, allow_nan=False))
def test_kernel_quadrant_agrees_with_the_bearing_of_the_reference(fx, fy):
    """§4: the kernel's branch-free quadrant is the quadrant of β = atan2(fy, fx) wrapped to [−π, π).

    Within a few ulps of an edge, atan2 can round a bearing onto the edge ((−5, −4.999999999999999)
    gives −3π/4 exactly, though it lies just past it): there the kernel's exact comparison and the
    reference's rounded angle may differ, so those bearings are left to the edge-ray test above.
    """
    assume(fx != 0.0 or fy != 0.0)  # the kernel handles coincident robots before it asks
    beta = math.atan2(fy, fx)
    beta = -math.pi if beta == math.pi else beta
    edges = (-3 * math.pi / 4, -math.pi / 4, math.pi / 4, 3 * math.pi / 4)
    assume(all(abs(beta - e) > 8 * math.ulp(e) for e in edges) or (abs(fx) == abs(fy)))
    assert _quadrant(fx, fy) == int(quadrant(np.array(beta)))


def test_kernel_order_counts_neighbours_strictly_within_2_m():
    """§6: φ over the robots strictly closer than 2.0 m; 0 with none (kernel sensing)."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [10.0, 0.0], [10.0, 1.9999999]])
    heads = np.array([0.0, math.pi / 2, math.pi, 1.0, 1.0])
    _, _, phi = kernel_sense(pos, heads, hs.arena("circle"), hs.RobotParams())
    assert phi[0] == pytest.approx(abs(1 + 1j) / 2) and phi[1] == pytest.approx(abs(1 + 1j) / 2)
    assert phi[2] == 0.0 and phi[3] == pytest.approx(1.0) and phi[4] == pytest.approx(1.0)


def test_kernel_empty_quadrant_reads_the_empty_distance_parameter():
    """§4: an empty quadrant reads `empty_distance` (2.01 by default) − 1, and θ = 0."""
    for empty in (2.01, 2.5):
        inputs, _, _ = kernel_sense(
            np.array([[5.0, 5.0]]), np.array([0.3]), hs.arena("circle"), hs.RobotParams(empty_distance=empty)
        )
        assert inputs[0, :4].tolist() == pytest.approx([empty - 1.0] * 4) and inputs[0, 4:8].tolist() == [0.0] * 4


def test_kernel_range_follows_the_sense_range_parameter():
    """§4: neighbours strictly within `sense_range` are seen, whatever its value."""
    pos = np.array([[5.0, 5.0], [6.0, 5.0], [5.0, 6.5]])
    for r, seen in ((1.0, [2.01, 2.01]), (1.5, [1.0, 2.01]), (1.6, [1.0, 1.5])):
        inputs, _, _ = kernel_sense(pos, np.zeros(3), hs.arena("circle"), hs.RobotParams(sense_range=r))
        assert (inputs[0, :2] + 1.0).tolist() == pytest.approx(seen)
    half = np.array([[5.0, 5.0], [5.5, 5.0]])  # exactly 0.5 m apart: unseen with a 0.5 m range
    inputs, _, phi = kernel_sense(half, np.zeros(2), hs.arena("circle"), hs.RobotParams(sense_range=0.5))
    assert inputs[0, 0] + 1.0 == pytest.approx(2.01) and phi.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("r", [2.0, 0.5, 7.0])
def test_a_neighbour_a_hair_inside_the_range_is_seen(r):
    """§4: the range test is exact: a robot at r·(1 − 1e-10) is seen, one at r·(1 + 1e-12) is not."""
    pos = np.array([[5.0, 5.0], [5.0 + r * (1 - 1e-10), 5.0], [5.0, 5.0 - r * (1 + 1e-12)]])
    assert pos[1, 0] - 5.0 < r and 5.0 - pos[2, 1] > r
    inputs, _, phi = kernel_sense(pos, np.zeros(3), hs.arena("circle"), hs.RobotParams(sense_range=r))
    ref = hs.observe(pos, np.zeros(3), "circle", hs.RobotParams(sense_range=r))
    assert inputs[0, 0] + 1.0 == pytest.approx(r) and inputs[0, 3] + 1.0 == pytest.approx(2.01)
    assert np.array_equal(inputs, ref) and phi[2] == 0.0


def _move_one(omega):
    x, y, h = np.array([1.0]), np.array([2.0]), np.array([0.3])
    _arcs(x, y, h, np.array([0.1]), np.array([omega]), 0.05, np.cos(h), np.sin(h), np.zeros(1))
    return x[0], y[0], h[0]


def test_kernel_turn_rate_of_exactly_1e_9_is_an_arc_and_below_it_a_line():
    """§3: the kernel moves along the exact arc unless |ω| < 1e-9 (the two differ by ~5e-9 m here)."""
    line = (1.0 + 0.1 * math.cos(0.3) * 0.05, 2.0 + 0.1 * math.sin(0.3) * 0.05)
    for om in (1e-9, -1e-9):
        x, y, h = _move_one(om)
        nh = 0.3 + om * 0.05
        arc = (1.0 + 0.1 / om * (math.sin(nh) - math.sin(0.3)), 2.0 + -0.1 / om * (math.cos(nh) - math.cos(0.3)))
        assert abs(x - arc[0]) < 1e-12 and abs(y - arc[1]) < 1e-12 and h == nh
        assert math.hypot(x - line[0], y - line[1]) > 1e-9
    x, y, _ = _move_one(9.99e-10)
    assert (x, y) == pytest.approx(line, abs=1e-15)


def _collide(pos, contact):
    """One collision pass over all pairs (tests/test_neighbour_grid.py holds the grid's to it)."""
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    _collide_pairs(x, y, contact, np.zeros((len(pos), 2), dtype=np.int64), np.zeros(len(pos)))
    return np.column_stack([x, y])


def test_kernel_coincident_robots_separate_along_plus_x():
    """§3: coincident centres are pushed apart along +x, half the overlap each."""
    assert _collide(np.array([[2.0, 2.0], [2.0, 2.0]]), 0.11).tolist() == [[1.945, 2.0], [2.055, 2.0]]


@pytest.mark.parametrize("contact", [0.11, 1.2])
def test_kernel_pushes_any_overlap_however_small_and_no_touching_pair(contact):
    """§3: overlapping is centre distance < 2·radius, exactly, for any body size; bit for bit the reference's push."""
    from hetswarm.model.robot import resolve_collisions

    d = contact * (1 - 1e-10)
    for pos in (
        np.array([[1.0, 1.0], [1.0 + d, 1.0]]),
        np.array([[1.0, 1.0], [1.0 + 0.6 * d, 1.0 + 0.8 * d]]),
        np.array([[1.0, 1.0], [1.0 + contact, 1.0]]),
        np.array([[0.0, 0.0], [0.3 * contact, 0.0]]),
        np.array([[0.003, 1.0], [0.003 + 4 * contact, 1.0]]),
    ):  # 0.003 − 0.055 + 0.055 ≠ 0.003
        assert np.array_equal(_collide(pos, contact), resolve_collisions(pos.copy(), contact))
    assert _collide(np.array([[1.0, 1.0], [1.0 + d, 1.0]]), contact)[0, 0] < 1.0  # pushed by ~1e-11 m
    assert _collide(np.array([[1.0, 1.0], [1.0 + contact, 1.0]]), contact)[0, 0] == 1.0  # touching: not pushed


def test_kernel_collision_pass_goes_on_after_a_touching_or_distant_pair():
    """§3: every pair i < j is visited: a pair just apart (1) or far (2) does not end robot 0's row."""
    from hetswarm.model.robot import resolve_collisions

    apart = 0.11 * (1 + 1e-10)  # diagonal, 1e-11 m beyond touching: only the exact test tells
    pos = np.array([[1.0, 1.0], [1.0 + 0.6 * apart, 1.0 + 0.8 * apart], [3.0, 3.0], [1.0, 1.05], [1.0, 0.96]])
    got = _collide(pos, 0.11)
    assert np.array_equal(got, resolve_collisions(pos.copy(), 0.11))
    assert got[3, 1] > 1.05 and got[4, 1] < 0.96


def test_kernel_ties_in_distance_go_to_the_lower_index_for_every_robot():
    """§4: equal distances in one quadrant: the lower index wins, for the last robot as for the first."""
    pos = np.array([[11.0, 10.5], [11.0, 9.5], [9.0, 10.5], [9.0, 9.5], [10.0, 10.0]])
    heads = np.array([0.1, 0.2, 0.3, 0.4, 0.0])
    inputs, _, _ = kernel_sense(pos, heads, hs.arena("circle"), hs.RobotParams())
    assert np.array_equal(inputs, hs.observe(pos, heads, "circle"))
    assert inputs[4, 4] == pytest.approx(0.1 / math.pi) and inputs[4, 6] == pytest.approx(0.3 / math.pi)
    assert inputs[4, 0] + 1.0 == pytest.approx(math.hypot(1.0, 0.5))


# ---------------------------------------------------------------- §8.3, §8.4 the kernel's regulator

_LIGHTS = (229.5, 229.0, 150.0, 76.0, 50.0)  # above, on, between, on and below the paper's thresholds


def _light_strip():
    """A 30 × 6 m strip of five 6 m cells whose light is _LIGHTS, a robot in the middle of each."""
    arena = hs.arena_from_array(np.array([_LIGHTS]), 30.0, name="strip")
    pos = np.array([[[3.0 + 6.0 * k, 3.0] for k in range(5)]])
    return arena, pos, np.zeros((1, 5))


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_light_exactly_on_a_threshold_takes_the_lower_bands_p_green(engine):
    """§8.3: band b is thresholds[b] < ℓ ≤ thresholds[b−1]; P_green 1, 0, 1 makes each band visible."""
    arena, pos, head = _light_strip()
    task = hs.Task(arena=arena, n_robots=5, counts=(3, 2), duration=0.1)
    res = hs.draw_reservoirs(generator(1), 2)
    reg = hs.Regulator((229.0, 76.0), (1.0, 0.0, 1.0), period=0.1)
    draws = np.full((1, 1, 5), 0.5)
    out = simulate_states(task, res, np.zeros(36), pos, head, regulator=reg, draws=draws, trace=True, engine=engine)
    # ℓ = 229.5 → band 0 (group 0); 229 and 150 → band 1 (group 1); 76 and 50 → band 2 (group 0)
    assert out.trace["network"][0, 1].tolist() == [0, 1, 1, 0, 0]


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_papers_regulator_bands_in_the_kernel(engine):
    """§8.3: the paper's P_green 1, 0.75, 0.5: a draw of 0.74 expresses group 0 in bands 0 and 1 only, 0.99 in band 0."""
    arena, pos, head = _light_strip()
    task = hs.Task(arena=arena, n_robots=5, counts=(3, 2), duration=0.2)
    res = hs.draw_reservoirs(generator(1), 2)
    reg = hs.regulator_preset("paper").with_period(0.1)
    draws = np.array([[[0.74] * 5, [0.99] * 5]])
    out = simulate_states(task, res, np.zeros(36), pos, head, regulator=reg, draws=draws, trace=True, engine=engine)
    assert out.trace["network"][0, 1].tolist() == [0, 0, 0, 1, 1]
    assert out.trace["network"][0, 2].tolist() == [0, 1, 1, 1, 1]


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_a_draw_below_p_green_expresses_group_0_and_p_green_0_never_does(engine):
    """§8.4: group 0 with probability P_green: a U[0, 1) draw u expresses it iff u < P_green."""
    arena, pos, head = _light_strip()
    task = hs.Task(arena=arena, n_robots=5, counts=(3, 2), duration=0.1)
    res = hs.draw_reservoirs(generator(1), 2)
    below_one = np.nextafter(1.0, 0.0)
    for p, draw, network in ((0.0, 0.0, 1), (1.0, below_one, 0), (0.5, 0.5, 1), (0.5, np.nextafter(0.5, 0.0), 0)):
        reg = hs.Regulator((100.0,), (p, p), period=0.1)
        out = simulate_states(
            task, res, np.zeros(36), pos, head, regulator=reg, draws=np.full((1, 1, 5), draw), trace=True, engine=engine
        )
        assert out.trace["network"][0, 1].tolist() == [network] * 5, (p, draw)


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_networks_are_redrawn_at_t_0_and_every_period_only(engine):
    """§8.4: each robot draws at t = 0 and every `period`, and keeps its network in between."""
    arena, pos, head = _light_strip()
    task = hs.Task(arena=arena, n_robots=5, counts=(5, 0), duration=0.6)
    res = hs.draw_reservoirs(generator(1), 2)
    reg = hs.Regulator((100.0,), (0.5, 0.5), period=0.2)
    draws = np.array([[[0.9, 0.1, 0.9, 0.1, 0.9], [0.1, 0.9, 0.1, 0.9, 0.1], [0.9, 0.9, 0.1, 0.1, 0.9]]])
    out = simulate_states(task, res, np.zeros(36), pos, head, regulator=reg, draws=draws, trace=True, engine=engine)
    net = out.trace["network"][0, 1:]  # frame t + 1 holds the network of control period t
    expected = (draws[0] >= 0.5).astype(int)
    assert net.tolist() == [list(expected[t // 2]) for t in range(6)]


# ---------------------------------------------------------------- §6 metrics of the kernel


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_a_lone_robot_with_zero_weights_drives_straight_at_0_025_m_s(engine):
    """§3, §6: W_out = 0 gives v = w = 0, so u = 0.025 m/s; l_t is sampled after each move, t = 1 … T."""
    task = hs.Task(arena="linear", n_robots=1, counts=(1,), duration=1.0)
    res = hs.draw_reservoirs(generator(1), 1)
    x0 = 10.0101
    out = simulate_states(
        task, res, np.zeros(18), np.array([[[x0, 5.0]]]), np.array([[0.0]]), trace=True, engine=engine
    )
    xs = x0 + 0.0025 * np.arange(1, 11)
    light = hs.arena("linear").light(np.column_stack([xs, np.full(10, 5.0)]))
    assert out.trace["swarm_light"][0] == pytest.approx(light, abs=1e-4)
    assert out.fitness[0] == pytest.approx(light.mean() / 255.0, abs=1e-15)
    assert out.group_fitness[0, 0] == pytest.approx(light.mean() / 255.0, abs=1e-15)
    assert out.trace["positions"][0, -1, 0].tolist() == pytest.approx([x0 + 0.025, 5.0], abs=1e-5)
    assert out.order[0] == 0.0 and out.group_order[0, 0] == 0.0  # alone: φ = 0
    assert out.trace["group_light"][0, :, 0] == pytest.approx(light, abs=1e-4)  # a group of one robot
    assert out.trace["group_order"][0, :, 0].tolist() == [0.0] * 10
    one = simulate_states(
        hs.Task(arena="linear", n_robots=1, counts=(1,), duration=0.1),
        res,
        np.zeros(18),
        np.array([[[x0, 5.0]]]),
        np.array([[0.0]]),
        engine=engine,
    )
    assert one.group_fitness[0, 0] == pytest.approx(light[0] / 255.0) and one.group_order[0, 0] == 0.0


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_an_aligned_pair_has_order_1_and_each_group_its_own_light(engine):
    """§6: Φ_t = mean φ_n; per-group fitness and order over each group's members; NaN for an empty group."""
    task = hs.Task(arena="linear", n_robots=2, counts=(1, 0, 1), duration=0.3)
    res = hs.draw_reservoirs(generator(1), 3)
    pos0 = np.array([[[6.0101, 5.0], [21.0101, 5.5]]])
    out = simulate_states(task, res, np.zeros(54), pos0, np.array([[0.0, 0.0]]), trace=True, engine=engine)
    lights = [hs.arena("linear").light(pos0[0] + [0.0025 * t, 0.0]) for t in (1, 2, 3)]
    assert out.group_fitness[0, 0] == pytest.approx(np.mean([l[0] for l in lights]) / 255.0, abs=1e-15)
    assert out.group_fitness[0, 2] == pytest.approx(np.mean([l[1] for l in lights]) / 255.0, abs=1e-15)
    assert np.isnan(out.group_fitness[0, 1]) and np.isnan(out.group_order[0, 1])
    assert out.order[0] == 0.0  # 15 m apart: no neighbours
    near = simulate_states(
        task, res, np.zeros(54), np.array([[[6.0, 5.0], [7.0, 5.0]]]), np.array([[0.3, 0.3]]), trace=True, engine=engine
    )
    assert near.order[0] == pytest.approx(1.0) and near.group_order[0, [0, 2]] == pytest.approx([1.0, 1.0])
    assert np.isnan(near.trace["group_light"][0, :, 1]).all() and np.isnan(near.trace["group_order"][0, :, 1]).all()
    assert near.trace["order"][0] == pytest.approx(np.ones(3))


# ---------------------------------------------------------------- the kernel held to the reference


def _crowd(n_episodes, n_robots, seed):
    """Swarms half packed to collide, half spread beyond the 2 m range, the first straddling the left edge."""
    rng = generator(seed)
    centres = rng.uniform(1.0, 29.0, (n_episodes, 1, 2))
    centres[0, 0] = (0.1, 15.0)
    spread = np.where(np.arange(n_robots) % 2 == 0, 0.25, 2.5)[None, :, None]
    pos = centres + spread * rng.uniform(-1.0, 1.0, (n_episodes, n_robots, 2))
    head = rng.uniform(-np.pi, np.pi, (n_episodes, n_robots))
    return pos, head


def _kernel_state(task, res, genomes, pos0, head0, chunks):
    """The kernel's float64 end state and metrics, advanced over `chunks` (t0, t1) pairs."""
    e, n, k = pos0.shape[0], task.n_robots, res.n_groups
    st = spawned_state(pos0, head0, task.groups, k)
    out = Means(np.full(e, -1.0), np.full(e, -1.0), np.full((e, k), -1.0), np.full((e, k), -1.0))
    no_trace = Trace(
        0,
        np.zeros((0, 0, n, 2)),
        np.zeros((0, 0, n)),
        np.zeros((0, 0, n), np.int8),
        np.zeros((0, 0, n)),
        np.zeros((0, 0, k + 1)),
        np.zeros((0, 0, k + 1)),
    )
    world = World(task.field.grid, task.field.cell, False, robot_vector(task.robot), task.n_steps, res.hidden)
    off = Switching(np.zeros(0), np.ones(1), 0, np.zeros((e, 0, n)))
    kernel, ctrl = kernel_for(res.spec), res.kernel_arrays(np.stack([res.weights(g) for g in genomes]))
    for t0, t1 in chunks:
        kernel(ctrl, world, st, off, no_trace, out, t0, t1)
    # the §6 means as the reference reports them: light / 255 (the light fitness), order as is
    metrics = [out.light / G_MAX, out.group_light / G_MAX, out.order, out.group_order]
    return np.stack([st.x, st.y], axis=2), st.h, metrics


def _agree(task, res, genomes, pos0, head0):
    """Kernel end state within 1e-9 of the reference, metrics within 1e-10, in one call and in chunks."""
    steps = task.n_steps
    pos, head, metrics = _kernel_state(task, res, genomes, pos0, head0, [(0, steps)])
    pos2, head2, metrics2 = _kernel_state(
        task, res, genomes, pos0, head0, [(0, 1), (1, steps // 2), (steps // 2, steps)]
    )
    assert pos.tobytes() == pos2.tobytes() and head.tobytes() == head2.tobytes()
    assert all(a.tobytes() == b.tobytes() for a, b in zip(metrics, metrics2))
    for e in range(len(pos0)):
        ref = run_episode(task, res, genomes[e], pos0[e], head0[e], trace_every=steps)
        end_pos, end_head = ref["frames"][-1][:2]
        assert np.abs(pos[e] - end_pos).max() < 1e-9
        assert np.abs(np.angle(np.exp(1j * (head[e] - end_head)))).max() < 1e-9
        for got, name in zip(metrics, ("light", "group_light", "order", "group_order")):
            np.testing.assert_allclose(got[e], ref[name], rtol=1e-10, atol=1e-14, err_msg=name)
    return pos


def test_kernel_agrees_with_reference_on_crowded_tiny_episodes():
    """§3–§6: collisions, robots outside the arena, three groups with an empty one, in chunks or not."""
    task = hs.Task(n_robots=6, counts=(2, 0, 4), duration=1.5)
    res = hs.draw_reservoirs(generator(1, 3), 3)
    pos0, head0 = _crowd(2, 6, 4)
    pos = _agree(task, res, random_genomes(res, 2), pos0, head0)
    assert (pos[0, :, 0] < 0).any() and (pos[0, :, 0] > 0).any()  # straddles the edge


def test_kernel_agrees_with_reference_for_other_robot_parameters():
    """§3: every robot constant reaches the kernel from the parameter object (reverse clipping, 3 substeps)."""
    robot = hs.RobotParams(
        radius=0.07,
        axle=0.09,
        wheel_max=0.12,
        speed_offset=-0.06,
        speed_scale=0.15,
        turn_scale=0.9,
        control_dt=0.2,
        substeps=3,
        sense_range=1.2,
        empty_distance=1.5,
    )
    task = hs.Task(n_robots=5, counts=(3, 2), duration=1.6, robot=robot)
    res = hs.draw_reservoirs(generator(2, 2), 2)
    pos0, head0 = _crowd(2, 5, 6)
    _agree(task, res, random_genomes(res, 2, seed=5) * 2.0, pos0, head0)


def test_kernel_agrees_with_reference_with_many_groups_and_saturated_outputs():
    """§5: each robot's own group's W_out; outputs saturate, wheels clip."""
    task = hs.Task(n_robots=7, counts=(1, 2, 4), duration=1.0)
    res = hs.draw_reservoirs(generator(3, 3), 3)
    pos0, head0 = _crowd(1, 7, 8)
    _agree(
        task,
        res,
        random_genomes(res, 1, seed=7) * 3.0,
        pos0 * 0 + pos0[:, :1] + np.linspace(0, 1.2, 7)[None, :, None],
        head0,
    )


def test_kernel_agrees_with_reference_for_reservoirs_of_other_sizes():
    """§5: H hidden units per layer (9 in the paper); the kernel sizes its layers from the reservoirs."""
    task = hs.Task(n_robots=4, counts=(2, 2), duration=0.8)
    pos0, head0 = _crowd(1, 4, 14)
    for hidden in (4, 13):
        res = hs.draw_reservoirs(generator(7, hidden), 2, hidden)
        _agree(task, res, random_genomes(res, 1, seed=hidden), pos0, head0)


def _traces(task, res, genomes, pos0, head0, regulator=None, draws=None, every=1):
    ker = simulate_states(
        task, res, genomes, pos0, head0, regulator=regulator, draws=draws, trace=True, trace_every=every
    )
    ref = simulate_states(
        task,
        res,
        genomes,
        pos0,
        head0,
        regulator=regulator,
        draws=draws,
        trace=True,
        trace_every=every,
        engine="reference",
    )
    return ker, ref


@pytest.mark.parametrize("every", [1, 3])
def test_kernel_trace_agrees_with_reference_trace(every):
    """§6: the trace — positions, headings, networks, light, l_t and Φ_t per group — every k-th period."""
    task = hs.Task(n_robots=5, counts=(3, 0, 2), duration=0.8)
    res = hs.draw_reservoirs(generator(4, 3), 3)
    pos0, head0 = _crowd(2, 5, 10)
    ker, ref = _traces(task, res, random_genomes(res, 2), pos0, head0, every=every)
    assert ker.trace["positions"].shape == (2, 8 // every + 1, 5, 2)
    for name in ("positions", "headings", "light", "swarm_light", "group_light", "order", "group_order"):
        np.testing.assert_allclose(ker.trace[name], ref.trace[name], rtol=1e-6, atol=1e-5, err_msg=name)
    assert np.array_equal(ker.trace["network"], ref.trace["network"])


def test_kernel_adaptive_trace_agrees_with_reference_in_any_chunking():
    """§8.4: the adaptive controller in the kernel, draw for draw, whatever the chunk length (§9)."""
    task = hs.Task(n_robots=6, counts=(3, 3), r_dist=0.4, duration=1.2)
    res = hs.draw_reservoirs(generator(5), 2)
    reg = hs.Regulator((229.0, 150.0, 76.0), (0.9, 0.6, 0.4, 0.2), period=0.3)
    pos0, head0 = _crowd(2, 6, 12)
    pos0 = pos0 * 0.2 + 12.0  # near the source, across the bands
    draws = generator(6).random((2, 4, 6))
    genomes = random_genomes(res, 2)
    ker, ref = _traces(task, res, genomes, pos0, head0, reg, draws)
    assert np.array_equal(ker.trace["network"], ref.trace["network"])
    assert len(np.unique(ker.trace["network"][:, 1:])) == 2
    np.testing.assert_allclose(ker.fitness, ref.fitness, rtol=1e-10)
    np.testing.assert_allclose(ker.group_order, ref.group_order, rtol=1e-10)
    saved = batch.CHUNK_WORK
    try:
        batch.CHUNK_WORK = 6 * 2 * 5  # five control periods per kernel call
        parts = simulate_states(task, res, genomes, pos0, head0, regulator=reg, draws=draws, trace=True)
    finally:
        batch.CHUNK_WORK = saved
    for name, array in ker.trace.items():
        assert np.asarray(array).tobytes() == np.asarray(parts.trace[name]).tobytes(), name
    assert ker.fitness.tobytes() == parts.fitness.tobytes()
