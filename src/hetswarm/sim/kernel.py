"""The fast numba kernel: a whole batch of episodes, parallel over episodes (SPEC §3–§6).

Sense → act → move → metrics are fused in one time loop without allocation. Sensing after a
move serves twice: it gives the metrics of step t and the inputs of step t + 1. Every
floating-point expression mirrors `hetswarm.model` so that trajectories agree to rounding.

The kernel's arguments are records (named tuples of arrays), one per concern, so that a new
controller, fitness or trace array changes one record, not every signature:

- `ctrl`: the arrays the controller kind's numba step reads (`ControllerKind`; one kernel per kind);
- `World`: the arena's light grid, its cell and lookup rule, the robot constants, T and the networks' hidden units;
- `State`: what an episode carries between chunks (positions, headings, networks, running sums, and
  the last sensing: the inputs, light and φ the next control period starts from, with cos h, sin h);
- `Switching`: the adaptive controller of §8.4 (period 0: off);
- `Trace`: the frames and per-period metrics of §6 (every 0: off);
- `Means`: the outputs, the §6 means that `hetswarm.model.fitness` turns into fitness.
"""

from __future__ import annotations

import hashlib
import math
import re
import threading
from collections import namedtuple
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from numba import njit, prange
from numba.core import caching

from hetswarm import fmath
from hetswarm.errors import UserError
from hetswarm.model import controllers, sensors, statistics
from hetswarm.model.controllers.base import specialise
from hetswarm.model.sensors import N_INPUTS
from hetswarm.sim import lanes
from hetswarm.sim.rules import (
    AXLE,
    CONTROL_DT,
    EMPTY,
    RADIUS,
    RANGE,
    SPEED_OFFSET,
    SPEED_SCALE,
    SUBSTEPS,
    TURN_SCALE,
    WHEEL_MAX,
    _light,
    _quadrant,
    _reach,
    _slack,
    _wrap,
    express,
    period_metrics,
)

# the robot-parameter vector built by `robot_vector`: its indices are `hetswarm.sim.rules`'

NEIGHBOURS = ("auto", "grid", "all-pairs")  # how the kernel finds neighbours (`grid_from`)
GRID_FROM = 400  # robots from which `auto` searches neighbours through the grid: the measured crossover
# with all pairs in lanes (benchmarks/NOTES.md, "The grid", step 10)

# `laned`: whether blocks of episodes run in SIMD lanes (`hetswarm.sim.lanes`) where they can: the
# same numbers either way; False selects the scalar kernel (for benchmarks and tests)
LANED = True  # what `batch.task_world` asks for: lanes where they apply (False: the scalar kernel)
# stat_c, stat_c_at, stat_acc_at: the statistics' constants and where each one's constants and
# accumulator begin (`hetswarm.model.statistics.Layout`); none by default
World = namedtuple(
    "World",
    "grid cell light_ceil robot n_steps hidden grid_from laned stat_c stat_c_at stat_acc_at",
    defaults=(GRID_FROM, True, np.zeros(0), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)),
)
State = namedtuple("State", "x y h network acc g_acc g_steps inputs light phi cos_h sin_h sensed stats")
Switching = namedtuple("Switching", "thresholds p_green period draws")
Trace = namedtuple("Trace", "every pos head network light lt phi")
Means = namedtuple("Means", "light order group_light group_order")


def spawned_state(pos0: np.ndarray, head0: np.ndarray, groups: np.ndarray, n_groups: int, stat_width: int = 0) -> State:
    """The `State` of E episodes at their spawn: positions (E, N, 2), headings (E, N), each robot
    expressing its own group's network (§5), running sums and the statistics' accumulators
    (E, stat_width) at zero, nothing sensed yet."""
    e, n = pos0.shape[0], pos0.shape[1]
    return State(
        pos0[:, :, 0].copy(),
        pos0[:, :, 1].copy(),
        np.array(head0, dtype=np.float64),
        np.repeat(np.asarray(groups, dtype=np.int64)[None], e, axis=0),
        np.zeros((e, 2)),
        np.zeros((e, n_groups, 2)),
        np.zeros((e, n_groups), dtype=np.int64),
        np.zeros((e, n, N_INPUTS)),
        np.zeros((e, n)),
        np.zeros((e, n)),
        np.zeros((e, n)),
        np.zeros((e, n)),
        np.zeros(e, dtype=np.bool_),
        np.zeros((e, stat_width)),
    )


def robot_vector(params) -> np.ndarray:
    return np.array(
        [
            params.radius,
            params.axle,
            params.wheel_max,
            params.speed_offset,
            params.speed_scale,
            params.turn_scale,
            params.control_dt,
            params.substeps,
            params.sense_range,
            params.empty_distance,
        ],
        dtype=np.float64,
    )


# ---- neighbours: all pairs, or a uniform grid; and the pairs close enough to collide ---------------
# The grid bins robots by cell (a hash table of 2^k ≥ 2N buckets, so a swarm spread over kilometres
# costs no more than a compact one) with a counting sort that lists each bucket's robots in
# increasing index order. A cell's robots are those of its bucket whose own cell matches, so two
# cells sharing a bucket never mix. Cells are at least the search radius wide: whatever lies within
# it lies in the robot's cell or one of the 8 around it.
#
# Through the grid, sensing also lists per robot i its partners j > i closer than contact + slack (a
# Verlet list). While no robot has moved slack / 4 since (arcs and pushes, summed per robot), every
# pair that overlaps is on those lists, so the collision passes of the next control period visit
# only them, in the all-pairs order, and push exactly as the all-pairs pass would.
CELL_LIMIT = 2.0**40  # |cell index| beyond this is clamped: cells only move closer, so no neighbour is lost
PARTNERS = 16  # collision partners listed per robot; a robot with more sends the period to all pairs

Grid = namedtuple("Grid", "cx cy key start fill order done rows cand bx by buf bits partners moved x0 y0")


@njit(cache=True)
def new_grid(n):
    """The scratch of the neighbour search for a swarm of n robots (a hash table of 2^k ≥ 2n buckets).

    Carved out of one buffer per dtype (slices of a C array stay C arrays): every episode of every
    kernel call makes one, and four allocations cost less than seventeen (the step API calls the
    kernel once per control period).
    """
    n_buckets = 2
    while n_buckets < 2 * n:
        n_buckets *= 2
    wide = 2 + PARTNERS  # per robot: the count, the partners, a spill slot
    ints = np.empty(7 * n + 2 * n_buckets + 1 + n * wide, dtype=np.int64)
    floats = np.empty(5 * n)
    at = 7 * n + 2 * n_buckets + 1
    partners = ints[at : at + n * wide].reshape(n, wide)
    partners[:] = 0
    moved = floats[2 * n : 3 * n]
    moved[:] = 0.0
    return Grid(
        ints[0:n],
        ints[n : 2 * n],
        ints[2 * n : 3 * n],
        ints[7 * n : 7 * n + n_buckets + 1],
        ints[7 * n + n_buckets + 1 : at],
        ints[3 * n : 4 * n],
        np.empty(n, dtype=np.bool_),
        ints[4 * n : 5 * n],
        ints[5 * n : 6 * n],
        floats[0:n],
        floats[n : 2 * n],
        ints[6 * n : 7 * n],
        np.empty(n // 64 + 1, dtype=np.uint64),
        partners,
        moved,
        floats[3 * n : 4 * n],
        floats[4 * n : 5 * n],
    )


@njit(cache=True, inline="always")
def _cell_of(v, size):
    c = math.floor(v / size) if v == v else 0.0
    return np.int64(min(max(c, -CELL_LIMIT), CELL_LIMIT))


@njit(cache=True, inline="always")
def _bucket(a, b, mask):
    return ((a * 73856093) ^ (b * 19349663)) & mask


@njit(cache=True, inline="always")
def _bit_index(bit):
    """The position of the one set bit of a uint64 (a binary search, 6 steps)."""
    at = 0
    for shift in (32, 16, 8, 4, 2, 1):
        if bit >> np.uint64(shift) != 0:
            bit >>= np.uint64(shift)
            at += shift
    return at


@njit(cache=True)
def _bin(x, y, size, g):
    """Bin every robot by its cell of side `size`: g.cx, g.cy, g.key per robot, g.start per bucket."""
    n = x.shape[0]
    n_buckets = g.fill.shape[0]
    mask = n_buckets - 1
    start = g.start
    for b in range(n_buckets + 1):
        start[b] = 0
    for i in range(n):
        a = _cell_of(x[i], size)
        b = _cell_of(y[i], size)
        g.cx[i] = a
        g.cy[i] = b
        k = _bucket(a, b, mask)
        g.key[i] = k
        start[k + 1] += 1
    for b in range(n_buckets):
        start[b + 1] += start[b]
        g.fill[b] = start[b]
    for i in range(n):  # in increasing i: every bucket lists its robots in increasing index order
        k = g.key[i]
        g.order[g.fill[k]] = i
        g.fill[k] += 1


_ALL = True  # each compiled copy of `_sense_rows` reads its own (see below)


def _sense_rows(
    rows, n_rows, cand, n_cand, bx, by, x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, partners
):
    """§4 inputs, §1 light and §6 φ of some robots, each from the same candidate neighbours.

    Compiled twice (below): `_sense_pairs` takes every robot as a row and as a candidate (all
    pairs: `rows`, `cand` unused, bx, by are x, y), `_sense_cells` the robots `rows[:n_rows]`
    of a grid cell, each against the merged block `cand[:n_cand]` whose positions are bx, by.
    Either way the candidates come in increasing index order: φ's sums add the neighbours in
    the same order on both paths, and a strict comparison keeps the lower index on distance
    ties (§4). Nearest is found on squared distance, which orders like the distance; sqrt is
    taken only where it decides the range or is read. cos_h, sin_h hold cos h, sin h. The grid's
    copy also lists each robot's collision partners closer than `_reach` (partners[i, 0]
    their count, then the partners); it returns whether every robot's fitted its row.
    """
    rng = p[RANGE]
    surely_in = rng * rng * (1.0 - 1e-9)
    surely_out = rng * rng * (1.0 + 1e-9)
    best_q = np.empty(4)
    best_j = np.empty(4, dtype=np.int64)
    room = partners.shape[1] - 2  # the last column takes the writes past a full row
    reach2 = _reach(p) ** 2
    wide = reach2 >= surely_in  # the collision partners reach past the sensing range (not the paper's robots)
    listed = True
    for r in range(n_rows):
        i = r if _ALL else rows[r]
        xi = x[i]
        yi = y[i]
        ci = cos_h[i]
        si = sin_h[i]
        for q in range(4):
            best_q[q] = math.inf
            best_j[q] = -1
        sum_c = ci
        sum_s = si
        seen = 0
        close = 0
        farthest = math.inf  # the largest of the four nearest so far: no one at or past it is nearer
        for t in range(n_cand):
            j = t if _ALL else cand[t]
            dx = bx[t] - xi
            dy = by[t] - yi
            q2 = dx * dx + dy * dy
            if not _ALL and wide and q2 < reach2 and j > i:  # partners beyond the sensing range
                partners[i, 1 + min(close, room)] = j
                close += 1
            if q2 >= surely_out or j == i:
                continue
            if q2 >= surely_in and not math.sqrt(q2) < rng:  # §4: the range is strict
                continue
            if not _ALL and not wide and q2 < reach2 and j > i:  # a collision partner for the next period
                partners[i, 1 + min(close, room)] = j
                close += 1
            seen += 1
            sum_c += cos_h[j]
            sum_s += sin_h[j]
            if q2 >= farthest:
                continue
            if q2 == 0.0:  # coincident centres: atan2(0, 0) = 0, so β = wrap(−h), as in the reference
                q = _quadrant(fmath.cos(-h[i]), fmath.sin(-h[i]))
            else:
                q = _quadrant(dx * ci + dy * si, dy * ci - dx * si)
            if q2 < best_q[q]:
                best_q[q] = q2
                best_j[q] = j
                farthest = max(max(best_q[0], best_q[1]), max(best_q[2], best_q[3]))
        if not _ALL:
            partners[i, 0] = min(close, room)
            listed = listed and close <= room
        for q in range(4):
            j = best_j[q]
            if j < 0:  # §4: an empty quadrant reads 2.01 and 0
                inputs[i, q] = p[EMPTY] - 1.0
                inputs[i, 4 + q] = 0.0
            else:
                inputs[i, q] = math.sqrt(best_q[q]) - 1.0
                inputs[i, 4 + q] = _wrap(h[j] - h[i]) / math.pi
        phi[i] = math.sqrt(sum_c * sum_c + sum_s * sum_s) / (seen + 1) if seen > 0 else 0.0
        light[i] = _light(grid, cell, ceil, xi, yi)
        inputs[i, 8] = light[i] / 127.5 - 1.0
    return listed


_sense_pairs = njit(cache=True)(specialise(_sense_rows, "_sense_pairs", _ALL=True))
_sense_cells = njit(cache=True)(specialise(_sense_rows, "_sense_cells", _ALL=False))


@njit(cache=True)
def _sense_grid(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, g):
    """`_sense_pairs` through the grid: the robots of each cell get the robots of its 3 × 3 block
    as candidates, merged into one list in increasing index order (once per cell), so the
    numbers are the all-pairs ones; the work is linear in N at a fixed density."""
    n = x.shape[0]
    cx, cy, order, start, rows, cand, buf = g.cx, g.cy, g.order, g.start, g.rows, g.cand, g.buf
    bits, done, bx, by = g.bits, g.done, g.bx, g.by
    mask = g.fill.shape[0] - 1
    _bin(x, y, max(p[RANGE], _reach(p)) * (1.0 + 1e-6), g)  # cells a little wider than either radius
    for i in range(n):
        done[i] = False
    listed = True
    for i0 in range(n):
        if done[i0]:
            continue
        a = cx[i0]
        b = cy[i0]
        # the robots of the 9 cells, in increasing index order: marked in a bitmap of the index
        # range they span, then read off word by word (cheaper than merging 9 sorted runs)
        low = n
        high = -1
        m = 0
        for da in range(-1, 2):
            for db in range(-1, 2):
                k = _bucket(a + da, b + db, mask)
                for t in range(start[k], start[k + 1]):
                    j = order[t]
                    if cx[j] == a + da and cy[j] == b + db:
                        buf[m] = j
                        m += 1
                        low = min(low, j)
                        high = max(high, j)
        first = low >> 6
        words = (high >> 6) - first + 1 if m > 0 else 0
        for w in range(words):
            bits[w] = 0
        for t in range(m):
            j = buf[t] - (first << 6)
            bits[j >> 6] |= np.uint64(1) << np.uint64(j & 63)
        m = 0
        for w in range(words):
            word = bits[w]
            while word != 0:
                lowest = word & (~word + np.uint64(1))  # the lowest set bit
                cand[m] = ((first + w) << 6) + _bit_index(lowest)
                m += 1
                word ^= lowest
        n_rows = 0
        k = g.key[i0]
        for t in range(start[k], start[k + 1]):
            j = order[t]
            if cx[j] == a and cy[j] == b:
                rows[n_rows] = j
                n_rows += 1
                done[j] = True
        for t in range(m):  # the block's positions side by side, for the distance loop
            bx[t] = x[cand[t]]
            by[t] = y[cand[t]]
        fits = _sense_cells(
            rows, n_rows, cand, m, bx, by, x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, g.partners
        )
        listed = listed and fits
    return listed


@njit(cache=True, inline="always")
def _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, g, gridded):
    """§4 inputs, §1 light and §6 φ of every robot for the current state; cos_h, sin_h hold cos h, sin h.

    All pairs, or through the grid (`gridded`): the same numbers either way. Through the grid it
    also lists the collision partners and returns whether the lists hold (see `_collide_listed`).
    """
    if gridded:
        for i in range(x.shape[0]):
            g.moved[i] = 0.0
        return _sense_grid(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, g)
    n = x.shape[0]
    _sense_pairs(g.rows, n, g.cand, n, x, y, x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, g.partners)
    return False


@njit(cache=True)
def _wheels(out, p, u, omega):
    """§3: the controller's outputs (v, w) → wheel speeds, clipped, → forward speed u and turn rate ω."""
    for i in range(out.shape[0]):
        u0 = p[SPEED_OFFSET] + p[SPEED_SCALE] * out[i, 0]
        om = p[TURN_SCALE] * out[i, 1]
        half = om * p[AXLE] / 2.0
        vmax = p[WHEEL_MAX]
        vl = min(max(u0 - half, -vmax), vmax)
        vr = min(max(u0 + half, -vmax), vmax)
        u[i] = (vl + vr) / 2.0
        omega[i] = (vr - vl) / p[AXLE]


@njit(cache=True)
def _arcs(x, y, h, u, omega, dt, cos_h, sin_h, moved):
    """§3: one exact unicycle arc per robot; cos_h, sin_h hold cos h, sin h before and after.

    The arc needs sin and cos of the new heading; they are kept for the next arc and the next
    sensing wherever wrapping leaves the heading as it is (nearly always), so each heading's
    sine and cosine are computed once. `moved` gains each robot's path length |u|·dt, a bound on
    how far it went (the collision lists' test).
    """
    for i in range(x.shape[0]):
        nh = h[i] + omega[i] * dt
        c = cos_h[i]
        s = sin_h[i]
        sn, cn = fmath.sincos(nh)
        if abs(omega[i]) >= 1e-9:
            x[i] = x[i] + u[i] / omega[i] * (sn - s)
            y[i] = y[i] + -u[i] / omega[i] * (cn - c)
        else:
            x[i] = x[i] + u[i] * c * dt
            y[i] = y[i] + u[i] * s * dt
        moved[i] += abs(u[i]) * dt
        wrapped = _wrap(nh)
        h[i] = wrapped
        if wrapped == nh:
            cos_h[i] = cn
            sin_h[i] = sn
        else:
            sin_h[i], cos_h[i] = fmath.sincos(wrapped)


@njit(cache=True, inline="always")
def _overlap(dx, dy, contact, contact2):
    """§3: how far to push each of two robots whose centres differ by (dx, dy), and along which
    unit vector; 0 if they do not overlap (scalars only: it runs for every pair)."""
    q = dx * dx + dy * dy
    if q >= contact2:
        return 0.0, 0.0, 0.0
    d = math.sqrt(q)
    if not d < contact:
        return 0.0, 0.0, 0.0
    if d > 0.0:
        return 0.5 * (contact - d), dx / d, dy / d
    return 0.5 * (contact - d), 1.0, 0.0  # §3: coincident centres separate along +x


_LISTED = True  # each compiled copy of `_pass` reads its own (see below)


def _pass(x, y, contact, partners, moved):
    """§3: one collision pass over pairs i < j in index order, each overlap split half-half.

    Compiled twice: `_collide` visits all pairs (`partners`, `moved` unused), `_collide_lists`
    only the partners the last sensing listed (row i: partners[i, 1:1 + partners[i, 0]], in
    increasing index order), adding every push to `moved`; it returns the largest `moved`.
    """
    n = x.shape[0]
    contact2 = contact * contact * (1.0 + 1e-9)
    most = 0.0
    for i in range(n - 1):
        for t in range(partners[i, 0] if _LISTED else n - 1 - i):
            j = partners[i, 1 + t] if _LISTED else i + 1 + t
            dx = x[j] - x[i]
            if abs(dx) >= contact:
                continue
            push, nx, ny = _overlap(dx, y[j] - y[i], contact, contact2)
            if push > 0.0:
                x[i] -= push * nx
                y[i] -= push * ny
                x[j] += push * nx
                y[j] += push * ny
                if _LISTED:
                    moved[i] += push
                    moved[j] += push
                    most = max(most, moved[i], moved[j])
    return most


_collide = njit(cache=True)(specialise(_pass, "_collide", _LISTED=False))
_collide_lists = njit(cache=True)(specialise(_pass, "_collide_lists", _LISTED=True))


@njit(cache=True)
def _collide_listed(x, y, contact, partners, moved, x0, y0, limit):
    """`_collide` over the partners the last sensing listed: the same pushes in the same order.

    Row i visits its listed partners j > i in increasing index order, at their current
    positions, as the all-pairs pass does. A pair off the lists started at least contact + slack
    apart, so it cannot overlap while no robot has moved `limit` = slack / 4 in all (arcs and
    pushes, in `moved`); should one reach that by the end of the pass, the pass is undone and
    run over all pairs, so the result is always the all-pairs one. Returns whether the lists
    still hold.
    """
    n = x.shape[0]
    most = 0.0
    for i in range(n):
        x0[i] = x[i]
        y0[i] = y[i]
        most = max(most, moved[i])
    if max(most, _collide_lists(x, y, contact, partners, moved)) < limit:
        return True
    for i in range(n):  # a pair off the lists may have closed in: the pass over all pairs instead
        x[i] = x0[i]
        y[i] = y0[i]
    _collide(x, y, contact, partners, moved)
    return False


@njit(cache=True)
def _record(e, frame, x, y, h, network, light, tr):
    """One trace frame of episode e: the state and each robot's network and light."""
    for i in range(x.shape[0]):
        tr.pos[e, frame, i, 0] = x[i]
        tr.pos[e, frame, i, 1] = y[i]
        tr.head[e, frame, i] = h[i]
        tr.network[e, frame, i] = network[i]
        tr.light[e, frame, i] = light[i]


def _episode(e, ctrl, world, st, sw, tr, out, t0, t1):
    """Control periods t0 … t1 − 1 of episode e, from and back into its state `st`.

    The state after a chunk is exactly the state the one-call loop would hold at t1: positions,
    headings, expressed networks and the running sums of §6, and the chunk's last sensing (§4
    inputs, §1 light, §6 φ of the state after the last move: what step t1 starts from, and what the
    step API hands out), with cos h and sin h. A chunk starts from that sensing where `st.sensed[e]`
    says it holds (the numbers a new sensing would give: it is a function of x, y, h only; the arcs
    leave cos_h, sin_h exactly cos h, sin h); through the grid it senses anew, since the sensing
    also lists the collision partners the moves read.
    """
    n = st.x.shape[1]
    k = st.g_steps.shape[1]
    n_steps = world.n_steps
    grid = world.grid
    cell = world.cell
    ceil = world.light_ceil
    p = world.robot
    adaptive = sw.period > 0
    x = st.x[e]
    y = st.y[e]
    h = st.h[e]
    network = st.network[e]
    inputs = st.inputs[e]
    outputs = np.empty((n, 2))
    work = _WORK(world.hidden)  # the kind's scratch, once per episode
    light = st.light[e]
    phi = st.phi[e]
    cos_h = st.cos_h[e]  # cos h, sin h: the arcs keep them (`_arcs`), and the state carries them
    sin_h = st.sin_h[e]
    u = np.empty(n)
    omega = np.empty(n)
    cells = new_grid(n)
    gridded = n >= world.grid_from
    partners, moved, x0, y0 = cells.partners, cells.moved, cells.x0, cells.y0
    limit = 0.25 * _slack(p)
    g_light = np.zeros(k)
    g_phi = np.zeros(k)
    g_count = np.zeros(k, dtype=np.int64)
    substeps = int(p[SUBSTEPS])
    dt = p[CONTROL_DT] / substeps
    contact = 2.0 * p[RADIUS]
    light_acc = st.acc[e, 0]
    phi_acc = st.acc[e, 1]
    listed = False  # all-pairs collisions until a sensing through the grid lists the partners
    if gridded or not st.sensed[e]:
        for i in range(n):
            sin_h[i], cos_h[i] = fmath.sincos(h[i])
        listed = _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, cells, gridded)
        st.sensed[e] = True
    frame = 0
    if tr.every > 0:
        if t0 == 0:
            _record(e, 0, x, y, h, network, light, tr)
        frame = 1 + t0 // tr.every
    for t in range(t0, t1):
        if adaptive and t % sw.period == 0:
            express(sw, e, t // sw.period, light, network)
        _ACT(ctrl, e, inputs, network, outputs, work)
        _wheels(outputs, p, u, omega)
        for _ in range(substeps):  # §3: the arcs, then one collision pass
            _arcs(x, y, h, u, omega, dt, cos_h, sin_h, moved)
            if listed:  # through the partners the grid listed, while the lists hold
                listed = _collide_listed(x, y, contact, partners, moved, x0, y0, limit)
            else:
                _collide(x, y, contact, partners, moved)
        listed = _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, cells, gridded)
        # §6 metrics of the state after the move, swarm and per group
        l_t, phi_t = period_metrics(e, t, light, phi, network, g_light, g_phi, g_count, st, tr)
        if _STATS_ON:  # the statistics the fitness reads (docs/tasks.md); none on the paper's path
            _STATS(st.stats[e], world.stat_c, world.stat_c_at, world.stat_acc_at, t, x, y, h, network, light, phi)
        light_acc += l_t
        phi_acc += phi_t
        if tr.every > 0 and (t + 1) % tr.every == 0:
            _record(e, frame, x, y, h, network, light, tr)
            frame += 1
    st.acc[e, 0] = light_acc
    st.acc[e, 1] = phi_acc
    if t1 == n_steps:
        out.light[e] = light_acc / n_steps
        out.order[e] = phi_acc / n_steps
        for g in range(k):
            steps = st.g_steps[e, g]
            out.group_light[e, g] = st.g_acc[e, g, 0] / steps if steps > 0 else np.nan
            out.group_order[e, g] = st.g_acc[e, g, 1] / steps if steps > 0 else np.nan


# each kind's copies of `_episode` and `_run_kernel` read their own `_ACT` and `_WORK` (the kind's
# act step and scratch) and `_EPISODE` (the kind's `_episode`), and `_STATS` (the statistics'
# `add`s in a chain, `_STATS_ON` whether there are any): see `kernel_for`
_ACT = _WORK = _EPISODE = _BLOCK = _STATS = None
_STATS_ON = False
_LANES = 4  # `lanes.LANES`, read here as a constant
_LANED_PATH = True  # which of the two paths a copy of `_run_kernel` is (see `Kernel`)


def _run_kernel(ctrl, world, st, sw, tr, out, t0, t1):
    """Advance E episodes from control period t0 to t1 (≤ T); the §6 means land in `out` at t1 = T.

    `_ACT(ctrl, e, inputs, network, outputs, work)` is the controller kind's step (`ControllerKind`),
    `ctrl` the arrays it reads. State `st` (a `State`), updated in place: x, y, h (E, N) positions
    and headings, network (E, N) the network each robot expresses, acc (E, 2) running sums of l_t
    and Φ_t, g_acc (E, K, 2) and g_steps (E, K) the per-group sums and their step counts, inputs
    (E, N, 9), light, phi, cos_h, sin_h (E, N) the last sensing and sensed (E,) whether it holds.
    Start from the spawn, network = each robot's group (§5), zeros, nothing sensed
    (`spawned_state`). `sw.period` > 0 switches on the adaptive controller with `sw.draws`
    (E, updates, N). `tr.every` > 0 fills the trace (E, frames, N, …)
    and tr.lt, tr.phi (E, T, K + 1). `out` (a `Means`): light, order (E,), group_light, group_order (E, K).
    """
    n_ep = st.x.shape[0]
    if _LANED_PATH:  # all pairs: blocks of episodes in lanes
        for b in prange((n_ep + _LANES - 1) // _LANES):
            _BLOCK(b, ctrl, world, st, sw, tr, out, t0, t1)
    else:  # the grid (its candidates differ per episode), or the scalar kernel asked for
        for e in prange(n_ep):
            _EPISODE(e, ctrl, world, st, sw, tr, out, t0, t1)


class Kernel:
    """A controller kind's kernel: `kernel(ctrl, world, st, sw, tr, out, t0, t1)` (`_run_kernel`).

    Two compiled copies of `_run_kernel`, each compiled at its first call: blocks of episodes in
    lanes (all pairs, `world.laned`) and one episode at a time (the grid, or the scalar kernel
    asked for). A run of the paper's swarms compiles only the first; the two together took 2.4×
    one copy's compile time from an empty cache (docs/performance.md, "Lanes").
    """

    def __init__(self, laned, scalar):
        self.laned = laned
        self.scalar = scalar

    def __call__(self, ctrl, world, st, sw, tr, out, t0, t1):
        path = self.laned if world.laned and st.x.shape[1] < world.grid_from else self.scalar
        return path(ctrl, world, st, sw, tr, out, t0, t1)


# ---- one compiled kernel per controller kind, and its cache --------------------------------------
# Each kind gets its own copies of `_episode` and `_run_kernel`, which call the kind's act step as a
# global: numba then compiles the step into the kernel (no call through a pointer), and the cache is
# keyed by plain array types, not by a function object (a function passed as an argument never
# matches across processes, and passing one on as a value makes numba refuse to cache). numba
# stamps a cached function with its own source file only, so an edited reservoir.py would leave
# the old network in a kernel loaded from the cache: the kernel's cache is stamped with every source
# compiled into it (this file, the controller kinds, the sensors). A kind defined outside the
# package (a script, a test) is compiled once per process, never cached, since its source is not
# among them.
_SOURCES = (
    *sorted(Path(statistics.__file__).parent.glob("*.py")),
    Path(__file__),
    Path(__file__).with_name("lanes.py"),
    Path(__file__).with_name("lanes_light.py"),
    Path(__file__).with_name("lanes_motion.py"),
    Path(__file__).with_name("rules.py"),
    Path(__file__).parent.parent / "simd.py",
    Path(__file__).parent.parent / "fmath.py",
    Path(sensors.__file__),
    *sorted(Path(controllers.__file__).parent.glob("*.py")),
)


def _sources_stamp() -> str:
    digest = hashlib.sha256()
    for path in _SOURCES:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _stamped(locator: type) -> type:
    return type(f"Stamped{locator.__name__}", (locator,), {"get_source_stamp": lambda self: _sources_stamp()})


class _KernelCacheImpl(caching.CompileResultCacheImpl):
    _locator_classes = [_stamped(c) for c in caching.CompileResultCacheImpl._locator_classes]


class _KernelCache(caching.FunctionCache):
    _impl_class = _KernelCacheImpl


_kernels: dict[tuple, tuple] = {}  # (kind name, statistics' names) → (the functions compiled in, its kernel)
_kernels_lock = threading.Lock()  # concurrent runs ask for the same kernel


def kernel_for(kind, stats=()):
    """The compiled kernel of a controller kind running the statistics `stats` (`Statistic`s, in
    their layout's order; none for the paper's fitness): `kernel(ctrl, world, st, sw, tr, out, t0, t1)`."""
    stats = tuple(stats)
    key = (kind.name, tuple(s.name for s in stats))
    compiled_in = (kind.act, *(s.add for s in stats))
    with _kernels_lock:
        known = _kernels.get(key)
        if known is None or any(a is not b for a, b in zip(known[0], compiled_in, strict=True)):
            known = _kernels[key] = (compiled_in, _new_kernel(kind, stats))
        return known[1]


def _stat_link(acc, c, c_at, acc_at, t, x, y, h, network, light, phi):
    """Statistic `_AT`'s `add` on its own constants and accumulator, then the rest of the chain."""
    _ADD(acc[acc_at[_AT] : acc_at[_AT + 1]], c[c_at[_AT] : c_at[_AT + 1]], t, x, y, h, network, light, phi)
    _NEXT(acc, c, c_at, acc_at, t, x, y, h, network, light, phi)


_ADD = _NEXT = None
_AT = 0


@njit(cache=True)
def _no_stats(acc, c, c_at, acc_at, t, x, y, h, network, light, phi):
    """The end of a chain of statistics (and the whole of it when a fitness reads none)."""


def _stats_chain(stats, suffix: str):
    """One numba function calling each statistic's `add` in turn (compiled into the kernel)."""
    chain = _no_stats
    for i in reversed(range(len(stats))):
        link = specialise(_stat_link, f"_stats_{suffix}_{i}", _ADD=stats[i].add, _AT=i, _NEXT=chain)
        chain = njit(link)
    return chain


# ---- the step API's act (`hetswarm.sim.step`): the outputs come from outside ----------------------
# Not a controller kind (it has no genome and no NumPy forward pass, so it is not in the registry):
# the kernel of these two functions is `_episode` once more, its act copying in the caller's (v, w).
@njit(cache=True)
def _given_act(arrays, e, inputs, network, out, work):
    """§3: the outputs (v, w) of episode e as the caller gave them, arrays[0] (E, N, 2), checked before."""
    given = arrays[0]
    for i in range(out.shape[0]):
        out[i, 0] = given[e, i, 0]
        out[i, 1] = given[e, i, 1]


@njit(cache=True)
def _no_work(hidden):
    return np.empty(0)


GIVEN_ACTIONS = SimpleNamespace(name="given-actions", act=_given_act, work=_no_work)


def step_kernel(stats=()):
    """The kernel whose outputs (v, w) come from `ctrl = (actions,)`, actions (E, N, 2) (the step API),
    running the statistics `stats`."""
    return kernel_for(GIVEN_ACTIONS, stats)


def _ours(function) -> bool:
    """Whether a numba function is hetswarm's own (its source among `_SOURCES`: the kernel may be cached)."""
    return (getattr(getattr(function, "py_func", None), "__module__", None) or "").startswith("hetswarm.")


def _new_kernel(kind, stats=()):
    cached = _ours(kind.act) and all(_ours(s.add) for s in stats)
    suffix = re.sub(r"\W", "_", kind.name + "".join(f"__{s.name}" for s in stats))
    chain = _stats_chain(stats, suffix)
    on = bool(stats)
    episode = njit(
        specialise(_episode, f"_episode_{suffix}", _ACT=kind.act, _WORK=kind.work, _STATS=chain, _STATS_ON=on)
    )  # compiled into the kernel
    laned_act = getattr(kind, "act_lanes", None)
    block = njit(
        specialise(
            lanes._block,
            f"_block_{suffix}",
            _ACT=kind.act,
            _WORK=kind.work,
            _ACT_LANES=laned_act or lanes.no_act_lanes,
            _LANED_ACT=laned_act is not None,
            _STATS=chain,
            _STATS_ON=on,
        )
    )
    paths = []
    for laned in (True, False):
        copy = specialise(
            _run_kernel,
            f"run_kernel_{suffix}_{'lanes' if laned else 'scalar'}",
            _EPISODE=episode,
            _BLOCK=block,
            _LANES=lanes.LANES,
            _LANED_PATH=laned,
        )
        path = njit(parallel=True, cache=cached)(copy)
        if cached:
            path._cache = _KernelCache(copy)  # as `cache=True` sets it up, with the stamp above
        paths.append(path)
    return Kernel(*paths)


@njit(cache=True)
def _sense_once(x, y, h, grid, cell, ceil, p, grid_from):
    n = x.shape[0]
    inputs = np.empty((n, N_INPUTS))
    light = np.empty(n)
    phi = np.empty(n)
    cos_h = np.empty(n)
    sin_h = np.empty(n)
    for i in range(n):
        sin_h[i], cos_h[i] = fmath.sincos(h[i])
    _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, new_grid(n), n >= grid_from)
    return inputs, light, phi


def grid_from(neighbours: str) -> int:
    """The swarm size from which the kernel uses its grid, for a `neighbours` choice."""
    if neighbours not in NEIGHBOURS:
        raise UserError(f"unknown neighbour search {neighbours!r}; valid: {', '.join(NEIGHBOURS)}")
    return {"auto": GRID_FROM, "grid": 0, "all-pairs": np.iinfo(np.int64).max}[neighbours]


def sense(positions, headings, arena, params, light_ceil: bool = False, neighbours: str = "auto"):
    """The kernel's (N, 9) inputs, (N,) light and (N,) φ for one swarm state (for tests and checks)."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    return _sense_once(
        pos[:, 0].copy(),
        pos[:, 1].copy(),
        np.ascontiguousarray(headings, dtype=np.float64),
        np.ascontiguousarray(arena.grid, dtype=np.float64),
        float(arena.cell),
        bool(light_ceil),
        robot_vector(params),
        grid_from(neighbours),
    )
