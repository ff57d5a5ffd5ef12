"""Robot: wheel mapping, exact arcs, collisions (SPEC §3)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hetswarm as hs
from hetswarm.model.robot import resolve_collisions, unicycle_step, wheel_commands

P = hs.RobotParams()


def test_wheel_mapping_without_clipping():
    """§3: u = 0.025 + 0.1·v, ω = 0.628·w while both wheels stay under 0.14 m/s."""
    u, om = wheel_commands(np.array([[0.5, 0.2], [-1.0, 0.0]]), P)
    assert u == pytest.approx([0.075, -0.075])
    assert om == pytest.approx([0.1256, 0.0])


def test_wheel_speeds_are_clipped_to_0_14():
    """§3: v_l, v_r clipped to ±0.14, then u = mean, ω = difference / b."""
    u, om = wheel_commands(np.array([[1.0, 1.0]]), P)
    v_l = 0.125 - 0.628 * 0.085 / 2
    v_r = min(0.125 + 0.628 * 0.085 / 2, 0.14)
    assert u[0] == pytest.approx((v_l + v_r) / 2)
    assert om[0] == pytest.approx((v_r - v_l) / 0.085)


@given(v=st.floats(-1, 1), w=st.floats(-1, 1))
def test_wheels_never_exceed_their_limit(v, w):
    """§3: whatever the outputs, each wheel stays within ±0.14 m/s."""
    u, om = wheel_commands(np.array([[v, w]]), P)
    assert abs(u[0] - om[0] * P.axle / 2) <= 0.14 + 1e-12
    assert abs(u[0] + om[0] * P.axle / 2) <= 0.14 + 1e-12


def test_unicycle_substep_is_the_closed_form_arc():
    """§3: an exact arc of radius u/ω about the turning centre."""
    pos, h, u, om, dt = np.array([[1.0, 2.0]]), np.array([0.3]), np.array([0.1]), np.array([0.5]), 0.05
    new_pos, new_h = unicycle_step(pos, h, u, om, dt)
    r = u[0] / om[0]
    centre = pos[0] + r * np.array([-math.sin(0.3), math.cos(0.3)])
    expected = centre + r * np.array([math.sin(0.3 + om[0] * dt), -math.cos(0.3 + om[0] * dt)])
    assert new_pos[0] == pytest.approx(expected, abs=1e-15)
    assert new_h[0] == pytest.approx(0.3 + 0.025)


def test_straight_line_below_1e_9_turn_rate():
    """§3: |ω| < 1e-9 moves in a straight line."""
    new_pos, new_h = unicycle_step(
        np.array([[0.0, 0.0]]), np.array([math.pi / 2]), np.array([0.1]), np.array([1e-10]), 0.05
    )
    assert new_pos[0] == pytest.approx([0.0, 0.005], abs=1e-15)


def test_two_overlapping_robots_end_at_0_11_m():
    """§3: an overlapping pair is pushed apart along the line of centres, half each."""
    pos = np.array([[1.0, 1.0], [1.06, 1.08]])
    resolve_collisions(pos, P.contact_distance)
    assert np.hypot(*(pos[1] - pos[0])) == pytest.approx(0.11)
    assert (pos[0] + pos[1]) / 2 == pytest.approx([1.03, 1.04])


def test_coincident_robots_separate_along_x():
    """§3: coincident centres are separated along +x."""
    pos = np.array([[2.0, 2.0], [2.0, 2.0]])
    resolve_collisions(pos, P.contact_distance)
    assert pos == pytest.approx(np.array([[1.945, 2.0], [2.055, 2.0]]))


def test_collision_pass_is_one_pass_in_index_order():
    """§3: pairs i < j visited in order, one pass: a push can leave a later overlap unresolved."""
    pos = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    resolve_collisions(pos, 0.11)
    # (0,1) pushes 1 to 0.105; (0,2) no overlap; (1,2): 0.095 apart → both move 0.0075
    assert pos[:, 0] == pytest.approx([-0.005, 0.0975, 0.2075])


def test_bad_robot_parameters_are_user_errors():
    with pytest.raises(hs.UserError, match="axle"):
        hs.RobotParams(axle=0.0)
    with pytest.raises(hs.UserError, match="substeps"):
        hs.RobotParams(substeps=0)


def test_an_integer_beyond_any_float_is_one_user_error():
    """Bad input: `substeps = 10**400` in [robot] is refused by name (it overflowed math.isfinite)."""
    from hetswarm.errors import UserError

    with pytest.raises(UserError, match=r"substeps must be finite and within its limits, got 1000.*\(401 digits\)"):
        hs.RobotParams(substeps=10**400)
