"""The online regulator: P_green as a function of sensed light (SPEC §8.3, §8.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.fidelity import RELEASED_P_GREEN, RELEASED_THRESHOLDS

LIGHT_MAX = 255.0  # §1: G ∈ [0, 255]; a threshold outside it would cut no band


@dataclass(frozen=True)
class Regulator:
    """Bands of light cut by decreasing `thresholds`; band b expresses group 0 with p_green[b].

    Band 0 is ℓ > thresholds[0]; band b is thresholds[b] < ℓ ≤ thresholds[b−1]; the last band is
    ℓ ≤ thresholds[-1]. Every robot re-draws its network at t = 0 and every `period` seconds (§8.4).
    """

    thresholds: tuple[float, ...]
    p_green: tuple[float, ...]
    period: float = 5.0

    def __post_init__(self):
        object.__setattr__(self, "thresholds", tuple(float(t) for t in self.thresholds))
        object.__setattr__(self, "p_green", tuple(float(p) for p in self.p_green))
        t, p = self.thresholds, self.p_green
        if len(p) != len(t) + 1:
            raise UserError(
                f"regulator needs one P_green more than thresholds; got {len(t)} thresholds, {len(p)} P_green"
            )
        if not all(math.isfinite(x) for x in t) or any(a <= b for a, b in zip(t, t[1:])):
            raise UserError(f"regulator thresholds must be finite and strictly decreasing, got {list(t)}")
        if not all(0.0 <= x <= LIGHT_MAX for x in t):
            raise UserError(f"regulator thresholds are light values and must lie in [0, 255] (§1), got {list(t)}")
        if not all(0.0 <= x <= 1.0 for x in p):
            raise UserError(f"regulator P_green values must lie in [0, 1], got {list(p)}")
        limits.check_number(
            "regulator period",
            self.period,
            0.0,
            limits.MAX_DURATION,
            low_open=True,
            why="seconds between re-draws; at most one simulated day",
        )

    def band(self, light) -> np.ndarray:
        """Band index of each light value."""
        light = np.asarray(light, dtype=np.float64)
        return (light[..., None] <= np.asarray(self.thresholds)).sum(axis=-1)

    def probability(self, light) -> np.ndarray:
        """P_green of each light value."""
        return np.asarray(self.p_green)[self.band(light)]

    def period_steps(self, control_dt: float) -> int:
        steps = self.period / control_dt
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise UserError(f"regulator period {self.period} s is not a multiple of the control period {control_dt} s")
        return int(round(steps))

    def with_period(self, period: float) -> Regulator:
        return Regulator(self.thresholds, self.p_green, period)


PRESETS = {
    # §8.3: the paper's own regulator
    "paper": Regulator(thresholds=(229.0, 76.0), p_green=(1.0, 0.75, 0.5), period=5.0),
    # the authors' released code (utils/Controllers.py, adaptiveNNController): five bands, and a
    # refractory counter that never blocks, so every robot re-draws at every control period. The
    # released bands include their lower threshold (light ≥ t), ours exclude it: they differ only
    # for a light exactly equal to a threshold, which no cell of the built-in fields holds.
    "released": Regulator(thresholds=RELEASED_THRESHOLDS, p_green=RELEASED_P_GREEN, period=0.1),
}


def regulator_preset(name: str) -> Regulator:
    if name not in PRESETS:
        raise UserError(f"unknown regulator preset {name!r}; valid: {', '.join(PRESETS)}")
    return PRESETS[name]
