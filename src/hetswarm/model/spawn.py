"""Initial positions and headings of a swarm (SPEC §2)."""

from __future__ import annotations

import math

import numpy as np

from hetswarm.errors import UserError
from hetswarm.model.arenas import Arena, wrap

MIN_GAP = 0.4  # §2: no two robots closer than this at spawn, metres
MAX_TRIES = 10_000  # §2: failed draws for one robot before the whole set starts over
MAX_RESTARTS = 100  # whole-set restarts before giving up (never more than a handful at the paper's density)
_BLOCK = 16  # candidates drawn per numpy call; one draw = one candidate


def spawn_box_side(n_robots: int) -> float:
    """§2: 3 m for 20 robots, growing with √N above so that density stays the same."""
    return 3.0 * max(1.0, math.sqrt(n_robots / 20.0))


def place_robots(rng: np.random.Generator, centre: np.ndarray, n_robots: int) -> np.ndarray:
    """(N, 2) positions in the box around `centre`, each ≥ MIN_GAP from the ones before it."""
    side = spawn_box_side(n_robots)
    low = np.asarray(centre, dtype=np.float64) - side / 2.0
    if not np.all(np.isfinite(low)) or np.any(np.spacing(np.abs(low) + side) > MIN_GAP / 16):
        # far from the origin the floats in the box are too coarse to hold robots MIN_GAP apart
        raise UserError(
            f"spawn centre {np.asarray(centre).tolist()} is too far from the origin to place robots "
            f"{MIN_GAP} m apart; use a smaller r_dist"
        )
    for _ in range(MAX_RESTARTS):
        placed = np.empty((n_robots, 2))
        for i in range(n_robots):
            tries = 0
            while tries < MAX_TRIES:
                cand = low + side * rng.random((_BLOCK, 2))
                if i == 0:
                    ok = np.ones(_BLOCK, dtype=bool)
                else:
                    d2 = ((cand[:, None, :] - placed[None, :i, :]) ** 2).sum(axis=2)
                    ok = (d2 >= MIN_GAP**2).all(axis=1)
                hit = np.flatnonzero(ok[: MAX_TRIES - tries])
                if hit.size:
                    placed[i] = cand[hit[0]]
                    break
                tries += _BLOCK
            else:
                break  # this robot found no room: start the whole set over
        else:
            return placed
    raise UserError(
        f"could not place {n_robots} robots ≥ {MIN_GAP} m apart in a {side:g} m square after "
        f"{MAX_RESTARTS} restarts of {MAX_TRIES:,} draws per robot (§2)"
    )


def spawn(arena: Arena, n_robots: int, r_dist: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 2) and headings (N,) of a new swarm: spawn centre first, then robots (§2)."""
    centre = arena.spawn_centre(rng, r_dist)
    positions = place_robots(rng, centre, n_robots)
    headings = wrap(rng.uniform(0.0, 2.0 * math.pi, size=n_robots))
    return positions, headings
