"""What both kernels compute alike, one episode at a time: the robot vector's layout, §3's wrap, §1's
light lookup, §4's quadrant, §8.4's expressed network and §6's per-period means (`hetswarm.sim.kernel`, the scalar kernel; `hetswarm.sim.lanes`, the
laned one, which calls these for the parts that stay one lane at a time)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the robot vector (`kernel.robot_vector`): the constants of §3–§4, one float each
RADIUS, AXLE, WHEEL_MAX, SPEED_OFFSET, SPEED_SCALE, TURN_SCALE, CONTROL_DT, SUBSTEPS, RANGE, EMPTY = range(10)


@njit(cache=True, inline="always")
def _wrap(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@njit(cache=True, inline="always")
def _light(grid, cell, ceil, x, y):
    if ceil:  # the released code's lookup: ceil, and an index outside the grid is 0 (fidelity)
        c = np.ceil(x / cell)  # a float: far outside it stays comparable, never an overflowing int
        r = np.ceil(y / cell)
        if not (c >= 0.0 and c < grid.shape[1]):
            c = 0.0
        if not (r >= 0.0 and r < grid.shape[0]):
            r = 0.0
        return grid[int(r), int(c)]
    c = math.floor(x / cell)  # §1: floor; 0 outside the arena
    r = math.floor(y / cell)
    if c < 0 or r < 0 or c >= grid.shape[1] or r >= grid.shape[0]:
        return 0.0
    return grid[int(r), int(c)]


@njit(cache=True)
def _slack(p):
    """How far beyond contact the collision lists reach (the grid's, `kernel._collide_listed`, and
    the lanes', `lanes_motion.collide_listed_lanes`): the contact distance, or four control periods
    at full speed for fast robots, so that the lists nearly always hold a whole period (they hold
    while no robot has moved a quarter of it; the paper's robot: 0.11 m, and 0.014 m a period at
    full speed)."""
    return max(2.0 * p[RADIUS], 4.0 * p[WHEEL_MAX] * p[CONTROL_DT])


@njit(cache=True)
def _reach(p):
    return 2.0 * p[RADIUS] + _slack(p)


@njit(cache=True, inline="always")
def _quadrant(fx, fy):
    """§4 quadrant of a neighbour at (fx, fy) in my frame (x ahead, y to my left), without atan2.

    Same cut as the bearing β = atan2(fy, fx): front [−π/4, π/4) = 0, left [π/4, 3π/4) = 1,
    back = 2, right [−3π/4, −π/4) = 3. `below` is the side of the line y = x that holds front
    and right, `above` the side of y = −x that holds front and left; each ray of a diagonal
    goes to the quadrant whose interval starts there. Branch-free: the bearings are random.
    """
    below = (fy < fx) | ((fy == fx) & (fx < 0.0))
    above = (fy > -fx) | ((fy == -fx) & (fx > 0.0))
    return np.int64(below) * (3 - 3 * np.int64(above)) + (1 - np.int64(below)) * (2 - np.int64(above))


@njit(cache=True, inline="always")
def express(sw, e, row, light, network):
    """§8.4: each robot expresses group 0's network with P_green of its light band (draws row `row`)."""
    for i in range(network.shape[0]):
        band = 0
        for b in range(sw.thresholds.shape[0]):
            if light[i] <= sw.thresholds[b]:
                band += 1
        network[i] = 0 if sw.draws[e, row, i] < sw.p_green[band] else 1


@njit(cache=True, inline="always")
def period_metrics(e, t, light, phi, network, g_light, g_phi, g_count, st, tr):
    """§6 of one control period of episode e, after the move: returns (l_t, Φ_t) of the swarm, adds
    each group's means into st.g_acc / st.g_steps, and writes the trace's per-period rows."""
    n = light.shape[0]
    k = g_light.shape[0]
    s_light = 0.0
    s_phi = 0.0
    for g in range(k):
        g_light[g] = 0.0
        g_phi[g] = 0.0
        g_count[g] = 0
    for i in range(n):
        s_light += light[i]
        s_phi += phi[i]
        g = network[i]
        g_light[g] += light[i]
        g_phi[g] += phi[i]
        g_count[g] += 1
    l_t = s_light / n
    phi_t = s_phi / n
    for g in range(k):
        if g_count[g] > 0:
            st.g_acc[e, g, 0] += g_light[g] / g_count[g]
            st.g_acc[e, g, 1] += g_phi[g] / g_count[g]
            st.g_steps[e, g] += 1
    if tr.every > 0:
        tr.lt[e, t, 0] = l_t
        tr.phi[e, t, 0] = phi_t
        for g in range(k):
            tr.lt[e, t, 1 + g] = g_light[g] / g_count[g] if g_count[g] > 0 else np.nan
            tr.phi[e, t, 1 + g] = g_phi[g] / g_count[g] if g_count[g] > 0 else np.nan
    return l_t, phi_t
