"""§1's light lookup in SIMD lanes, for the laned sensing (hetswarm.sim.lanes; docs/performance.md,
"Lanes"): `rules._light`'s operations on a vector of the block's robots i, the grid read lane by lane.
The same numbers in every lane (`tests/test_lanes.py`)."""

from __future__ import annotations

from numba import njit

from hetswarm.simd import WIDTH, both, ceil, div, floor, ge, load, lt, select, splat, store, sub

SCRATCH = 12  # rows of `lanes.sense_lanes`' scratch: the 8 inputs and φ of §4 and §6, then these three


@njit(cache=True, inline="always")
def light_lanes(grid, cell, ceiling, xv, yv, rows):
    """`rules._light` in lanes: the cell's division and floor (ceil, the released lookup's) on the
    vectors, the grid read lane by lane. Into rows (12, LANES): row 11 the light, row 10 its input
    of §4 (light / 127.5 − 1, as `lanes._finish` computes it); row 9 scratch."""
    zero = splat(0.0)
    cols = splat(float(grid.shape[1]))
    cv = div(xv, splat(cell))
    rv = div(yv, splat(cell))
    if ceiling:  # outside the grid an index is 0, each on its own
        cv = ceil(cv)
        rv = ceil(rv)
        cv = select(both(ge(cv, zero), lt(cv, cols)), cv, zero)
        rv = select(both(ge(rv, zero), lt(rv, splat(float(grid.shape[0])))), rv, zero)
    else:  # outside the arena the light is 0: marked by a column of −1
        cv = floor(cv)
        rv = floor(rv)
        inside = both(both(ge(cv, zero), ge(rv, zero)), both(lt(cv, cols), lt(rv, splat(float(grid.shape[0])))))
        cv = select(inside, cv, splat(-1.0))
    store(rows, 9, cv)
    store(rows, 10, rv)
    for ln in range(WIDTH):
        rows[11, ln] = grid[int(rows[10, ln]), int(rows[9, ln])] if rows[9, ln] >= 0.0 else 0.0
    store(rows, 10, sub(div(load(rows, 11), splat(127.5)), splat(1.0)))
