"""Sensors: quadrants, nearest neighbours, ranges, light and scaling (SPEC §4).

Each rule is checked on the NumPy reference (`observe`) and on the numba kernel's sensing.
"""

import math

import numpy as np
import pytest

import hetswarm as hs
from hetswarm.sim.kernel import sense as kernel_sense

CIRCLE = hs.arena("circle")
PARAMS = hs.RobotParams()


def both(positions, headings):
    """Inputs from the reference and from the kernel; they must be equal."""
    ref = hs.observe(positions, headings, CIRCLE)
    ker = kernel_sense(np.asarray(positions, float), np.asarray(headings, float), CIRCLE, PARAMS)[0]
    assert np.allclose(ref, ker, atol=1e-15, rtol=0)
    return ref


def distances(inputs):
    return inputs[:, :4] + 1.0


@pytest.mark.parametrize(
    "offset, quadrant",
    [
        ((1.0, 1.0), 1),
        ((1.0, -1.0), 0),
        ((-1.0, 1.0), 2),
        ((-1.0, -1.0), 3),
        ((1.0, 0.0), 0),
        ((0.0, 1.0), 1),
        ((-1.0, 0.0), 2),
        ((0.0, -1.0), 3),
    ],
)
def test_quadrant_boundaries_at_exactly_pi_4_and_3pi_4(offset, quadrant):
    """§4: front [−π/4, π/4), left [π/4, 3π/4), back [3π/4, π) ∪ [−π, −3π/4), right [−3π/4, −π/4)."""
    pos = np.array([[10.0, 10.0], [10.0 + offset[0], 10.0 + offset[1]]])
    inputs = both(pos, np.array([0.0, 0.0]))
    expected = np.full(4, 2.01)
    expected[quadrant] = math.hypot(*offset)
    assert distances(inputs)[0] == pytest.approx(expected)


def test_quadrants_turn_with_the_heading():
    """§4: bearings are relative to my heading: a robot ahead of me is in front whatever my heading."""
    for h in np.linspace(-3, 3, 13):
        pos = np.array([[10.0, 10.0], [10.0 + 1.5 * math.cos(h), 10.0 + 1.5 * math.sin(h)]])
        inputs = both(pos, np.array([h, 0.0]))
        assert distances(inputs)[0, 0] == pytest.approx(1.5)
        assert np.allclose(distances(inputs)[0, 1:], 2.01)


def test_nearest_per_quadrant_wins_and_ties_go_to_the_lower_index():
    """§4: the nearest robot of each quadrant is read; equal distances → lower index."""
    pos = np.array([[10.0, 10.0], [11.5, 10.0], [10.7, 10.1], [10.75, 11.0], [10.0, 11.25]])
    heads = np.array([0.0, 0.3, -0.4, 1.0, 2.0])
    inputs = both(pos, heads)
    assert distances(inputs)[0, 0] == pytest.approx(math.hypot(0.7, 0.1))  # robot 2, not robot 1
    assert inputs[0, 4] == pytest.approx(-0.4 / math.pi)
    # robots 3 and 4 both left, both exactly 1.25 m away: robot 3 (lower index) gives θ
    assert inputs[0, 5] == pytest.approx(1.0 / math.pi)


def test_empty_quadrant_reads_2_01_and_0():
    """§4: an empty quadrant gives d = 2.01 (scaled 1.01) and θ = 0."""
    inputs = both(np.array([[5.0, 5.0]]), np.array([0.7]))
    assert inputs[0, :4].tolist() == pytest.approx([1.01] * 4)
    assert inputs[0, 4:8].tolist() == [0.0] * 4


def test_the_2_m_range_is_strict():
    """§4: a neighbour at exactly 2.0 m is not seen; just inside it is."""
    inputs = both(np.array([[5.0, 5.0], [7.0, 5.0], [5.0, 6.999999]]), np.zeros(3))
    assert distances(inputs)[0, 0] == pytest.approx(2.01)  # exactly 2.0 ahead: unseen
    assert distances(inputs)[0, 1] == pytest.approx(1.999999)


def test_relative_heading_is_the_neighbours_orientation_wrapped():
    """§4: θ = wrap(h_j − h_i) ∈ [−π, π), scaled by 1/π."""
    pos = np.array([[5.0, 5.0], [6.0, 5.0]])
    inputs = both(pos, np.array([3.0, -3.0]))  # h_j − h_i = −6 → wraps to 2π − 6
    # robot 0 (heading 3.0) sees robot 1 behind it; robot 1 (heading −3.0) sees robot 0 ahead
    assert inputs[0, 6] == pytest.approx((2 * math.pi - 6.0) / math.pi)
    assert inputs[1, 4] == pytest.approx((6.0 - 2 * math.pi) / math.pi)


def test_light_input_is_scaled_to_minus_1_1():
    """§4: ℓ → ℓ/127.5 − 1, with ℓ the light of the robot's cell (0 outside: −1)."""
    pos = np.array([[15.0, 15.0], [-3.0, 15.0]])
    inputs = both(pos, np.zeros(2))
    assert inputs[0, 8] == pytest.approx(CIRCLE.light(pos[:1])[0] / 127.5 - 1)
    assert inputs[1, 8] == -1.0


def test_input_order_and_distance_scaling():
    """§4: s = [d_F, d_L, d_B, d_R, θ_F, θ_L, θ_B, θ_R, ℓ], d → d − 1."""
    pos = np.array([[10.0, 10.0], [10.5, 10.0], [10.0, 11.0], [8.5, 10.0], [10.0, 8.25]])
    heads = np.array([0.0, 0.5, 1.0, -1.5, 2.5])
    inputs = both(pos, heads)
    assert inputs[0, :4] == pytest.approx([-0.5, 0.0, 0.5, 0.75])
    assert inputs[0, 4:8] == pytest.approx(np.array([0.5, 1.0, -1.5, 2.5]) / math.pi)


def test_coincident_neighbour_is_seen_at_bearing_minus_heading():
    """§4: atan2(0, 0) = 0, so a coincident robot is at β = wrap(−h); kernel and reference agree."""
    for h in (0.0, 1.0, 2.5, -2.0, -0.5):
        both(np.array([[3.0, 3.0], [3.0, 3.0]]), np.array([h, -h]))
