"""How big a validation is at each `reproduce --scale` (SPEC §8 uses 60 repetitions everywhere)."""

from __future__ import annotations

from dataclasses import dataclass

from hetswarm.errors import UserError


@dataclass(frozen=True)
class ValidationScale:
    """Repetitions per condition, episode length (None: the training task's duration), and re-test
    episodes per candidate of `--select` (hetswarm.experiments.selection)."""

    reps: int
    duration: float | None = None
    reeval_reps: int = 60


VALIDATION_SCALES = {
    "paper": ValidationScale(reps=60),  # §8: 60 repetitions, the training episode length
    "quick": ValidationScale(reps=30),  # same kind of result in about a minute of validation
    "smoke": ValidationScale(reps=3, duration=20.0, reeval_reps=3),  # a few seconds: demos and CI
}


def validation_scale(name: str) -> ValidationScale:
    if name not in VALIDATION_SCALES:
        raise UserError(f"unknown scale {name!r}; valid: {', '.join(VALIDATION_SCALES)}")
    return VALIDATION_SCALES[name]
