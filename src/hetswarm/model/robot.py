"""The differential-drive robot: constants, wheel mapping, motion and collisions (SPEC §3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from hetswarm import fmath
from hetswarm.errors import UserError
from hetswarm.model.arenas import wrap


@dataclass(frozen=True)
class RobotParams:
    """Every robot constant of §3 and §4; the defaults are the paper's Thymio-II-like robot."""

    radius: float = 0.055  # body disc, m
    axle: float = 0.085  # wheel track b, m
    wheel_max: float = 0.14  # wheel speed limit, m/s
    speed_offset: float = 0.025  # u = speed_offset + speed_scale·v, m/s
    speed_scale: float = 0.1
    turn_scale: float = 0.628  # ω = turn_scale·w, rad/s
    control_dt: float = 0.1  # control period, s (10 Hz)
    substeps: int = 2  # physics substeps per control period
    sense_range: float = 2.0  # §4: neighbours strictly closer than this are seen, m
    empty_distance: float = 2.01  # §4: distance read by an empty quadrant, m

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                finite = math.isfinite(value)
            except OverflowError:  # an integer beyond any float (a TOML `substeps = 10**100`)
                finite = False
            if not finite:
                shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:20]}… ({len(repr(value))} digits)"
                raise UserError(f"robot parameter {f.name} must be finite and within its limits, got {shown}")
        for name in ("radius", "axle", "wheel_max", "control_dt", "sense_range"):
            if getattr(self, name) <= 0:
                raise UserError(f"robot parameter {name} must be > 0, got {getattr(self, name)!r}")
        if self.substeps < 1 or int(self.substeps) != self.substeps:
            raise UserError(f"robot parameter substeps must be a positive integer, got {self.substeps!r}")
        if self.control_dt < MIN_CONTROL_DT:  # shorter periods make days of episodes out of seconds
            raise UserError(f"robot parameter control_dt must be ≥ {MIN_CONTROL_DT:g} s, got {self.control_dt!r}")
        for name, high in ROBOT_LIMITS.items():  # settable from TOML ([robot]): bounded like every input
            if abs(getattr(self, name)) > high:
                raise UserError(f"robot parameter {name} must be within ±{high:g}, got {getattr(self, name)!r}")

    @property
    def substep_dt(self) -> float:
        return self.control_dt / self.substeps

    @property
    def contact_distance(self) -> float:
        """Centre distance below which two bodies overlap (0.11 m)."""
        return 2.0 * self.radius


MIN_CONTROL_DT = 1e-3  # s: 1 kHz; with the one-day duration limit, at most 8.64e7 control periods
# |value| bounds of the settable constants: far past any robot, short of overflow or a hung kernel
ROBOT_LIMITS = {
    "radius": 10.0,
    "axle": 10.0,
    "wheel_max": 100.0,
    "speed_offset": 100.0,
    "speed_scale": 100.0,
    "turn_scale": 1000.0,
    "control_dt": 60.0,
    "substeps": 1000,
    "sense_range": 1000.0,
    "empty_distance": 1000.0,
}


def wheel_commands(outputs: np.ndarray, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed u (m/s) and turn rate ω (rad/s) from controller outputs (N, 2) = (v, w) (§3)."""
    u = params.speed_offset + params.speed_scale * outputs[:, 0]
    omega = params.turn_scale * outputs[:, 1]
    half = omega * params.axle / 2.0
    v_left = np.clip(u - half, -params.wheel_max, params.wheel_max)
    v_right = np.clip(u + half, -params.wheel_max, params.wheel_max)
    return (v_left + v_right) / 2.0, (v_right - v_left) / params.axle


def unicycle_step(positions, headings, u, omega, dt):
    """Exact arc of each body over `dt` with held (u, ω); straight where |ω| < 1e-9 (§3)."""
    x, y = positions[:, 0], positions[:, 1]
    turning = np.abs(omega) >= 1e-9
    safe = np.where(turning, omega, 1.0)
    new_h = headings + omega * dt
    arc_x = u / safe * (fmath.sin(new_h) - fmath.sin(headings))
    arc_y = -u / safe * (fmath.cos(new_h) - fmath.cos(headings))
    new_x = x + np.where(turning, arc_x, u * fmath.cos(headings) * dt)
    new_y = y + np.where(turning, arc_y, u * fmath.sin(headings) * dt)
    return np.stack([new_x, new_y], axis=1), wrap(new_h)


def resolve_collisions(positions: np.ndarray, contact: float) -> np.ndarray:
    """One pass over pairs i < j in index order, each overlap split half-half (§3). In place."""
    n = len(positions)
    for i in range(n - 1):
        j = i + 1
        while j < n:
            # only robot i moves within this row (each j is pushed once), so one vectorised
            # look finds the next overlapping partner after each push
            delta = positions[j:] - positions[i]
            dist = np.sqrt(delta[:, 0] ** 2 + delta[:, 1] ** 2)
            hits = np.flatnonzero(dist < contact)
            if hits.size == 0:
                break
            j += hits[0]
            dx, dy = delta[hits[0]]
            d = dist[hits[0]]
            if d > 0.0:
                nx, ny = dx / d, dy / d
            else:
                nx, ny = 1.0, 0.0  # §3: coincident centres are separated along +x
            push = 0.5 * (contact - d)
            positions[i, 0] -= push * nx
            positions[i, 1] -= push * ny
            positions[j, 0] += push * nx
            positions[j, 1] += push * ny
            j += 1
    return positions
