"""§3 in SIMD lanes: the wheels, the arcs and the collision passes of a block of episodes (docs/performance.md, "Lanes").

The motion half of the laned kernel (hetswarm.sim.lanes holds the sensing and the block's time
loop): arrays are robot × lane, (N, LANES), and each lane performs exactly the floating-point
operations of `kernel._wheels`, `kernel._arcs` and `kernel._collide` for its own episode, selecting
where the scalar code branches, so every number is the scalar kernel's, bit for bit
(`tests/test_lanes.py`, `tests/test_golden.py`).
"""

from __future__ import annotations

from numba import njit

from hetswarm import fmath
from hetswarm.model.controllers.base import specialise
from hetswarm.sim.rules import AXLE, SPEED_OFFSET, SPEED_SCALE, TURN_SCALE, WHEEL_MAX, _wrap
from hetswarm.simd import (
    WIDTH,
    absolute,
    add,
    any_of,
    both,
    div,
    ge,
    gt,
    larger,
    load,
    lt,
    mul,
    neg,
    negate,
    select,
    smaller,
    splat,
    sqrt,
    store,
    sub,
)

_L = WIDTH  # episodes per block (hetswarm.sim.lanes.LANES)

# the lane loops' compilation (hetswarm.sim.lanes's too): IEEE division, no ZeroDivisionError branch,
# which would stop vectorisation (every division by a possible 0 is one a select discards)
lane_jit = njit(cache=True, error_model="numpy")


@lane_jit
def wheels_lanes(out, p, u, omega, scratch):
    """§3 of every robot and lane: `kernel._wheels` in lanes, from the outputs (LANES, N, 2) of each
    lane (scratch: (2, LANES) floats)."""
    n = u.shape[0]
    offset = splat(p[SPEED_OFFSET])
    scale = splat(p[SPEED_SCALE])
    turn = splat(p[TURN_SCALE])
    axle = splat(p[AXLE])
    two = splat(2.0)
    vmax = splat(p[WHEEL_MAX])
    vmin = splat(-p[WHEEL_MAX])
    for i in range(n):
        for ln in range(_L):
            scratch[0, ln] = out[ln, i, 0]
            scratch[1, ln] = out[ln, i, 1]
        u0 = add(offset, mul(scale, load(scratch, 0)))
        om = mul(turn, load(scratch, 1))
        half = div(mul(om, axle), two)
        vl = smaller(larger(sub(u0, half), vmin), vmax)
        vr = smaller(larger(add(u0, half), vmin), vmax)
        store(u, i, div(add(vl, vr), two))
        store(omega, i, div(sub(vr, vl), axle))


@lane_jit
def arcs_lanes(x, y, h, u, omega, dt, cos_h, sin_h, nh, moved):
    """§3: `kernel._arcs` in every lane: the new heading, its sine and cosine (`fmath.sincos` on the
    lanes, the scalar code's bits) and the arithmetic, nh (N, LANES) scratch. Both sides of the
    straight/turning choice are computed and one is selected (u / ω of a robot going straight is
    discarded, never used). `moved` gains each robot's path length |u|·dt (`collide_listed_lanes`)."""
    n = x.shape[0]
    step = splat(dt)
    tiny = splat(1e-9)
    for i in range(n):
        c = load(cos_h, i)
        s = load(sin_h, i)
        ui = load(u, i)
        om = load(omega, i)
        store(moved, i, add(load(moved, i), mul(absolute(ui), step)))
        new_h = add(load(h, i), mul(om, step))
        store(nh, i, new_h)
        new_s, new_c = fmath.sincos(new_h)
        turning = ge(absolute(om), tiny)
        xi = load(x, i)
        yi = load(y, i)
        radius = div(ui, om)
        store(x, i, select(turning, add(xi, mul(radius, sub(new_s, s))), add(xi, mul(mul(ui, c), step))))
        minus_radius = div(neg(ui), om)  # -u / ω: the scalar code negates u first
        store(y, i, select(turning, add(yi, mul(minus_radius, sub(new_c, c))), add(yi, mul(mul(ui, s), step))))
        store(cos_h, i, new_c)
        store(sin_h, i, new_s)
    for i in range(n):  # §3's wrap into [−π, π), scalar (floor): cheap beside the rest
        for ln in range(_L):
            wrapped = _wrap(nh[i, ln])
            h[i, ln] = wrapped
            if wrapped != nh[i, ln]:  # wrapped past ±π: its sine and cosine anew, as `kernel._arcs` does
                sin_h[i, ln], cos_h[i, ln] = fmath.sincos(wrapped)


_LISTED = True  # each compiled copy of `_pass_lanes` reads its own (see below)


def _pass_lanes(x, y, contact, partners, moved):
    """§3: `kernel._pass` in every lane: one collision pass over pairs i < j in index order, each
    overlap split half-half.

    A pair is looked at further only when it is close along x in some lane (the scalar code's
    first test); then every lane computes the push and keeps it where the scalar code would have
    pushed (a select; coincident centres separate along +x). Compiled twice, as `kernel._pass`:
    `collide_lanes` visits all pairs (`partners`, `moved` unused), `_collide_lists_lanes` only the
    partners the last sensing listed (row i: partners[i, 1:1 + partners[i, 0]], in increasing index
    order), adding every push to `moved`."""
    n = x.shape[0]
    reach = splat(contact)
    reach2 = splat(contact * contact * (1.0 + 1e-9))
    half = splat(0.5)
    zero = splat(0.0)
    one = splat(1.0)
    for i in range(n - 1):
        for t in range(partners[i, 0] if _LISTED else n - 1 - i):
            j = partners[i, 1 + t] if _LISTED else i + 1 + t
            xi = load(x, i)
            xj = load(x, j)
            dx = sub(xj, xi)
            near = lt(absolute(dx), reach)
            if not any_of(near):
                continue
            yi = load(y, i)
            yj = load(y, j)
            dy = sub(yj, yi)
            q = add(mul(dx, dx), mul(dy, dy))
            d = sqrt(q)
            push = mul(half, sub(reach, d))
            apart = gt(d, zero)
            nx = select(apart, div(dx, d), one)
            ny = select(apart, div(dy, d), zero)
            hit = both(both(near, lt(q, reach2)), both(lt(d, reach), gt(push, zero)))
            store(x, i, select(hit, sub(xi, mul(push, nx)), xi))
            store(y, i, select(hit, sub(yi, mul(push, ny)), yi))
            store(x, j, select(hit, add(xj, mul(push, nx)), xj))
            store(y, j, select(hit, add(yj, mul(push, ny)), yj))
            if _LISTED:
                pushed = select(hit, push, zero)
                store(moved, i, add(load(moved, i), pushed))
                store(moved, j, add(load(moved, j), pushed))


collide_lanes = lane_jit(specialise(_pass_lanes, "collide_lanes", _LISTED=False))
_collide_lists_lanes = lane_jit(specialise(_pass_lanes, "_collide_lists_lanes", _LISTED=True))


@lane_jit
def collide_listed_lanes(x, y, contact, partners, moved, x0, y0, limit):
    """`collide_lanes` over the partners the last sensing listed (those closer than contact + slack
    in some lane, `lanes.sense_lanes`): the same pushes in the same order.

    A pair off the lists started at least contact + slack apart in every lane, so it cannot
    overlap while no robot has moved `limit` = slack / 4 in all (arcs and pushes, summed in
    `moved` since that sensing: two robots close in by at most slack / 2). Should one reach it by
    the end of the pass, in any lane, the pass is undone and run over all pairs, so the result is
    always the all-pairs one (`kernel._collide_listed`, the grid's lists, in lanes). Returns
    whether the lists still hold."""
    n = x.shape[0]
    for i in range(n):
        store(x0, i, load(x, i))
        store(y0, i, load(y, i))
    _collide_lists_lanes(x, y, contact, partners, moved)
    far = splat(limit)
    held = True
    for i in range(n):
        if any_of(negate(lt(load(moved, i), far))):  # NaN too: not known to be near
            held = False
    if held:
        return True
    for i in range(n):  # a pair off the lists may have closed in: the pass over all pairs instead
        store(x, i, load(x0, i))
        store(y, i, load(y0, i))
    collide_lanes(x, y, contact, partners, moved)
    return False
