"""What each robot senses: range-and-bearing quadrants and local light (SPEC §4)."""

from __future__ import annotations

import math

import numpy as np

from hetswarm.model.arenas import Arena, wrap
from hetswarm.model.arenas import arena as get_arena
from hetswarm.model.robot import RobotParams

N_INPUTS = 9  # §4: d_F, d_L, d_B, d_R, θ_F, θ_L, θ_B, θ_R, ℓ
FRONT, LEFT, BACK, RIGHT = 0, 1, 2, 3


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """(N, N) centre distances; entry [i, j] = ‖p_j − p_i‖."""
    dx = positions[None, :, 0] - positions[:, None, 0]
    dy = positions[None, :, 1] - positions[:, None, 1]
    return np.sqrt(dx * dx + dy * dy)


def neighbours(positions: np.ndarray, sense_range: float) -> np.ndarray:
    """(N, N) bool: j is within range of i (strictly), never i itself (§4, §6)."""
    seen = pair_distances(positions) < sense_range
    np.fill_diagonal(seen, False)
    return seen


def quadrant(bearing: np.ndarray) -> np.ndarray:
    """Quadrant index of a bearing in [-π, π): front [−π/4, π/4), left [π/4, 3π/4),
    back [3π/4, π) ∪ [−π, −3π/4), right [−3π/4, −π/4) (§4)."""
    q = np.full(np.shape(bearing), BACK)
    q = np.where((bearing >= -math.pi / 4) & (bearing < math.pi / 4), FRONT, q)
    q = np.where((bearing >= math.pi / 4) & (bearing < 3 * math.pi / 4), LEFT, q)
    q = np.where((bearing >= -3 * math.pi / 4) & (bearing < -math.pi / 4), RIGHT, q)
    return q


def quadrant_readings(positions, headings, params: RobotParams = RobotParams()):
    """Per robot and quadrant the nearest neighbour's distance and relative heading, (N, 4) each.

    Empty quadrants read `empty_distance` and 0; distance ties go to the lower index (§4).
    """
    n = len(positions)
    dist = pair_distances(positions)
    seen = dist < params.sense_range
    np.fill_diagonal(seen, False)
    dx = positions[None, :, 0] - positions[:, None, 0]
    dy = positions[None, :, 1] - positions[:, None, 1]
    bearing = wrap(np.arctan2(dy, dx) - headings[:, None])
    quad = quadrant(bearing)
    d_q = np.full((n, 4), params.empty_distance)
    theta_q = np.zeros((n, 4))
    rows = np.arange(n)
    for q in range(4):
        candidate = np.where(seen & (quad == q), dist, np.inf)
        nearest = np.argmin(candidate, axis=1)  # first minimum: the lower index wins ties
        found = np.isfinite(candidate[rows, nearest])
        d_q[found, q] = dist[rows, nearest][found]
        # the neighbour's orientation relative to mine
        theta_q[found, q] = wrap(headings[nearest] - headings)[found]
    return d_q, theta_q


def scale_inputs(d_q: np.ndarray, theta_q: np.ndarray, light: np.ndarray) -> np.ndarray:
    """The (N, 9) controller input: d − 1, θ/π, ℓ/127.5 − 1 (§4)."""
    return np.concatenate([d_q - 1.0, theta_q / math.pi, (light / 127.5 - 1.0)[:, None]], axis=1)


def observe(
    positions, headings, arena: Arena | str, params: RobotParams = RobotParams(), light_ceil: bool = False
) -> np.ndarray:
    """The (N, 9) scaled inputs of §4 for one swarm at positions (N, 2), headings (N,);
    `light_ceil`: the released code's light lookup (`Arena.light`)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    headings = np.asarray(headings, dtype=np.float64).reshape(-1)
    d_q, theta_q = quadrant_readings(positions, headings, params)
    return scale_inputs(d_q, theta_q, get_arena(arena).light(positions, light_ceil))
