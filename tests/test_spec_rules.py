"""Every boundary, constant and distribution of SPEC §1–§8 stated as a test of the NumPy reference.

Kernel and reference can agree and both be wrong; these tests state the rule itself (benchmarks/mutation.md).
The same rules on the numba kernel: tests/test_kernel_rules.py.
"""

import math

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.model import spawn as spawn_module
from hetswarm.model.arenas import CELL, SIDE, cell_centres, wrap
from hetswarm.model.controllers import HIDDEN, N_OUTPUTS
from hetswarm.model.metrics import G_MAX, group_means, order_per_robot
from hetswarm.model.robot import resolve_collisions, unicycle_step, wheel_commands
from hetswarm.model.sensors import N_INPUTS, neighbours, quadrant
from hetswarm.model.spawn import MAX_TRIES, MIN_GAP, place_robots, spawn, spawn_box_side
from hetswarm.seeds import generator

# ---------------------------------------------------------------- §1 world and grid


def test_world_is_30_m_in_cells_of_0_04_m():
    """§1: L = 30 m, cells of 0.04 m, cell (r, c) holds G at its centre (0.04c + 0.02, 0.04r + 0.02)."""
    assert (SIDE, CELL) == (30.0, 0.04)
    x, y = cell_centres()
    assert x.shape == (750, 750)
    assert x[0, :3] == pytest.approx([0.02, 0.06, 0.10]) and y[:3, 0] == pytest.approx([0.02, 0.06, 0.10])
    assert x[0, -1] == pytest.approx(29.98) and np.all(x[0] == x[-1]) and np.all(y[:, 0] == y[:, -1])


def test_cell_lookup_is_floor_rows_are_y_and_outside_is_0():
    """§1: c = floor(x/0.04), r = floor(y/0.04); G = 0 outside [0, L)²; a cell's lower edges belong to it."""
    grid = np.arange(750 * 750, dtype=np.float64).reshape(750, 750) % 251  # every cell distinguishable
    a = hs.arena_from_array(grid, 30.0)
    pts = np.array([[0.0, 0.0], [0.04, 0.0], [0.0399, 0.08], [29.999, 29.999], [0.5, 20.0], [20.0, 0.5]])
    assert a.light(pts).tolist() == [grid[0, 0], grid[0, 1], grid[2, 0], grid[749, 749], grid[500, 12], grid[12, 500]]
    outside = np.array([[-1e-12, 5.0], [5.0, -1e-12], [30.0, 5.0], [5.0, 30.0], [-5.0, -5.0], [40.0, 40.0]])
    assert a.light(outside).tolist() == [0.0] * 6


# ---------------------------------------------------------------- §2 the four fields, exactly


def _formula(name):
    x, y = cell_centres()
    if name == "circle":
        return 255.0 * np.maximum(0.0, 1.0 - np.hypot(x - 15.0, y - 15.0) / 15.0)
    if name == "linear":
        return 255.0 * (1.0 - x / 30.0)
    if name == "bimodal":
        g = np.exp(-np.hypot(x - 15.0, y - 7.5) / 7.5) + np.exp(-np.hypot(x - 15.0, y - 22.5) / 7.5)
        return 255.0 * (g - g.min()) / (g.max() - g.min())
    u, v = -2.0 + 4.0 * x / 30.0, -1.0 + 4.0 * y / 30.0
    f = (1.0 - u) ** 2 + 100.0 * (v - u**2) ** 2
    return 255.0 * (1.0 - np.log(1.0 + f) / np.log(1.0 + f.max()))


@pytest.mark.parametrize("name", ["circle", "linear", "bimodal", "banana"])
def test_every_cell_holds_the_arena_formula_at_its_centre(name):
    """§2: circle 255·max(0, 1 − ‖p − C‖/15); linear 255(1 − x/30); bimodal and banana min–max normalised."""
    np.testing.assert_allclose(hs.arena(name).grid, _formula(name), rtol=0, atol=1e-9)


def test_bimodal_spans_0_to_255_and_banana_is_0_at_f_max():
    """§2: bimodal is min–max normalised over the cell centres; banana is 0 where f = f_max, below 255 elsewhere."""
    bimodal, banana = hs.arena("bimodal").grid, hs.arena("banana").grid
    assert bimodal.min() == pytest.approx(0.0, abs=1e-9) and bimodal.max() == pytest.approx(255.0, abs=1e-9)
    assert banana.min() == pytest.approx(0.0, abs=1e-9) and 254.9 < banana.max() < 255.0


def test_the_source_is_the_brightest_cell_centre():
    """§2: the source is the arg-max of G; circle (15, 15) up to a cell, linear on the x = 0 column."""
    for name in ("circle", "linear", "bimodal", "banana"):
        a = hs.arena(name)
        assert a.light(a.source[None])[0] == a.grid.max()
    circle = hs.arena("circle").source
    assert np.all(np.abs(circle - 15.0) <= 0.02 + 1e-12)
    assert hs.arena("linear").source.tolist() == pytest.approx([0.02, 14.98])


def test_source_ties_go_to_the_cell_nearest_the_arena_centre():
    """§2: a flat field's source is the centre-most of its brightest cells (x along columns, y along rows)."""
    a = hs.arena_from_array(np.full((5, 5), 100.0), 5.0)
    assert a.source.tolist() == [2.5, 2.5]
    grid = np.zeros((4, 6))
    grid[0, 0] = grid[3, 5] = grid[1, 2] = 50.0
    assert hs.arena_from_array(grid, 6.0).source.tolist() == [2.5, 1.5]
    wide = np.zeros((2, 8))  # centre (4, 1): the cell at x = 5.5 is nearer than the one at x = 1.5
    wide[0, 1] = wide[0, 5] = 9.0
    assert hs.arena_from_array(wide, 8.0).source.tolist() == [5.5, 0.5]
    tall = np.zeros((8, 2))  # centre (1, 4): the cell at y = 5.5 is nearer than the one at y = 1.5
    tall[1, 0] = tall[5, 0] = 9.0
    assert hs.arena_from_array(tall, 2.0).source.tolist() == [0.5, 5.5]


# ---------------------------------------------------------------- §2 spawn centres


def _centres(name, r_dist, n=4000, seed=0):
    rng = generator(seed, 99)
    ps = np.array([hs.arena(name).spawn_centre(rng, r_dist) for _ in range(n)])
    assert ps.shape == (n, 2)
    return ps


def test_spawn_centres_are_the_spec_formulas_of_the_generators_next_draws():
    """§2: circle p0 = C + 12·r_dist·(cos α, sin α) with α = U[0, 2π); edge p0 = (15 + 24·r_dist·(U − 0.5), 27);
    banana p0 = U([15, 27]²): each from the episode generator's next draws, in that order."""
    for r_dist in (0.3, 1.0):
        twin = generator(5, 1)
        alpha = twin.uniform(0.0, 2 * math.pi)
        p0 = hs.arena("circle").spawn_centre(generator(5, 1), r_dist)
        assert p0.tolist() == [15.0 + 12.0 * r_dist * math.cos(alpha), 15.0 + 12.0 * r_dist * math.sin(alpha)]
        for name in ("linear", "bimodal"):
            u = generator(5, 2).random()
            assert hs.arena(name).spawn_centre(generator(5, 2), r_dist).tolist() == [
                15.0 + 24.0 * r_dist * (u - 0.5),
                27.0,
            ]
    assert (
        hs.arena("banana").spawn_centre(generator(5, 3), 0.7).tolist()
        == generator(5, 3).uniform(15.0, 27.0, 2).tolist()
    )
    grid = np.zeros((10, 10))
    grid[2, 3] = 1.0
    user = hs.arena_from_array(grid, 20.0)  # source (7, 5), radius 0.4 · 20 m
    alpha = generator(5, 4).uniform(0.0, 2 * math.pi)
    assert user.spawn_centre(generator(5, 4), 0.5).tolist() == [
        7.0 + 4.0 * math.cos(alpha),
        5.0 + 4.0 * math.sin(alpha),
    ]


def test_a_seed_spawns_the_same_swarm_in_every_version():
    """§9: the same seed gives the same spawn, here and in any later version of the code: every number the
    project has published depends on it. A deliberate change to the draws must update these values."""
    pos, heads = spawn(hs.arena("circle"), 20, 1.0, generator(2026))
    assert pos[[0, 7, 19]].tolist() == [
        [20.60164553896246, 25.725291230297238],
        [19.61428507714291, 26.048484553272445],
        [18.961672891945614, 26.74064721701073],
    ]
    assert heads[[0, 19]].tolist() == [2.516141428081863, -2.9798971862521735]
    pos, heads = spawn(hs.arena("banana"), 50, 1.0, generator(2026, 1))
    assert pos[[0, 49]].tolist() == [[25.147194754316217, 19.023587588491502], [22.119105876877924, 16.337380573368332]]
    assert heads[49] == 0.9545824669863212


def test_spawn_draws_positions_then_headings():
    """§2: robots first (each ≥ 0.4 m from those before), then headings U[0, 2π), stored wrapped."""
    circle = hs.arena("circle")
    pos, heads = spawn(circle, 5, 0.5, generator(6))
    twin = generator(6)
    p0 = circle.spawn_centre(twin, 0.5)
    assert np.array_equal(pos, place_robots(twin, p0, 5))
    assert np.array_equal(heads, wrap(twin.uniform(0.0, 2 * math.pi, 5)))


def test_banana_spawn_centre_is_uniform_on_15_27_squared():
    """§2 banana: p0 ~ U([15, 27]²): over many draws both coordinates fill [15, 27] evenly, whatever r_dist."""
    ps = _centres("banana", 1.0)
    assert ps.min() >= 15.0 and ps.max() < 27.0
    for axis in (0, 1):
        assert ps[:, axis].min() < 15.05 and ps[:, axis].max() > 26.95  # U[15, 26]² or U[16, 27]² fail here
        counts = np.histogram(ps[:, axis], bins=6, range=(15.0, 27.0))[0]
        assert np.all(np.abs(counts / len(ps) - 1 / 6) < 0.03)
    assert np.array_equal(_centres("banana", 0.0, 50), _centres("banana", 1.25, 50))  # r_dist unused


@pytest.mark.parametrize("r_dist", [0.25, 1.0])
def test_circle_spawn_angle_is_uniform_on_0_2pi(r_dist):
    """§2 circle: p0 = C + 12·r_dist·(cos α, sin α), α ~ U[0, 2π): every direction equally likely."""
    ps = _centres("circle", r_dist)
    assert np.hypot(*(ps - 15.0).T) == pytest.approx(np.full(len(ps), 12.0 * r_dist))
    alpha = np.mod(np.arctan2(ps[:, 1] - 15.0, ps[:, 0] - 15.0), 2 * math.pi)
    counts = np.histogram(alpha, bins=8, range=(0.0, 2 * math.pi))[0]
    assert np.all(np.abs(counts / len(ps) - 1 / 8) < 0.025)


@pytest.mark.parametrize("name", ["linear", "bimodal"])
@pytest.mark.parametrize("r_dist", [0.5, 1.0])
def test_edge_spawn_centre_x_is_uniform_on_15_pm_12_r_dist_at_y_27(name, r_dist):
    """§2 linear, bimodal: p0 = (15 + 24·r_dist·(U − 0.5), 27), U ~ U[0, 1)."""
    ps = _centres(name, r_dist)
    assert np.all(ps[:, 1] == 27.0)
    half = 12.0 * r_dist
    assert ps[:, 0].min() >= 15.0 - half and ps[:, 0].max() < 15.0 + half
    assert ps[:, 0].min() < 15.0 - 0.99 * half and ps[:, 0].max() > 15.0 + 0.99 * half
    counts = np.histogram(ps[:, 0], bins=6, range=(15.0 - half, 15.0 + half))[0]
    assert np.all(np.abs(counts / len(ps) - 1 / 6) < 0.03)


def test_spawn_distance_0_puts_every_centre_at_the_training_point():
    """§2: r_dist = 0 spawns circle at C and the edge arenas at (15, 27)."""
    assert np.all(_centres("circle", 0.0, 20) == 15.0)
    assert np.all(_centres("linear", 0.0, 20) == [15.0, 27.0])


# ---------------------------------------------------------------- §2 robots around the centre


def test_spawn_gap_is_0_4_m_and_box_side_3_m_for_20():
    """§2: robots ≥ 0.4 m apart, box side s = 3·max(1, √(N/20)), at most 10 000 draws per robot."""
    assert (MIN_GAP, MAX_TRIES) == (0.4, 10_000)
    assert [spawn_box_side(n) for n in (1, 19, 20)] == [3.0, 3.0, 3.0]
    assert spawn_box_side(21) == pytest.approx(3.0 * math.sqrt(21 / 20)) and spawn_box_side(21) > 3.0
    assert spawn_box_side(45) == pytest.approx(4.5)


def test_robots_fill_the_box_around_the_spawn_centre_evenly():
    """§2: positions uniform in the square of side s centred on p0 (s = 3 m for 20 robots)."""
    centre = np.array([10.0, 12.0])
    rng = generator(4, 2)
    pos = np.concatenate([place_robots(rng, centre, 20) for _ in range(150)]) - centre
    assert np.all(np.abs(pos) <= 1.5)
    assert pos.min() < -1.47 and pos.max() > 1.47
    for axis in (0, 1):
        counts = np.histogram(pos[:, axis], bins=6, range=(-1.5, 1.5))[0]
        assert np.all(np.abs(counts / len(pos) - 1 / 6) < 0.03)


def test_spawn_headings_are_uniform_on_0_2pi_stored_wrapped():
    """§2: headings ~ U[0, 2π), wrapped to [−π, π): every direction equally likely."""
    rng = generator(6, 3)
    heads = np.concatenate([spawn(hs.arena("circle"), 20, 1.0, rng)[1] for _ in range(200)])
    assert heads.min() >= -math.pi and heads.max() < math.pi
    counts = np.histogram(heads, bins=8, range=(-math.pi, math.pi))[0]
    assert np.all(np.abs(counts / len(heads) - 1 / 8) < 0.025)


def test_spawn_draws_the_centre_before_the_robots():
    """§2: first the spawn centre p0, then the robots around it, from the same generator."""
    circle = hs.arena("circle")
    pos, _ = spawn(circle, 1, 1.0, generator(8))
    rng = generator(8)
    p0 = circle.spawn_centre(rng, 1.0)
    assert np.all(np.abs(pos[0] - p0) <= 1.5)
    assert np.array_equal(pos, place_robots(rng, p0, 1))


class _Scripted:
    """A stand-in generator whose `random((k, 2))` hands out candidate offsets in a fixed order."""

    def __init__(self, candidates):
        self.candidates = [np.asarray(c, dtype=np.float64) for c in candidates]
        self.drawn = 0

    def random(self, shape):
        out = np.empty(shape)
        for k in range(shape[0]):
            out[k] = self.candidates[min(self.drawn, len(self.candidates) - 1)]
            self.drawn += 1
        return out


def _script(robot1_draws, then):
    """Robot 0 at the box's corner (one block of draws), then robot 1's candidates, then `then`."""
    block = spawn_module._BLOCK
    return _Scripted([[0.0, 0.0]] * block + robot1_draws + then)


def test_a_candidate_exactly_0_4_m_away_is_accepted():
    """§2: each robot is redrawn until it is ≥ 0.4 m from every robot before it: 0.4 itself is enough."""
    low_corner = np.array([1.5, 1.5])  # box of 3 m around it starts at (0, 0)
    r = 0.4 / 3.0
    assert 3.0 * r == 0.4  # the candidate lands exactly 0.4 m from robot 0
    pos = place_robots(_script([[r, 0.0]], []), low_corner, 2)
    assert pos[1].tolist() == [0.4, 0.0]


def test_the_10_000th_draw_for_a_robot_still_counts():
    """§2: a robot gets 10 000 draws before the whole set starts over; the last of them may succeed."""
    far = [0.9, 0.9]
    pos = place_robots(_script([[0.0, 0.0]] * (MAX_TRIES - 1) + [far], [[0.5, 0.5]]), np.array([1.5, 1.5]), 2)
    assert pos[0].tolist() == [0.0, 0.0]  # no restart: robot 0 is the first one drawn
    assert pos[1].tolist() == pytest.approx([2.7, 2.7])


def test_after_10_000_failed_draws_the_whole_set_starts_over():
    """§2: after 10 000 failed draws for one robot, every robot is placed anew."""
    block = spawn_module._BLOCK
    rng = _script([[0.0, 0.0]] * MAX_TRIES, [[0.9, 0.9]] * block + [[0.1, 0.1]])
    pos = place_robots(rng, np.array([1.5, 1.5]), 2)
    assert pos[0].tolist() == pytest.approx([2.7, 2.7])  # robot 0 drawn again after the restart
    assert pos[1].tolist() == pytest.approx([0.3, 0.3])


# ---------------------------------------------------------------- §3 robot


def test_robot_constants_are_the_papers_thymio():
    """§3, §4: radius 0.055, axle 0.085, wheels ±0.14, u = 0.025 + 0.1v, ω = 0.628w, 10 Hz, 2 substeps,
    range 2.0 m, empty quadrant 2.01 m."""
    p = hs.RobotParams()
    assert (p.radius, p.axle, p.wheel_max, p.speed_offset, p.speed_scale, p.turn_scale) == (
        0.055,
        0.085,
        0.14,
        0.025,
        0.1,
        0.628,
    )
    assert (p.control_dt, p.substeps, p.sense_range, p.empty_distance) == (0.1, 2, 2.0, 2.01)
    assert p.substep_dt == 0.05 and p.contact_distance == 0.11


def test_each_wheel_is_clipped_separately_then_mapped_back():
    """§3: v_l = u − ωb/2, v_r = u + ωb/2, each clipped to [−0.14, 0.14]; u = (v_l + v_r)/2, ω = (v_r − v_l)/b."""
    p = hs.RobotParams()
    out = np.array([[1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0], [0.3, 0.0], [0.0, 0.0]])
    u, om = wheel_commands(out, p)
    for (v, w), ui, oi in zip(out, u, om):
        u0, w0 = 0.025 + 0.1 * v, 0.628 * w
        vl = min(max(u0 - w0 * 0.085 / 2, -0.14), 0.14)
        vr = min(max(u0 + w0 * 0.085 / 2, -0.14), 0.14)
        assert ui == pytest.approx((vl + vr) / 2, abs=1e-15) and oi == pytest.approx((vr - vl) / 0.085, abs=1e-14)
    assert u[3] == pytest.approx(0.055) and om[3] == 0.0  # inside the limits nothing is clipped
    assert u[0] == pytest.approx((0.14 + 0.125 - 0.628 * 0.0425) / 2)  # left wheel at +0.14
    reverse = hs.RobotParams(speed_offset=-0.06)  # the paper's robot never reaches −0.14 m/s
    u, om = wheel_commands(np.array([[-1.0, 1.0], [-1.0, 0.0]]), reverse)
    v_right = -0.16 + 0.628 * 0.0425  # the left wheel, −0.187 m/s, is clipped to −0.14
    assert u.tolist() == pytest.approx([(-0.14 + v_right) / 2, -0.14], abs=1e-15)
    assert om.tolist() == pytest.approx([(v_right + 0.14) / 0.085, 0.0], abs=1e-14)


def test_a_turn_rate_of_exactly_1e_9_is_an_arc_and_below_it_a_line():
    """§3: an exact unicycle arc, straight line only where |ω| < 1e-9."""
    pos, h, u, dt = np.array([[1.0, 2.0]]), np.array([0.3]), np.array([0.1]), 0.05
    for om in (1e-9, -1e-9):
        new, _ = unicycle_step(pos, h, u, np.array([om]), dt)
        nh = 0.3 + om * dt
        assert new[0, 0] == 1.0 + 0.1 / om * (math.sin(nh) - math.sin(0.3))
        assert new[0, 1] == 2.0 + -0.1 / om * (math.cos(nh) - math.cos(0.3))
    new, new_h = unicycle_step(pos, h, u, np.array([9.99e-10]), dt)
    assert new[0].tolist() == [1.0 + 0.1 * math.cos(0.3) * dt, 2.0 + 0.1 * math.sin(0.3) * dt]
    assert new_h[0] == 0.3 + 9.99e-10 * dt


def test_a_pair_exactly_0_11_m_apart_is_not_pushed_and_closer_is():
    """§3: overlapping means centre distance < 0.11 m; the push is half the overlap each."""
    touching = np.array([[1.0, 1.0], [1.0, 1.11]])
    before = touching.copy()
    resolve_collisions(touching, 0.11)
    assert np.array_equal(touching, before)
    close = np.array([[1.0, 1.0], [1.1, 1.0]])
    resolve_collisions(close, 0.11)
    assert close[:, 0].tolist() == pytest.approx([0.995, 1.105]) and close[:, 1].tolist() == [1.0, 1.0]


def test_every_later_robot_is_pushed_by_the_same_first_robot():
    """§3: pairs i < j in index order, one pass: robot 0 meets robots 1, 2 and 3 in turn."""
    pos = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]])
    resolve_collisions(pos, 0.11)
    # (0,1): 0 → (−0.005, 0); (0,2): gap (0.005, 0.1); (0,3): gap (−0.095 − …, …); then (1,2), (1,3), (2,3)
    ref = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]])
    for i in range(4):
        for j in range(i + 1, 4):
            d = np.hypot(*(ref[j] - ref[i]))
            if d < 0.11:
                n = (ref[j] - ref[i]) / d
                ref[i] -= 0.5 * (0.11 - d) * n
                ref[j] += 0.5 * (0.11 - d) * n
    assert pos == pytest.approx(ref, abs=1e-15)
    assert not np.allclose(pos[3], [-0.1, 0.0])  # robot 3 was reached after robots 1 and 2


# ---------------------------------------------------------------- §4 sensing


def test_quadrant_edges_belong_to_the_interval_that_starts_there():
    """§4: front [−π/4, π/4), left [π/4, 3π/4), back [3π/4, π) ∪ [−π, −3π/4), right [−3π/4, −π/4)."""
    q = math.pi / 4
    up = np.nextafter
    bearings = np.array(
        [-q, up(-q, -9), q, up(q, -9), 3 * q, up(3 * q, -9), -math.pi, up(-3 * q, -9), -3 * q, 0.0, up(math.pi, -9)]
    )
    assert quadrant(bearings).tolist() == [0, 3, 1, 0, 2, 1, 2, 2, 3, 0, 2]


def test_a_neighbour_at_exactly_2_m_is_not_seen():
    """§4, §6: P_n and the quadrant readings hold robots strictly closer than 2.0 m."""
    pos = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.9999999]])
    seen = neighbours(pos, 2.0)
    assert seen.tolist() == [[False, False, True], [False, False, False], [True, False, False]]


def test_sensed_inputs_are_scaled_as_the_spec_says():
    """§4: d → d − 1, θ → θ/π, ℓ → ℓ/127.5 − 1, in the order d_F, d_L, d_B, d_R, θ_F, θ_L, θ_B, θ_R, ℓ."""
    assert N_INPUTS == 9
    pos = np.array([[15.0, 15.0], [15.5, 15.0], [15.0, 16.25]])
    heads = np.array([0.0, 1.5, -2.0])
    s = hs.observe(pos, heads, "circle")
    light = hs.arena("circle").light(pos[:1])[0]
    assert s[0].tolist() == pytest.approx(
        [-0.5, 0.25, 1.01, 1.01, 1.5 / math.pi, -2.0 / math.pi, 0.0, 0.0, light / 127.5 - 1.0], abs=1e-15
    )


def test_wrap_is_onto_minus_pi_to_pi_half_open():
    """Units: angles wrapped to [−π, π): π maps to −π, −π stays."""
    assert wrap(math.pi) == -math.pi and wrap(-math.pi) == -math.pi
    assert wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2) and wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap(0.5) == 0.5 and wrap(2 * math.pi + 0.5) == pytest.approx(0.5)


# ---------------------------------------------------------------- §5 controllers


def test_network_has_two_relu_layers_of_9_and_tanh_outputs():
    """§5: y = tanh(W_out · ReLU(W_2 · ReLU(W_1 · s))), 9 hidden units, 2 outputs, no biases."""
    assert (HIDDEN, N_OUTPUTS) == (9, 2)
    rng = generator(3)
    res = hs.draw_reservoirs(rng, 1)
    w_out = rng.uniform(-1, 1, (1, 2, 9))
    s = rng.uniform(-1, 1, (5, 9))
    s[0] = 0.0
    y = res.forward(w_out.reshape(1, 18), s, np.zeros(5, dtype=np.int64))
    for n in range(5):
        h1 = np.maximum(0.0, res.fixed["w1"][0] @ s[n])
        h2 = np.maximum(0.0, res.fixed["w2"][0] @ h1)
        assert y[n] == pytest.approx(np.tanh(w_out[0] @ h2), abs=1e-15)
    assert y[0].tolist() == [0.0, 0.0]  # no biases


def test_reservoir_weights_fill_minus_1_1_evenly():
    """§5: every reservoir weight from U[−1, 1]."""
    res = hs.draw_reservoirs(generator(9), 40)
    w = np.concatenate([res.fixed["w1"].ravel(), res.fixed["w2"].ravel()])
    assert w.min() >= -1.0 and w.max() <= 1.0 and w.min() < -0.99 and w.max() > 0.99
    counts = np.histogram(w, bins=4, range=(-1.0, 1.0))[0]
    assert np.all(np.abs(counts / w.size - 0.25) < 0.02)


def test_groups_are_consecutive_index_blocks_and_may_be_empty():
    """§5: robots 0 … n_1−1 are group 0, the next n_2 group 1, …; a count may be 0."""
    assert hs.Task(n_robots=5, counts=(2, 0, 3)).groups.tolist() == [0, 0, 2, 2, 2]


# ---------------------------------------------------------------- §6 metrics


def test_fitness_normalises_light_by_255():
    """§6: f = (1/T) Σ l_t / 255."""
    assert G_MAX == 255.0


def test_order_counts_neighbours_strictly_within_2_m():
    """§6: φ_n = |e^{jh_n} + Σ e^{jh_p}| / (|P_n| + 1), P_n the robots < 2.0 m away; 0 when P_n is empty."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [10.0, 0.0]])
    heads = np.array([0.0, math.pi / 2, math.pi, 1.0])
    phi = order_per_robot(heads, neighbours(pos, 2.0))
    assert phi[0] == pytest.approx(abs(1 + 1j) / 2)
    assert phi[1] == pytest.approx(abs(1j + 1) / 2)  # robot 2 is exactly 2.0 m away: not a neighbour
    assert phi[2] == 0.0 and phi[3] == 0.0


def test_group_means_skip_nothing_and_give_nan_for_an_empty_group():
    """§6: per-group values are the mean over the group's members; NaN for an empty group."""
    m = group_means(np.array([1.0, 3.0, 10.0]), np.array([0, 0, 2]), 3)
    assert m[0] == 2.0 and np.isnan(m[1]) and m[2] == 10.0


def test_metrics_are_sampled_after_each_move_not_at_the_spawn():
    """§6: l_t on the state after the move, t = 1 … T; with W_out = 0 a robot drives straight at 0.025 m/s."""
    task = hs.Task(arena="linear", n_robots=1, counts=(1,), duration=1.0)
    res = hs.draw_reservoirs(generator(1), 1)
    from hetswarm.model.reference import run_episode

    x0 = 10.0101
    out = run_episode(task, res, np.zeros(18), np.array([[x0, 5.0]]), np.array([0.0]), trace_every=1)
    xs = x0 + 0.0025 * np.arange(1, 11)
    light = hs.arena("linear").light(np.column_stack([xs, np.full(10, 5.0)]))
    assert out["light_t"] == pytest.approx(light, abs=1e-12)
    assert out["fitness"] == pytest.approx(light.mean() / 255.0, abs=1e-15)
    assert out["frames"][-1][0][0].tolist() == pytest.approx([x0 + 0.025, 5.0], abs=1e-13)


# ---------------------------------------------------------------- §8.3, §8.4 regulator


def test_light_exactly_on_a_threshold_falls_in_the_lower_band():
    """§8.3: band b is thresholds[b] < ℓ ≤ thresholds[b−1]: ℓ = 229 is band 1, ℓ = 76 band 2."""
    reg = hs.regulator_preset("paper")
    light = [255.0, np.nextafter(229.0, 300), 229.0, 150.0, np.nextafter(76.0, 300), 76.0, 0.0]
    assert reg.band(light).tolist() == [0, 0, 1, 1, 1, 2, 2]


def test_papers_regulator_is_1_above_229_0_75_down_to_76_0_5_below():
    """§8.3: P_green = 1.0 if ℓ > 229; 0.75 if 76 < ℓ ≤ 229; 0.5 if ℓ ≤ 76; period 5 s."""
    reg = hs.regulator_preset("paper")
    assert (reg.thresholds, reg.p_green, reg.period) == ((229.0, 76.0), (1.0, 0.75, 0.5), 5.0)
    assert reg.probability([229.5, 229.0, 77.0, 76.0, 0.0]).tolist() == [1.0, 0.75, 0.75, 0.5, 0.5]


def test_regulator_period_is_a_whole_number_of_control_periods():
    """§8.4: the default 5 s period is 50 control periods of 0.1 s."""
    assert hs.Regulator((100.0,), (1.0, 0.0)).period_steps(0.1) == 50
    assert hs.Regulator((100.0,), (1.0, 0.0), period=0.1).period_steps(0.1) == 1


# ---------------------------------------------------------------- §2 user fields, §3 robot and §5 network values


def test_a_user_field_may_hold_exactly_0_and_255_but_nothing_outside():
    """§2: a user field's values must lie in [0, 255], both ends included."""
    a = hs.arena_from_array(np.array([[0.0, 255.0]]), 2.0)
    assert a.grid.tolist() == [[0.0, 255.0]] and a.cell == 1.0 and a.side == 2.0
    for bad in (-1e-9, 255.000001):
        with pytest.raises(hs.UserError, match="255"):
            hs.arena_from_array(np.array([[bad, 100.0]]), 2.0)
    for side in (0.0, -1.0, float("nan")):
        with pytest.raises(hs.UserError, match="side"):
            hs.arena_from_array(np.ones((2, 2)), side)


def test_a_user_field_needs_at_least_one_cell_and_any_positive_side():
    """§2: a 2-D array of ≥ 1 × 1 values, a side of any positive length (0.5 m is fine)."""
    assert hs.arena_from_array(np.ones((1, 1)), 0.5).cell == 0.5
    for empty in (np.zeros((0, 3)), np.zeros((3, 0))):
        with pytest.raises(hs.UserError, match="2-D"):
            hs.arena_from_array(empty, 1.0)


def test_a_name_with_a_colon_but_no_side_is_an_unknown_arena():
    """§2: 'PATH:SIDE' names a field file only when SIDE is a number; anything else lists the valid names."""
    for name in ("field.npy:wide", ":12", "circle:"):
        with pytest.raises(hs.UserError, match="valid: circle"):
            hs.arena(name)


def test_an_arena_prints_as_its_name_and_cell():
    """An arena's repr stays one short line: the 562 500 grid values and the spawn function are left out."""
    assert repr(hs.arena("circle")) == "Arena(name='circle', cell=0.04)"


def test_a_user_field_spans_its_side_along_x():
    """§2: the side length in metres covers the columns (x); rows follow with the same cell size."""
    a = hs.arena_from_array(np.ones((3, 6)), 12.0)
    assert (a.cell, a.side) == (2.0, 12.0)
    assert a.light([[11.9, 5.9], [11.9, 6.1], [12.1, 1.0]]).tolist() == [1.0, 0.0, 0.0]
    assert hs.arena("circle").side == pytest.approx(30.0)


def test_a_user_field_spawns_at_0_4_side_r_dist_around_its_source():
    """§2 (user fields): like `circle`, p0 = source + 0.4·L·r_dist·(cos α, sin α), α ~ U[0, 2π)."""
    grid = np.zeros((10, 20))
    grid[7, 4] = 200.0
    a = hs.arena_from_array(grid, 40.0)
    assert a.source.tolist() == [9.0, 15.0]
    rng = generator(2)
    ps = np.array([a.spawn_centre(rng, 0.5) for _ in range(2000)])
    assert np.hypot(*(ps - a.source).T) == pytest.approx(np.full(2000, 0.4 * 40.0 * 0.5))
    alpha = np.mod(np.arctan2(*(ps - a.source).T[::-1]), 2 * math.pi)
    counts = np.histogram(alpha, bins=4, range=(0.0, 2 * math.pi))[0]
    assert np.all(np.abs(counts / 2000 - 0.25) < 0.04)


def test_built_in_arenas_are_built_once():
    """§2: a built-in arena is computed once per process and shared (read-only)."""
    a = hs.arena("bimodal")
    assert hs.arena("bimodal") is a and hs.arena(a) is a and not a.grid.flags.writeable


def test_arenas_are_frozen_read_only_and_compare_by_identity():
    """§2: an arena never changes once made; tasks holding one compare and hash (a grid has no truth value)."""
    import dataclasses

    user = hs.arena_from_array(np.ones((3, 3)), 3.0)
    assert not user.grid.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        user.cell = 2.0
    twin = hs.arena_from_array(np.ones((3, 3)), 3.0)
    assert user == user and user != twin and len({user, twin}) == 2
    assert hs.Task(arena=user) == hs.Task(arena=user) and hash(hs.Task(arena=user)) == hash(hs.Task(arena=user))


def test_a_field_file_holding_pickled_objects_is_refused(tmp_path):
    """No pickle: a .npy of Python objects is not loaded, even if the objects are numbers."""
    np.save(tmp_path / "objects.npy", np.array([[1.0, 2.0]], dtype=object), allow_pickle=True)
    with pytest.raises(hs.UserError, match="cannot read"):
        hs.arena_from_file(tmp_path / "objects.npy", 2.0)


@pytest.mark.parametrize(
    "name, value",
    [
        ("radius", 0.0),
        ("axle", -0.1),
        ("wheel_max", 0.0),
        ("control_dt", 0.0),
        ("sense_range", 0.0),
        ("substeps", 0),
        ("substeps", 1.5),
        ("speed_scale", float("inf")),
        ("turn_scale", float("nan")),
    ],
)
def test_robot_parameters_must_be_finite_positive_where_physical(name, value):
    """§3: sizes, speeds limits, periods and ranges are > 0; substeps a positive integer; all finite."""
    with pytest.raises(hs.UserError, match=name):
        hs.RobotParams(**{name: value})


def test_smallest_valid_robot_parameters_are_accepted():
    """§3: one substep, zero offsets and scales are valid robots."""
    p = hs.RobotParams(substeps=1, speed_offset=0.0, speed_scale=0.0, turn_scale=0.0, empty_distance=0.0)
    assert p.substep_dt == p.control_dt


def test_reservoirs_need_at_least_one_group_and_one_hidden_unit():
    """§5: K ≥ 1 networks of H ≥ 1 hidden units; the genome has 2·H weights per group (18 for H = 9)."""
    for k, h in ((0, 9), (1, 0)):
        with pytest.raises(hs.UserError):
            hs.draw_reservoirs(generator(1), k, h)
    small = hs.draw_reservoirs(generator(1), 1, 1)
    assert (small.n_groups, small.hidden, small.genome_length) == (1, 1, 2)
    assert hs.draw_reservoirs(generator(1), 3).genome_length == 54


@pytest.mark.parametrize(
    "w1, w2, word",
    [
        (np.zeros((1, 9, 8)), np.zeros((1, 9, 9)), "w1"),
        (np.zeros((9, 9)), np.zeros((1, 9, 9)), "w1"),
        (np.zeros((1, 9, 9)), np.zeros((1, 9, 8)), "w2"),
        (np.zeros((1, 9, 9)), np.zeros((2, 9, 9)), "w2"),
        (np.full((1, 9, 9), np.nan), np.zeros((1, 9, 9)), "w1"),
        (np.zeros((1, 9, 9)), np.full((1, 9, 9), np.inf), "w2"),
    ],
)
def test_reservoirs_of_the_wrong_shape_or_not_finite_are_refused(w1, w2, word):
    """§5: w1 (K, H, 9), w2 (K, H, H), finite."""
    with pytest.raises(hs.UserError, match=word):
        hs.Reservoirs(w1, w2)


def test_genome_of_a_run_must_be_one_row_of_18k_finite_numbers():
    """§5: x ∈ ℝ^{18K}, nothing else."""
    res = hs.draw_reservoirs(generator(1), 2)
    w_out = res.weights(np.arange(36.0)).reshape(2, 2, 9)  # (K, 2H) genes viewed as W_out (K, 2, H)
    assert res.weights(np.arange(36.0)).shape == (2, 18)
    assert w_out[1, 0, 0] == 18.0 and w_out[0, 1, 0] == 9.0
    for bad in (np.zeros((2, 18)), np.zeros(37)):
        with pytest.raises(hs.UserError, match="36"):
            res.weights(bad)


# ---------------------------------------------------------------- §6 the episode, §8.3–§8.4 regulator values


def test_600_s_is_6000_control_periods_and_durations_must_be_whole_periods():
    """§6: duration 600 s = 6000 control periods of 0.1 s; a duration between periods is refused."""
    assert hs.Task().n_steps == 6000 and hs.Task(duration=0.1).n_steps == 1
    assert hs.Task(duration=0.3).n_steps == 3  # 0.3 / 0.1 is 2.9999999999999996 in floats
    for bad in (0.0, -1.0, 0.05, 0.15, float("inf")):
        with pytest.raises(hs.UserError, match="duration"):
            hs.Task(duration=bad)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(n_robots=0, counts=(0,)), "positive"),
        (dict(n_robots=2.5, counts=(2,)), "positive"),
        (dict(n_robots=2, counts=()), "at least one"),
        (dict(n_robots=2, counts=(3, -1)), "≥ 0"),
        (dict(n_robots=2, counts=(1, 2)), "sum"),
        (dict(r_dist=float("nan")), "r_dist"),
    ],
)
def test_a_task_needs_a_positive_swarm_split_into_non_negative_groups(kwargs, word):
    """§5, §6: N ≥ 1 robots, K ≥ 1 groups whose counts (each ≥ 0) add up to N; r_dist ≥ 0."""
    with pytest.raises(hs.UserError, match=word):
        hs.Task(**kwargs)


def test_a_task_names_its_arena_and_lists_each_robots_group():
    """§5: group k holds robots n_1 + … + n_{k−1} onward; the task knows its arena by name or by object."""
    user = hs.arena_from_array(np.ones((2, 2)), 30.0, name="mine")
    t = hs.Task(arena=user, n_robots=3, counts=(0, 3))
    assert t.arena_name == "mine" and t.field is user and t.n_groups == 2 and t.groups.tolist() == [1, 1, 1]
    assert hs.Task(arena="linear").field is hs.arena("linear") and hs.Task(arena="linear").arena_name == "linear"


def test_the_papers_task_is_20_robots_10_10_at_r_dist_1():
    """§5, §6: N = 20, counts 10:10, r_dist 1.0, 600 s in `circle`; r_dist 0 is valid, below it not."""
    t = hs.Task()
    assert (t.arena_name, t.n_robots, t.counts, t.r_dist, t.duration, t.n_groups) == (
        "circle",
        20,
        (10, 10),
        1.0,
        600.0,
        2,
    )
    assert hs.Task(r_dist=0.0).r_dist == 0.0
    with pytest.raises(hs.UserError, match="r_dist"):
        hs.Task(r_dist=-1e-12)


def test_counts_are_split_evenly_larger_groups_first():
    """§5: 20 robots → 10:10; 7 robots in 3 groups → 3:2:2; '15,5' parses to (15, 5)."""
    from hetswarm.model.task import even_counts, parse_counts

    assert even_counts(20) == (10, 10) and even_counts(7, 3) == (3, 2, 2) and even_counts(5, 1) == (5,)
    assert even_counts(21, 2) == (11, 10)
    assert parse_counts("15,5") == (15, 5) and parse_counts("20") == (20,)
    with pytest.raises(hs.UserError):
        parse_counts("10;10")


def test_regulator_thresholds_must_decrease_strictly_and_p_green_lie_in_0_1():
    """§8.3: thresholds cut the light range in decreasing order, one more P_green than thresholds, each in [0, 1]."""
    assert hs.Regulator((200.0, 100.0), (0.0, 1.0, 0.5)).p_green == (0.0, 1.0, 0.5)
    assert hs.Regulator((), (0.3,)).probability([0.0, 255.0]).tolist() == [0.3, 0.3]
    for thresholds, p_green in (
        ((100.0, 100.0), (1.0, 0.5, 0.0)),
        ((100.0, 200.0), (1.0, 0.5, 0.0)),
        ((100.0,), (1.0, 0.5, 0.0)),
        ((100.0,), (1.0,)),
        ((100.0,), (1.0, 1.0000001)),
        ((100.0,), (-1e-9, 0.5)),
        ((float("nan"),), (1.0, 0.5)),
    ):
        with pytest.raises(hs.UserError):
            hs.Regulator(thresholds, p_green)


def test_regulator_period_must_be_positive_and_a_whole_number_of_control_periods():
    """§8.4: the period is > 0 s and a multiple of the 0.1 s control period; `with_period` keeps the bands."""
    for bad in (0.0, -5.0, float("inf")):
        with pytest.raises(hs.UserError, match="period"):
            hs.Regulator((100.0,), (1.0, 0.0), period=bad)
    for bad in (0.05, 0.25):
        with pytest.raises(hs.UserError, match="multiple"):
            hs.Regulator((100.0,), (1.0, 0.0), period=bad).period_steps(0.1)
    assert hs.Regulator((100.0,), (1.0, 0.0), period=0.3).period_steps(0.1) == 3
    reg = hs.regulator_preset("paper").with_period(30.0)
    assert (reg.thresholds, reg.p_green, reg.period) == ((229.0, 76.0), (1.0, 0.75, 0.5), 30.0)
    with pytest.raises(hs.UserError, match="paper"):
        hs.regulator_preset("nope")


# ---------------------------------------------------------------- value objects


def test_reservoirs_and_regulators_are_frozen_and_reservoirs_compare_by_identity():
    """§5, §8.4: a run's reservoirs and a regulator never change once made; reservoirs hash by identity."""
    import dataclasses

    res = hs.draw_reservoirs(generator(1), 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.fixed = {"w1": res.fixed["w2"], "w2": res.fixed["w2"]}
    twin = hs.Reservoirs(res.fixed["w1"].copy(), res.fixed["w2"].copy())
    assert res == res and res != twin and len({res, twin}) == 2
    reg = hs.regulator_preset("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        reg.period = 1.0
    assert reg == hs.Regulator((229.0, 76.0), (1.0, 0.75, 0.5), 5.0) and hash(reg) == hash(hs.regulator_preset("paper"))


def test_regulator_bands_apply_to_lights_of_any_shape():
    """§8.3: the band of each light value, for a scalar, a swarm (N,) or a batch (E, N)."""
    reg = hs.regulator_preset("paper")
    assert reg.band(229.0) == 1 and reg.band(229.0).shape == ()
    assert reg.band(np.array([[255.0, 100.0, 76.0], [0.0, 229.0, 229.5]])).tolist() == [[0, 1, 2], [2, 1, 0]]
    assert reg.probability(np.array([[255.0], [76.0]])).tolist() == [[1.0], [0.5]]


def test_a_period_far_below_one_control_period_is_refused():
    """§8.4: a period that rounds to 0 control periods is no period, even when it is 'a multiple' within 1e-9."""
    with pytest.raises(hs.UserError, match="multiple"):
        hs.Regulator((100.0,), (1.0, 0.0), period=1e-12).period_steps(0.1)


def test_an_episode_without_trace_returns_the_metrics_only():
    """§6: the trace is returned only when asked for (and no statistic under the paper's fitness, docs/tasks.md)."""
    from hetswarm.model.reference import run_episode

    task = hs.Task(n_robots=2, counts=(1, 1), duration=0.2)
    res = hs.draw_reservoirs(generator(1), 2)
    out = run_episode(task, res, np.zeros(36), np.array([[5.0, 5.0], [9.0, 9.0]]), np.zeros(2))
    assert sorted(out) == ["fitness", "group_fitness", "group_light", "group_order", "light", "order", "statistics"]
    assert out["statistics"] == {}


def test_a_robot_going_straight_raises_no_floating_point_warning():
    """§3: below |ω| = 1e-9 the line is used and the arc's u/ω never divides by zero (no RuntimeWarning)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new, _ = unicycle_step(
            np.array([[1.0, 2.0], [0.0, 0.0]]), np.array([0.0, 1.0]), np.array([0.1, 0.1]), np.array([0.0, 0.5]), 0.05
        )
    assert new[0].tolist() == [1.005, 2.0]
