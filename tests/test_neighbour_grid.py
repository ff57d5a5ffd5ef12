"""The kernel's uniform grid finds the same neighbours as the all-pairs loop (docs/performance.md).

Sensing (§4 quadrants, φ of §6) and the collision pass (§3) through the grid must give the very
numbers of the all-pairs path: the same neighbours, the same tie rule (the lower index wins), the
same pushes in the same pair order. Every comparison here is exact (`np.array_equal`).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from conftest import random_genomes
from hetswarm.errors import UserError
from hetswarm.model.regulator import regulator_preset
from hetswarm.seeds import generator
from hetswarm.sim.batch import run_batch, simulate_states
from hetswarm.sim.kernel import _collide, _collide_listed, _sense, _slack, new_grid, robot_vector, sense

CIRCLE = hs.arena("circle")
PARAMS = hs.RobotParams()


def both_senses(pos, head, params=PARAMS, light_ceil=False):
    grid = sense(pos, head, CIRCLE, params, light_ceil, neighbours="grid")
    pairs = sense(pos, head, CIRCLE, params, light_ceil, neighbours="all-pairs")
    return grid, pairs


def assert_same(grid, pairs):
    for name, a, b in zip(("inputs", "light", "phi"), grid, pairs, strict=True):
        assert np.array_equal(a, b), name


# a swarm: robots around one centre within a spread, anywhere from packed to scattered, near the
# arena or kilometres outside it
swarms = st.tuples(
    st.integers(1, 120),  # robots
    st.sampled_from([0.05, 0.5, 2.0, 6.0, 40.0]),  # spread of the positions, m
    st.sampled_from([(15.0, 15.0), (0.0, 0.0), (-3.0e3, 7.0e3), (2.5e5, -1.0e5)]),  # centre
    st.integers(0, 2**32 - 1),  # seed
)


@settings(max_examples=60, deadline=None)
@given(swarms)
def test_grid_sensing_is_the_all_pairs_sensing(swarm):
    """§4, §6: the same quadrant distances, headings, light and φ for random swarms, dense
    clusters and swarms far outside the arena."""
    n, spread, centre, seed = swarm
    rng = generator(seed)
    pos = np.asarray(centre) + rng.uniform(-spread, spread, (n, 2))
    head = rng.uniform(-np.pi, np.pi, n)
    assert_same(*both_senses(pos, head))


def test_grid_sensing_keeps_the_lower_index_on_distance_ties():
    """§4: on a lattice every robot has several neighbours at exactly the same distance in one
    quadrant; the grid picks the same (lower-index) one as the all-pairs loop."""
    side = np.arange(12) * 0.5  # exact in binary: distances tie exactly
    xx, yy = np.meshgrid(side, side)
    pos = np.column_stack([xx.ravel(), yy.ravel()]) + 3.0
    order = generator(5).permutation(len(pos))  # indices scattered over the lattice
    for head in (np.zeros(len(pos)), np.full(len(pos), np.pi / 4)):
        grid, pairs = both_senses(pos[order], head)
        assert_same(grid, pairs)
        assert (pairs[0][:, :4] < 1.01).any()  # ties were there to be broken


def test_grid_sensing_at_the_exact_range_and_on_cell_edges():
    """§4: the range is strict on both paths, for robots exactly on cell boundaries (multiples
    of the range) and a hair inside or outside it."""
    r = PARAMS.sense_range
    base = np.array([[2.0 * r, 2.0 * r]])
    offsets = np.array([[r, 0.0], [0.0, -r], [r * (1 - 1e-12), 0.0], [-r * (1 + 1e-12), 0.0], [r / 2, r / 2]])
    pos = np.vstack([base, base + offsets, [[0.0, 0.0], [-r, -r], [r, -r]]])
    grid, pairs = both_senses(pos, np.linspace(-3, 3, len(pos)))
    assert_same(grid, pairs)


def test_grid_sensing_with_coincident_robots_and_other_ranges():
    """§4: coincident centres (bearing from −h) and sense ranges other than 2 m."""
    rng = generator(11)
    pos = np.repeat(rng.uniform(10, 12, (8, 2)), 3, axis=0)
    head = rng.uniform(-np.pi, np.pi, len(pos))
    for r in (0.3, 2.0, 7.5):
        params = hs.RobotParams(sense_range=r, empty_distance=r + 0.01)
        assert_same(*both_senses(pos, head, params))
        assert_same(*both_senses(pos, head, params, light_ceil=True))


def collide_both(pos, params=PARAMS):
    """One collision pass over all pairs, and one through the partners the grid's sensing listed
    (as the kernel runs it: sense, then pass); the positions after each, and whether the lists held."""
    n = len(pos)
    contact = params.contact_distance
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    unused = np.zeros((n, 2), dtype=np.int64), np.zeros(n)  # all pairs: no lists
    _collide(x, y, contact, *unused)
    gx, gy, head = pos[:, 0].copy(), pos[:, 1].copy(), np.zeros(n)
    g = new_grid(n)
    p = robot_vector(params)
    grid = np.ascontiguousarray(CIRCLE.grid, dtype=np.float64)
    out = np.empty((n, 9)), np.empty(n), np.empty(n)
    listed = _sense(gx, gy, head, grid, float(CIRCLE.cell), False, p, *out, np.ones(n), np.zeros(n), g, True)
    if listed:
        listed = _collide_listed(gx, gy, contact, g.partners, g.moved, g.x0, g.y0, 0.25 * _slack(p))
    else:
        _collide(gx, gy, contact, *unused)
    return (x, y), (gx, gy), listed


@settings(max_examples=60, deadline=None)
@given(swarms)
def test_grid_collisions_are_the_all_pairs_collisions(swarm):
    """§3: one pass over pairs i < j in index order: the same pushes, in the same order."""
    n, spread, centre, seed = swarm
    rng = generator(seed)
    pos = np.asarray(centre) + rng.uniform(-spread, spread, (n, 2)) * 0.2
    (x, y), (gx, gy), _ = collide_both(pos)
    assert np.array_equal(x, gx) and np.array_equal(y, gy)


def test_grid_collisions_of_a_heap_and_of_coincident_robots():
    """§3: pairs that overlap a little (the lists hold), a heap where robots are pushed many times
    in one pass (more partners than a list holds, or pushes that could carry a pair off the
    lists: the pass goes over all pairs instead) and coincident centres (separated along +x)."""
    rng = generator(3)
    chain = np.column_stack([np.arange(40) * 0.1, np.zeros(40)])  # each overlaps its neighbours a little
    heap = rng.uniform(0.0, 0.3, (60, 2))
    same = np.zeros((6, 2))
    held = []
    for pos in (chain, heap, same, np.vstack([heap, chain + 5.0])):
        (x, y), (gx, gy), listed = collide_both(pos)
        assert np.array_equal(x, gx) and np.array_equal(y, gy)
        assert not np.array_equal(x, pos[:, 0]) or not np.array_equal(y, pos[:, 1])  # there were pushes
        held.append(listed)
    assert held == [True, False, False, False]  # both ways of the grid's pass were taken


def test_a_robot_with_more_partners_than_its_list_holds_sends_the_period_to_all_pairs():
    """§3: sensing reports the lists as broken when any robot has more partners than a row holds."""
    from hetswarm.sim.kernel import PARTNERS

    for n, held in ((PARTNERS + 1, True), (PARTNERS + 2, False)):  # robot 0 has n − 1 partners
        pos = np.column_stack([np.linspace(0.0, 0.2, n), np.full(n, 5.0)])
        g = new_grid(n)
        grid = np.ascontiguousarray(CIRCLE.grid, dtype=np.float64)
        out = np.empty((n, 9)), np.empty(n), np.empty(n)
        p = robot_vector(PARAMS)
        listed = _sense(
            pos[:, 0].copy(), pos[:, 1].copy(), np.zeros(n), grid, 1.0, False, p, *out, np.ones(n), np.zeros(n), g, True
        )
        assert listed == held
        assert g.partners[0, 0] == min(n - 1, PARTNERS)


def test_collision_lists_reach_past_the_sensing_range_for_short_sighted_robots():
    """§3, §4: with a sensing range shorter than the collision partners' reach, pairs outside the
    range are still listed and pushed as the all-pairs pass pushes them."""
    params = hs.RobotParams(sense_range=0.05, empty_distance=0.06)
    pos = np.column_stack([np.arange(30) * 0.1, np.zeros(30)]) + generator(9).uniform(-0.01, 0.01, (30, 2))
    (x, y), (gx, gy), listed = collide_both(pos, params)
    assert listed and np.array_equal(x, gx) and np.array_equal(y, gy)


def batch(task, networks, genomes, pos0, head0, neighbours, **kwargs):
    return simulate_states(task, networks, genomes, pos0, head0, neighbours=neighbours, trace=True, **kwargs)


def assert_same_batch(a, b):
    for name in ("fitness", "group_fitness", "order", "group_order", "light", "group_light"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    for name in ("positions", "headings", "network", "light", "order"):
        assert np.array_equal(a.trace[name], b.trace[name], equal_nan=True), name


@pytest.mark.parametrize(
    "n, counts, model",
    [
        (30, (15, 15), "paper"),
        (40, (40,), "paper"),
        (36, (12, 0, 24), "paper+wheels+empty_quadrant+light_cell"),
        (30, (10, 20), "released-spawn"),
    ],
)
def test_whole_episodes_are_the_same_through_the_grid(n, counts, model):
    """§3–§6: 30 s of crowded swarms (collisions, robots outside the arena), K = 1, 2, 3, under
    the paper's model and the released code's aspects: bit-identical metrics and traces."""
    task = hs.Task(n_robots=n, counts=counts, duration=30.0).with_model(model)
    networks = hs.draw_networks(task.controller, generator(2, len(counts)), len(counts))
    genomes = random_genomes(networks, 3)
    rng = generator(8, n)
    centres = np.array([[15.0, 15.0], [0.5, 14.0], [40.0, -20.0]])[:, None, :]
    pos0 = centres + rng.uniform(-1.0, 1.0, (3, n, 2))
    head0 = rng.uniform(-np.pi, np.pi, (3, n))
    assert_same_batch(
        batch(task, networks, genomes, pos0, head0, "grid"), batch(task, networks, genomes, pos0, head0, "all-pairs")
    )


def test_the_adaptive_controller_is_the_same_through_the_grid():
    """§8.4: robots switching networks from the light they sense, grid or all pairs."""
    task = hs.Task(n_robots=40, counts=(20, 20), duration=20.0)
    networks = hs.draw_reservoirs(generator(4), 2)
    genomes = random_genomes(networks, 2)
    seeds = [1, 2]
    reg = regulator_preset("paper")
    a = run_batch(task, networks, genomes, seeds, regulator=reg, trace=True, neighbours="grid")
    b = run_batch(task, networks, genomes, seeds, regulator=reg, trace=True, neighbours="all-pairs")
    assert_same_batch(a, b)


def test_auto_uses_the_grid_for_big_swarms_with_the_same_numbers():
    """The default (`auto`) switches to the grid at `GRID_FROM` robots: same numbers there too."""
    from hetswarm.sim.kernel import GRID_FROM

    n = GRID_FROM + 2
    task = hs.Task(n_robots=n, counts=(n // 2, n - n // 2), duration=5.0)
    networks = hs.draw_reservoirs(generator(6), 2)
    genomes = random_genomes(networks, 2)
    a = run_batch(task, networks, genomes, [3, 4], trace=True)
    b = run_batch(task, networks, genomes, [3, 4], trace=True, neighbours="all-pairs")
    assert_same_batch(a, b)


def test_an_unknown_neighbour_search_is_refused_with_the_valid_ones():
    task = hs.Task(duration=1.0)
    networks = hs.draw_reservoirs(generator(6), 2)
    with pytest.raises(UserError, match="unknown neighbour search 'kd-tree'; valid: auto, grid, all-pairs"):
        run_batch(task, networks, random_genomes(networks, 1), [1], neighbours="kd-tree")
