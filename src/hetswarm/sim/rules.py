"""What both kernels compute alike, one robot at a time: the robot vector's layout, §3's wrap, §1's
light lookup and §4's quadrant (`hetswarm.sim.kernel`, the scalar kernel; `hetswarm.sim.lanes`, the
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
