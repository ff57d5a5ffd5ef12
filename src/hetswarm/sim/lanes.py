"""The kernel with episodes side by side in SIMD lanes (SPEC §3–§6; docs/performance.md, "Lanes").

A block of `LANES` episodes runs through one time loop: every per-robot array is laid out robot ×
lane, (N, LANES), so the innermost loops run over the block's episodes with the same operations
in each lane, and LLVM packs them into one vector register (4 doubles with AVX2). Each lane
performs, for its own episode, exactly the floating-point operations of `kernel._episode` in the
same order: where the scalar code branches (a neighbour out of range, an empty quadrant, a pair
that does not touch), a lane computes both sides and selects, or the block branches on whether
any lane needs the rare side. So every number is the scalar kernel's, bit for bit
(`tests/test_lanes.py`, `tests/test_golden.py`).

What runs in lanes: the all-pairs sensing of §4 and φ of §6 (the N² part, here), the wheels of §3,
the arcs' arithmetic and the collision passes (hetswarm.sim.lanes_motion), the light lookup but its
read of the grid (hetswarm.sim.lanes_light), sin, cos and tanh (`hetswarm.fmath` on `simd.vec`: the
scalar code's bits in every lane; numba's SVML and the C library are never asked, see
`tests/test_lanes.py`), and the network of a kind that brings its own laned step (the reservoir's
and the released code's). What stays one episode at a time, in the lane loop: the act step of any
other kind (plugins included: called per lane as the scalar kernel calls it), the adaptive
controller's draws, the §6 metrics and the trace. The grid (N ≥ `grid_from`) runs the scalar kernel.

The divisions of the lane loops are compiled with numba's `error_model="numpy"` (IEEE division,
no ZeroDivisionError check: the check is a branch that stops vectorisation); every division whose
divisor may be 0 is one whose result a select discards, exactly as the scalar code never reaches it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hetswarm import fmath
from hetswarm.sim.lanes_light import SCRATCH, light_lanes
from hetswarm.sim.lanes_motion import arcs_lanes, collide_lanes, collide_listed_lanes, lane_jit, wheels_lanes
from hetswarm.sim.rules import (
    CONTROL_DT,
    EMPTY,
    RADIUS,
    RANGE,
    SUBSTEPS,
    _light,
    _quadrant,
    _reach,
    _slack,
    _wrap,
    express,
    period_metrics,
)
from hetswarm.simd import (
    WIDTH,
    add,
    any_of,
    both,
    div,
    either,
    eq,
    floor,
    ge,
    gt,
    lane_of,
    load,
    lt,
    mul,
    neg,
    negate,
    select,
    splat,
    sqrt,
    store,
    sub,
)

LANES = WIDTH  # episodes per block: one AVX2 register of float64 (docs/performance.md, "Lanes")
_L = LANES


@lane_jit
def _sense_one(i, ln, x, y, h, cos_h, sin_h, grid, cell, ceil, p, inputs, light, phi):
    """§4 and §6 of robot i in lane ln, the scalar way (`kernel._sense_rows` over all pairs): for the
    rare robot that shares its centre with a neighbour, whose quadrant needs cos and sin of −h."""
    n = x.shape[0]
    rng = p[RANGE]
    surely_in = rng * rng * (1.0 - 1e-9)
    surely_out = rng * rng * (1.0 + 1e-9)
    best_q = np.empty(4)
    best_j = np.empty(4, dtype=np.int64)
    xi = x[i, ln]
    yi = y[i, ln]
    ci = cos_h[i, ln]
    si = sin_h[i, ln]
    for q in range(4):
        best_q[q] = math.inf
        best_j[q] = -1
    sum_c = ci
    sum_s = si
    seen = 0
    for j in range(n):
        dx = x[j, ln] - xi
        dy = y[j, ln] - yi
        q2 = dx * dx + dy * dy
        if q2 >= surely_out or j == i:
            continue
        if q2 >= surely_in and not math.sqrt(q2) < rng:
            continue
        seen += 1
        sum_c += cos_h[j, ln]
        sum_s += sin_h[j, ln]
        if q2 == 0.0:
            q = _quadrant(fmath.cos(-h[i, ln]), fmath.sin(-h[i, ln]))
        else:
            q = _quadrant(dx * ci + dy * si, dy * ci - dx * si)
        if q2 < best_q[q]:
            best_q[q] = q2
            best_j[q] = j
    _finish(i, ln, h, best_q, best_j, sum_c, sum_s, seen, grid, cell, ceil, p, xi, yi, inputs, light, phi)


@njit(cache=True, inline="always")
def _finish(i, ln, h, best_q, best_j, sum_c, sum_s, seen, grid, cell, ceil, p, xi, yi, inputs, light, phi):
    """The inputs, φ and light of robot i in lane ln from its nearest per quadrant and φ's sums,
    as `kernel._sense_rows` writes them (inputs is the lane's own (N, 9) array)."""
    for q in range(4):
        j = best_j[q]
        if j < 0:  # §4: an empty quadrant reads 2.01 and 0
            inputs[i, q] = p[EMPTY] - 1.0
            inputs[i, 4 + q] = 0.0
        else:
            inputs[i, q] = math.sqrt(best_q[q]) - 1.0
            inputs[i, 4 + q] = _wrap(h[j, ln] - h[i, ln]) / math.pi
    phi[i, ln] = math.sqrt(sum_c * sum_c + sum_s * sum_s) / (seen + 1) if seen > 0 else 0.0
    light[i, ln] = _light(grid, cell, ceil, xi, yi)
    inputs[i, 8] = light[i, ln] / 127.5 - 1.0


@njit(cache=True, inline="always")
def _offers(fx, fy, offer, inf, zero):
    """What each quadrant of §4 is offered by a neighbour at (fx, fy) in the robot's frame: `offer`
    in its quadrant (`rules._quadrant`: front 0 where below and above, left 1 above only, back 2
    neither, right 3 below only), inf in the other three. Blends of compares, not ands of masks,
    which LLVM would narrow and widen again."""
    minus_fx = neg(fx)
    below = either(lt(fy, fx), both(eq(fy, fx), lt(fx, zero)))
    above = either(gt(fy, minus_fx), both(eq(fy, minus_fx), gt(fx, zero)))
    front_or_right = select(below, offer, inf)
    left_or_back = select(below, inf, offer)
    return (
        select(above, front_or_right, inf),
        select(above, left_or_back, inf),
        select(above, inf, left_or_back),
        select(above, inf, front_or_right),
    )


@njit(cache=True, inline="always")
def _nearer(c, hj, bq, bh):
    """A quadrant's nearest so far (squared distance bq, heading bh) after it is offered c by a
    neighbour of heading hj: kept where strictly nearer (ties to the lower index, §4)."""
    k = lt(c, bq)
    return select(k, c, bq), select(k, hj, bh)


@lane_jit
def sense_lanes(x, y, h, cos_h, sin_h, grid, cell, ceil, p, inputs, light, phi, scratch, fresh, partners):
    """§4 inputs, §1 light and §6 φ of every robot of the lanes `fresh` says, over all pairs; lists
    each robot i's partners j > i closer than contact + slack in some lane (`rules._reach`) in
    partners (N, N) (row i: their count, then the partners in index order), for the collision
    passes (`collide_listed_lanes`), and returns whether it listed them (not where partners has
    no rows: no period follows in the block's call).

    x, y, h, cos_h, sin_h, light, phi (N, LANES); inputs (LANES, N, 9), one (N, 9) per lane (what the
    act step reads); scratch (SCRATCH, LANES) floats. Robot i meets j = 0 … N − 1 in index order in every
    lane, as `kernel._sense_rows` does: φ's sums take cos h_j, sin h_j where j is in range (a
    select, so an out-of-range neighbour leaves the sum as it was, bit for bit), and each quadrant
    keeps a strictly nearer neighbour's squared distance and heading (ties to the lower index, §4;
    a quadrant that kept none is empty, its distance still inf). The scalar code skips a neighbour
    no nearer than the farthest of its four nearest so far: such a one can never be kept, so not
    skipping it changes nothing. Two passes over j, φ's and then the quadrants', each measuring the
    distances anew, so that each pass's sums stay in registers (one pass spilled a third of them).
    The loops have no branch on the data: a lane where some neighbour lies within 1e-9 of the range
    (where the scalar code asks sqrt) or on the robot's own centre (q2 = 0: its quadrant needs cos
    and sin of −h) is marked, and that robot and lane are sensed again by `_sense_one`, the scalar
    way: as rarely as the scalar code takes those branches (benchmarks/NOTES.md, steps 7 and 9).
    """
    if scratch.shape[0] < SCRATCH:  # numba checks no bounds: a smaller one would be written past
        raise ValueError("sense_lanes: scratch needs SCRATCH rows")
    n = x.shape[0]
    rng = p[RANGE]
    surely_in = splat(rng * rng * (1.0 - 1e-9))
    surely_out = splat(rng * rng * (1.0 + 1e-9))
    inf = splat(math.inf)
    zero = splat(0.0)
    one = splat(1.0)
    empty = splat(p[EMPTY] - 1.0)  # §4: an empty quadrant reads 2.01 and 0
    pi = splat(math.pi)
    close = splat(_reach(p) * _reach(p))
    listing = partners.shape[0] > 0
    for i in range(n):
        xi = load(x, i)
        yi = load(y, i)
        ci = load(cos_h, i)
        si = load(sin_h, i)
        bq0 = bq1 = bq2 = bq3 = inf
        bh0 = bh1 = bh2 = bh3 = zero
        sum_c = ci
        sum_s = si
        seen = zero
        rare = zero
        close_ones = 0
        for j in range(n):  # φ's sums, the lanes to sense again and the collision partners
            if j == i:
                continue
            dx = sub(load(x, j), xi)
            dy = sub(load(y, j), yi)
            q2 = add(mul(dx, dx), mul(dy, dy))
            # the scalar code's two `continue`s where no sqrt is asked (NaN counts as in range, as there)
            inside = negate(ge(q2, surely_in))
            rare = select(either(both(ge(q2, surely_in), lt(q2, surely_out)), eq(q2, zero)), one, rare)
            seen = select(inside, add(seen, one), seen)
            sum_c = select(inside, add(sum_c, load(cos_h, j)), sum_c)
            sum_s = select(inside, add(sum_s, load(sin_h, j)), sum_s)
            if listing and j > i and any_of(lt(q2, close)):
                close_ones += 1
                partners[i, close_ones] = j
        if listing:
            partners[i, 0] = close_ones
        for j in range(n):  # the nearest per quadrant: the same distances again, so that all fits in registers
            if j == i:
                continue
            dx = sub(load(x, j), xi)
            dy = sub(load(y, j), yi)
            q2 = add(mul(dx, dx), mul(dy, dy))
            offer = select(ge(q2, surely_in), inf, q2)  # a NaN q2 is never nearer, as in the scalar code
            c0, c1, c2, c3 = _offers(add(mul(dx, ci), mul(dy, si)), sub(mul(dy, ci), mul(dx, si)), offer, inf, zero)
            hj = load(h, j)
            bq0, bh0 = _nearer(c0, hj, bq0, bh0)
            bq1, bh1 = _nearer(c1, hj, bq1, bh1)
            bq2, bh2 = _nearer(c2, hj, bq2, bh2)
            bq3, bh3 = _nearer(c3, hj, bq3, bh3)
        # the inputs and φ of §4 and §6 in lanes, as `_finish` writes them one lane at a time
        hi = load(h, i)
        store(scratch, 0, select(eq(bq0, inf), empty, sub(sqrt(bq0), one)))
        store(scratch, 1, select(eq(bq1, inf), empty, sub(sqrt(bq1), one)))
        store(scratch, 2, select(eq(bq2, inf), empty, sub(sqrt(bq2), one)))
        store(scratch, 3, select(eq(bq3, inf), empty, sub(sqrt(bq3), one)))
        store(scratch, 4, select(eq(bq0, inf), zero, div(wrap(sub(bh0, hi)), pi)))
        store(scratch, 5, select(eq(bq1, inf), zero, div(wrap(sub(bh1, hi)), pi)))
        store(scratch, 6, select(eq(bq2, inf), zero, div(wrap(sub(bh2, hi)), pi)))
        store(scratch, 7, select(eq(bq3, inf), zero, div(wrap(sub(bh3, hi)), pi)))
        order = div(sqrt(add(mul(sum_c, sum_c), mul(sum_s, sum_s))), add(seen, one))
        store(scratch, 8, select(gt(seen, zero), order, zero))
        light_lanes(grid, cell, ceil, xi, yi, scratch)  # rows 10 and 11: §4's light input, the light
        for ln in range(_L):
            if not fresh[ln]:
                continue
            if lane_of(rare, ln) != 0.0:
                _sense_one(i, ln, x, y, h, cos_h, sin_h, grid, cell, ceil, p, inputs[ln], light, phi)
                continue
            for q in range(8):
                inputs[ln, i, q] = scratch[q, ln]
            phi[i, ln] = scratch[8, ln]
            light[i, ln] = scratch[11, ln]
            inputs[ln, i, 8] = scratch[10, ln]
    return listing


@njit(cache=True, inline="always")
def wrap(a):
    """`rules._wrap` in lanes: a − 2π·floor((a + π) / 2π), the same operations."""
    two_pi = splat(2.0 * math.pi)
    return sub(a, mul(two_pi, floor(div(add(a, splat(math.pi)), two_pi))))


def _block(b, ctrl, world, st, sw, tr, out, t0, t1):
    """Control periods t0 … t1 − 1 of the episodes b·LANES … b·LANES + LANES − 1, from and back into
    their state `st`: `kernel._episode` for each of them, the same numbers. A block past the last
    episode repeats it in its idle lanes, which run (act skipped) and are never written back."""
    n_ep = st.x.shape[0]
    n = st.x.shape[1]
    k = st.g_steps.shape[1]
    n_steps = world.n_steps
    grid = world.grid
    cell = world.cell
    ceil = world.light_ceil
    p = world.robot
    adaptive = sw.period > 0
    eps = np.empty(_L, dtype=np.int64)
    active = np.zeros(_L, dtype=np.bool_)
    for ln in range(_L):
        eps[ln] = min(b * _L + ln, n_ep - 1)
        active[ln] = b * _L + ln < n_ep
    x = np.empty((n, _L))
    y = np.empty((n, _L))
    h = np.empty((n, _L))
    cos_h = np.empty((n, _L))
    sin_h = np.empty((n, _L))
    light = np.empty((n, _L))
    phi = np.empty((n, _L))
    u = np.zeros((n, _L))
    omega = np.zeros((n, _L))
    nh = np.empty((n, _L))
    inputs = np.empty((_L, n, st.inputs.shape[2]))
    network = np.empty((_L, n), dtype=np.int64)
    outputs = np.zeros((_L, n, 2))
    scratch = np.empty((SCRATCH, _L))
    fresh = np.zeros(_L, dtype=np.bool_)
    any_fresh = False
    for ln in range(_L):
        e = eps[ln]
        for i in range(n):
            x[i, ln] = st.x[e, i]
            y[i, ln] = st.y[e, i]
            h[i, ln] = st.h[e, i]
            cos_h[i, ln] = st.cos_h[e, i]
            sin_h[i, ln] = st.sin_h[e, i]
            light[i, ln] = st.light[e, i]
            phi[i, ln] = st.phi[e, i]
            network[ln, i] = st.network[e, i]
            for q in range(st.inputs.shape[2]):
                inputs[ln, i, q] = st.inputs[e, i, q]
        if not st.sensed[e]:  # §4 of the state as it is (the spawn): `kernel._episode`'s first sensing
            fresh[ln] = True
            any_fresh = True
            for i in range(n):
                sin_h[i, ln], cos_h[i, ln] = fmath.sincos(h[i, ln])
    partners = np.empty((n, n), dtype=np.int64)  # the collision partners the last sensing listed
    moved = np.zeros((n, _L))  # each robot's path and pushes since the last sensing (`collide_listed_lanes`)
    x0 = np.empty((n, _L))
    y0 = np.empty((n, _L))
    lists = False  # none yet: a block resumed from a chunk starts over all pairs
    if any_fresh:
        lists = sense_lanes(x, y, h, cos_h, sin_h, grid, cell, ceil, p, inputs, light, phi, scratch, fresh, partners)
    for ln in range(_L):
        fresh[ln] = active[ln]  # idle lanes move but are never sensed
    act_scratch = np.empty((4 + 2 * max(world.hidden, 1), _L))
    work = _WORK(world.hidden)  # the kind's scratch, shared by the block's lanes one after another
    substeps = int(p[SUBSTEPS])
    dt = p[CONTROL_DT] / substeps
    contact = 2.0 * p[RADIUS]
    limit = 0.25 * _slack(p)
    g_light = np.zeros(k)
    g_phi = np.zeros(k)
    g_count = np.zeros(k, dtype=np.int64)
    light_acc = np.empty(_L)
    phi_acc = np.empty(_L)
    frame = np.zeros(_L, dtype=np.int64)
    for ln in range(_L):
        e = eps[ln]
        light_acc[ln] = st.acc[e, 0]
        phi_acc[ln] = st.acc[e, 1]
        if tr.every > 0 and active[ln]:
            if t0 == 0:
                _record_lane(e, 0, ln, x, y, h, network, light, tr)
            frame[ln] = 1 + t0 // tr.every
    for t in range(t0, t1):
        for ln in range(_L):
            if not active[ln]:
                continue
            e = eps[ln]
            net = network[ln]
            if adaptive and t % sw.period == 0:
                express(sw, e, t // sw.period, light[:, ln], net)
            if not _LANED_ACT:
                _ACT(ctrl, e, inputs[ln], net, outputs[ln], work)
        if _LANED_ACT:  # the kind's own laned step (the reservoir's: every lane at once)
            _ACT_LANES(ctrl, eps, active, inputs, network, outputs, act_scratch)
        wheels_lanes(outputs, p, u, omega, scratch)
        for _ in range(substeps):  # §3: the arcs, then one collision pass
            arcs_lanes(x, y, h, u, omega, dt, cos_h, sin_h, nh, moved)
            if not lists:
                collide_lanes(x, y, contact, partners, moved)
            else:  # the lists no longer hold once the pass had to run over all pairs: so until the next sensing
                lists = collide_listed_lanes(x, y, contact, partners, moved, x0, y0, limit)
        rows = partners if t + 1 < t1 else partners[:0]  # the lists serve the next period's passes in this call
        lists = sense_lanes(x, y, h, cos_h, sin_h, grid, cell, ceil, p, inputs, light, phi, scratch, fresh, rows)
        moved[:] = 0.0
        for ln in range(_L):  # §6 metrics of the state after the move, swarm and per group
            if not active[ln]:
                continue
            e = eps[ln]
            l_t, phi_t = period_metrics(e, t, light[:, ln], phi[:, ln], network[ln], g_light, g_phi, g_count, st, tr)
            if _STATS_ON:  # the statistics the fitness reads (docs/tasks.md): lane by lane, as `_episode`
                _STATS(
                    st.stats[e],
                    world.stat_c,
                    world.stat_c_at,
                    world.stat_acc_at,
                    t,
                    x[:, ln],
                    y[:, ln],
                    h[:, ln],
                    network[ln],
                    light[:, ln],
                    phi[:, ln],
                )
            light_acc[ln] += l_t
            phi_acc[ln] += phi_t
            if tr.every > 0 and (t + 1) % tr.every == 0:
                _record_lane(e, frame[ln], ln, x, y, h, network, light, tr)
                frame[ln] += 1
    for ln in range(_L):
        if not active[ln]:
            continue
        e = eps[ln]
        for i in range(n):
            st.x[e, i] = x[i, ln]
            st.y[e, i] = y[i, ln]
            st.h[e, i] = h[i, ln]
            st.cos_h[e, i] = cos_h[i, ln]
            st.sin_h[e, i] = sin_h[i, ln]
            st.light[e, i] = light[i, ln]
            st.phi[e, i] = phi[i, ln]
            st.network[e, i] = network[ln, i]
            for q in range(st.inputs.shape[2]):
                st.inputs[e, i, q] = inputs[ln, i, q]
        st.sensed[e] = True
        st.acc[e, 0] = light_acc[ln]
        st.acc[e, 1] = phi_acc[ln]
        if t1 == n_steps:
            out.light[e] = light_acc[ln] / n_steps
            out.order[e] = phi_acc[ln] / n_steps
            for g in range(k):
                steps = st.g_steps[e, g]
                out.group_light[e, g] = st.g_acc[e, g, 0] / steps if steps > 0 else np.nan
                out.group_order[e, g] = st.g_acc[e, g, 1] / steps if steps > 0 else np.nan


@njit(cache=True)
def _record_lane(e, frame, ln, x, y, h, network, light, tr):
    """One trace frame of episode e from lane ln (`kernel._record`)."""
    for i in range(x.shape[0]):
        tr.pos[e, frame, i, 0] = x[i, ln]
        tr.pos[e, frame, i, 1] = y[i, ln]
        tr.head[e, frame, i] = h[i, ln]
        tr.network[e, frame, i] = network[ln, i]
        tr.light[e, frame, i] = light[i, ln]


@njit(cache=True)
def no_act_lanes(arrays, eps, active, inputs, network, out, scratch):
    """The laned step of a kind without one: never called (`_LANED_ACT` is False)."""


# each kind's copy of `_block` reads its own (see `kernel._new_kernel`)
_ACT = _WORK = None
_ACT_LANES = no_act_lanes
_LANED_ACT = False
_STATS = None
_STATS_ON = False
