"""Initial positions and headings of a swarm (SPEC §2), the paper's way or the released code's.

The paper places robots one after another (`place_robots`). The authors' released code
(utils/Simulate_swarm_population.py) draws all N positions at once and redraws the whole set
while any pair is closer than 0.4 m (`place_whole_set`): rejection sampling, so the set it keeps
is uniform over the allowed sets, and its cost grows like exp(N²): `check_whole_set` refuses the
swarms for which it is hopeless.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hetswarm import fmath
from hetswarm.errors import UserError
from hetswarm.model.arenas import Arena, wrap
from hetswarm.model.fidelity import RELEASED_HEADING_SPAN

MIN_GAP = 0.4  # §2: no two robots closer than this at spawn, metres
MAX_TRIES = 10_000  # §2: failed draws for one robot before the whole set starts over
MAX_RESTARTS = 100  # whole-set restarts before giving up (never more than a handful at the paper's density)
_BLOCK = 16  # candidates drawn per numpy call; one draw = one candidate
MAX_EXPECTED_REDRAWS = 1e7  # whole-set spawn: refused above this estimate (≈ 60 ns a redraw: ≈ 1 s per spawn)
MAX_REDRAWS = 100_000_000  # whole-set spawn: redraws before giving up (10× the largest estimate allowed)
REDRAW_FACTOR = 1.25  # see expected_redraws


def spawn_box_side(n_robots: int) -> float:
    """§2: 3 m for 20 robots, growing with √N above so that density stays the same."""
    return 3.0 * max(1.0, math.sqrt(n_robots / 20.0))


def place_robots(rng: np.random.Generator, centre: np.ndarray, n_robots: int) -> np.ndarray:
    """(N, 2) positions in the box around `centre`, each ≥ MIN_GAP from the ones before it."""
    low, side = _box(centre, n_robots)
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


def _box(centre, n_robots: int) -> tuple[np.ndarray, float]:
    side = spawn_box_side(n_robots)
    low = np.asarray(centre, dtype=np.float64) - side / 2.0
    if not np.all(np.isfinite(low)) or np.any(np.spacing(np.abs(low) + side) > MIN_GAP / 16):
        # far from the origin the floats in the box are too coarse to hold robots MIN_GAP apart
        raise UserError(
            f"spawn centre {np.asarray(centre).tolist()} is too far from the origin to place robots "
            f"{MIN_GAP} m apart; use a smaller r_dist"
        )
    return low, side


def expected_redraws(n_robots: int) -> float:
    """Whole sets the released spawn draws, on average, before one has no pair closer than MIN_GAP.

    exp(1.25 λ), λ = C(N, 2) · P, P = (π g² s² − 8/3 g³ s + g⁴/2) / s⁴ the chance that two uniform
    points of a square of side s ≥ g are closer than g. exp(λ) alone (pairs conflicting
    independently) is optimistic; the factor 1.25 is fitted to measured means (10⁶ sets or 200
    spawns each, N = 10 … 26: ln(mean) / λ = 1.14 … 1.24): N = 20 in the 3 m box needs ≈ 1e5.
    """
    s, g = spawn_box_side(n_robots), MIN_GAP
    close = (math.pi * g**2 * s**2 - 8.0 / 3.0 * g**3 * s + g**4 / 2.0) / s**4
    lam = math.comb(n_robots, 2) * close
    return fmath.exp(min(REDRAW_FACTOR * lam, 700.0))


def whole_set_feasible(n_robots: int) -> bool:
    """Whether the released spawn can place N robots in reasonable time (≤ MAX_EXPECTED_REDRAWS)."""
    return expected_redraws(n_robots) <= MAX_EXPECTED_REDRAWS


def check_whole_set(n_robots: int) -> None:
    """Refuse a whole-set spawn (the released code's) where it would draw for hours instead of placing."""
    if not whole_set_feasible(n_robots):
        expected = expected_redraws(n_robots)
        raise UserError(
            f"the released spawn (whole set redrawn while any pair is closer than {MIN_GAP} m) cannot place "
            f"{n_robots} robots in a {spawn_box_side(n_robots):.2f} m box: it would need ≈ {expected:.1e} "
            f"redraws; use the paper's spawn (a model without 'spawn') for this swarm"
        )


@njit(cache=True, nogil=True)
def _whole_set(rng, low_x, low_y, side, gap2, max_redraws, out):
    """Draw sets of len(out) points in the box until one has no pair closer than √gap2; a set is
    abandoned at its first close pair (the kept set is the same in distribution). Returns the
    sets drawn, or −1 after `max_redraws`."""
    n = out.shape[0]
    for attempt in range(max_redraws):
        ok = True
        for i in range(n):
            x = low_x + side * rng.random()
            y = low_y + side * rng.random()
            for j in range(i):
                dx = out[j, 0] - x
                dy = out[j, 1] - y
                if dx * dx + dy * dy < gap2:
                    ok = False
                    break
            if not ok:
                break
            out[i, 0] = x
            out[i, 1] = y
        if ok:
            return attempt + 1
    return -1


def place_whole_set(rng: np.random.Generator, centre: np.ndarray, n_robots: int, max_redraws: int = MAX_REDRAWS):
    """(N, 2) positions drawn uniformly in the box, the whole set redrawn while any pair is closer
    than MIN_GAP (the released code's spawn); numba, same numbers as `place_whole_set_reference`."""
    check_whole_set(n_robots)
    low, side = _box(centre, n_robots)
    out = np.empty((n_robots, 2))
    if _whole_set(rng, low[0], low[1], side, MIN_GAP**2, max_redraws, out) < 0:
        raise UserError(
            f"could not place {n_robots} robots ≥ {MIN_GAP} m apart in a {side:g} m square after "
            f"{max_redraws:,} whole-set redraws (the released spawn)"
        )
    return out


def place_whole_set_reference(rng: np.random.Generator, centre, n_robots: int, max_redraws: int = MAX_REDRAWS):
    """The readable form of `place_whole_set`: x then y of each point from U[0, 1), the set
    abandoned at its first pair closer than MIN_GAP, until a set has none."""
    low, side = _box(centre, n_robots)
    for _ in range(max_redraws):
        placed: list[np.ndarray] = []
        for _ in range(n_robots):
            x = low[0] + side * rng.random()
            y = low[1] + side * rng.random()
            point = np.array([x, y])
            if any(((q - point) ** 2).sum() < MIN_GAP**2 for q in placed):
                break
            placed.append(point)
        else:
            return np.array(placed).reshape(n_robots, 2)
    raise UserError(f"could not place {n_robots} robots after {max_redraws:,} whole-set redraws")


def spawn(
    arena: Arena, n_robots: int, r_dist: float, rng: np.random.Generator, whole_set: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 2) and headings (N,) of a new swarm: spawn centre first, then robots (§2).

    `whole_set`: the released code's spawn (all positions at once, headings 6.28 · U[0, 1)).
    """
    centre = arena.spawn_centre(rng, r_dist)
    if whole_set:
        positions = place_whole_set(rng, centre, n_robots)
        return positions, wrap(RELEASED_HEADING_SPAN * rng.random(n_robots))
    positions = place_robots(rng, centre, n_robots)
    headings = wrap(rng.uniform(0.0, 2.0 * math.pi, size=n_robots))
    return positions, headings
