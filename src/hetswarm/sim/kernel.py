"""The fast numba kernel: a whole batch of episodes, parallel over episodes (SPEC §3–§6).

Sense → act → move → metrics are fused in one time loop without allocation. Sensing after a
move serves twice: it gives the metrics of step t and the inputs of step t + 1. Every
floating-point expression mirrors `hetswarm.model` so that trajectories agree to rounding.

The kernel's arguments are records (named tuples of arrays), one per concern, so that a new
controller, fitness or trace array changes one record, not every signature:

- `ctrl`: the arrays the controller kind's numba step reads (`ControllerKind`; one kernel per kind);
- `World`: the arena's light grid, its cell and lookup rule, the robot constants, T and the networks' hidden units;
- `State`: what an episode carries between chunks (positions, headings, networks, running sums);
- `Switching`: the adaptive controller of §8.4 (period 0: off);
- `Trace`: the frames and per-period metrics of §6 (every 0: off);
- `Means`: the outputs, the §6 means that `hetswarm.model.fitness` turns into fitness.
"""

from __future__ import annotations

import hashlib
import math
import re
import threading
import types
from collections import namedtuple
from pathlib import Path

import numpy as np
from numba import njit, prange
from numba.core import caching

from hetswarm.model import controllers, sensors
from hetswarm.model.sensors import N_INPUTS

# indices into the robot-parameter vector built by `robot_vector`
RADIUS, AXLE, WHEEL_MAX, SPEED_OFFSET, SPEED_SCALE, TURN_SCALE, CONTROL_DT, SUBSTEPS, RANGE, EMPTY = range(10)

World = namedtuple("World", "grid cell light_ceil robot n_steps hidden")
State = namedtuple("State", "x y h network acc g_acc g_steps")
Switching = namedtuple("Switching", "thresholds p_green period draws")
Trace = namedtuple("Trace", "every pos head network light lt phi")
Means = namedtuple("Means", "light order group_light group_order")


def spawned_state(pos0: np.ndarray, head0: np.ndarray, groups: np.ndarray, n_groups: int) -> State:
    """The `State` of E episodes at their spawn: positions (E, N, 2), headings (E, N), each robot
    expressing its own group's network (§5), running sums at zero."""
    e = pos0.shape[0]
    return State(
        pos0[:, :, 0].copy(),
        pos0[:, :, 1].copy(),
        np.array(head0, dtype=np.float64),
        np.repeat(np.asarray(groups, dtype=np.int64)[None], e, axis=0),
        np.zeros((e, 2)),
        np.zeros((e, n_groups, 2)),
        np.zeros((e, n_groups), dtype=np.int64),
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


@njit(cache=True, inline="always")
def _wrap(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@njit(cache=True)
def _light(grid, cell, ceil, x, y):
    if ceil:  # the released code's lookup: ceil, and an index outside the grid is 0 (fidelity)
        c = np.ceil(x / cell)  # a float: far outside it stays comparable, never an overflowing int
        r = np.ceil(y / cell)
        if not (c >= 0.0 and c < grid.shape[1]):
            c = 0.0
        if not (r >= 0.0 and r < grid.shape[0]):
            r = 0.0
        return grid[int(r), int(c)]
    c = math.floor(x / cell)  # §1: floor; 0 outside the arena
    r = math.floor(y / cell)
    if c < 0 or r < 0 or c >= grid.shape[1] or r >= grid.shape[0]:
        return 0.0
    return grid[int(r), int(c)]


@njit(cache=True, inline="always")
def _quadrant(fx, fy):
    """§4 quadrant of a neighbour at (fx, fy) in my frame (x ahead, y to my left), without atan2.

    Same cut as the bearing β = atan2(fy, fx): front [−π/4, π/4) = 0, left [π/4, 3π/4) = 1,
    back = 2, right [−3π/4, −π/4) = 3. `below` is the side of the line y = x that holds front
    and right, `above` the side of y = −x that holds front and left; each ray of a diagonal
    goes to the quadrant whose interval starts there. Branch-free: the bearings are random.
    """
    below = (fy < fx) | ((fy == fx) & (fx < 0.0))
    above = (fy > -fx) | ((fy == -fx) & (fx > 0.0))
    return np.int64(below) * (3 - 3 * np.int64(above)) + (1 - np.int64(below)) * (2 - np.int64(above))


@njit(cache=True)
def _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, best_q, best_j, sum_c, sum_s, seen):
    """§4 inputs, §1 light and §6 φ of every robot for the current state.

    One pass over pairs i < j serves both robots of a pair; robot i meets its neighbours in
    increasing index order either way (j < i from earlier rows, then j > i), so a strict
    comparison keeps the lower index on ties. Nearest is found on squared distance, which
    orders like the distance; sqrt is taken only where it decides the range or is read.
    """
    n = x.shape[0]
    rng = p[RANGE]
    surely_in = rng * rng * (1.0 - 1e-9)
    surely_out = rng * rng * (1.0 + 1e-9)
    for i in range(n):
        cos_h[i] = math.cos(h[i])
        sin_h[i] = math.sin(h[i])
        sum_c[i] = cos_h[i]
        sum_s[i] = sin_h[i]
        seen[i] = 0
        for q in range(4):
            best_q[i, q] = math.inf
            best_j[i, q] = -1
    for i in range(n - 1):
        xi = x[i]
        yi = y[i]
        ci = cos_h[i]
        si = sin_h[i]
        for j in range(i + 1, n):
            dx = x[j] - xi
            dy = y[j] - yi
            q2 = dx * dx + dy * dy
            if q2 >= surely_out:
                continue
            if q2 >= surely_in and not math.sqrt(q2) < rng:  # §4: the range is strict
                continue
            seen[i] += 1
            seen[j] += 1
            sum_c[i] += cos_h[j]
            sum_s[i] += sin_h[j]
            sum_c[j] += ci
            sum_s[j] += si
            if q2 == 0.0:  # coincident centres: atan2(0, 0) = 0, so β = wrap(−h), as in the reference
                qi = _quadrant(math.cos(-h[i]), math.sin(-h[i]))
            else:
                qi = _quadrant(dx * ci + dy * si, dy * ci - dx * si)
            if q2 < best_q[i, qi]:
                best_q[i, qi] = q2
                best_j[i, qi] = j
            cj = cos_h[j]
            sj = sin_h[j]
            if q2 == 0.0:
                qj = _quadrant(math.cos(-h[j]), math.sin(-h[j]))
            else:
                qj = _quadrant(-dx * cj - dy * sj, dx * sj - dy * cj)
            if q2 < best_q[j, qj]:
                best_q[j, qj] = q2
                best_j[j, qj] = i
    for i in range(n):
        for q in range(4):
            j = best_j[i, q]
            if j < 0:  # §4: an empty quadrant reads 2.01 and 0
                inputs[i, q] = p[EMPTY] - 1.0
                inputs[i, 4 + q] = 0.0
            else:
                inputs[i, q] = math.sqrt(best_q[i, q]) - 1.0
                inputs[i, 4 + q] = _wrap(h[j] - h[i]) / math.pi
        light[i] = _light(grid, cell, ceil, x[i], y[i])
        inputs[i, 8] = light[i] / 127.5 - 1.0
        phi[i] = math.sqrt(sum_c[i] * sum_c[i] + sum_s[i] * sum_s[i]) / (seen[i] + 1) if seen[i] > 0 else 0.0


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
def _move(x, y, h, u, omega, dt, contact, cos_h, sin_h, sensed):
    """§3: one exact unicycle arc per robot, then one collision pass over pairs i < j.

    `sensed`: cos_h, sin_h still hold cos and sin of h (true right after sensing).
    """
    n = x.shape[0]
    for i in range(n):
        nh = h[i] + omega[i] * dt
        c = cos_h[i] if sensed else math.cos(h[i])
        s = sin_h[i] if sensed else math.sin(h[i])
        if abs(omega[i]) >= 1e-9:
            x[i] = x[i] + u[i] / omega[i] * (math.sin(nh) - s)
            y[i] = y[i] + -u[i] / omega[i] * (math.cos(nh) - c)
        else:
            x[i] = x[i] + u[i] * c * dt
            y[i] = y[i] + u[i] * s * dt
        h[i] = _wrap(nh)
    contact2 = contact * contact * (1.0 + 1e-9)
    for i in range(n - 1):
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            if abs(dx) >= contact:
                continue
            dy = y[j] - y[i]
            q = dx * dx + dy * dy
            if q >= contact2:
                continue
            d = math.sqrt(q)
            if not d < contact:
                continue
            if d > 0.0:
                nx = dx / d
                ny = dy / d
            else:  # §3: coincident centres separate along +x
                nx = 1.0
                ny = 0.0
            push = 0.5 * (contact - d)
            x[i] -= push * nx
            y[i] -= push * ny
            x[j] += push * nx
            y[j] += push * ny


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
    headings, expressed networks and the running sums of §6. The inputs of step t0 are sensed
    anew from that state, which gives the very numbers the previous chunk's last sensing gave.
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
    inputs = np.empty((n, N_INPUTS))
    outputs = np.empty((n, 2))
    work = _WORK(world.hidden)  # the kind's scratch, once per episode
    light = np.empty(n)
    phi = np.empty(n)
    cos_h = np.empty(n)
    sin_h = np.empty(n)
    u = np.empty(n)
    omega = np.empty(n)
    best_q = np.empty((n, 4))
    best_j = np.empty((n, 4), dtype=np.int64)
    sum_c = np.empty(n)
    sum_s = np.empty(n)
    seen = np.empty(n, dtype=np.int64)
    g_light = np.zeros(k)
    g_phi = np.zeros(k)
    g_count = np.zeros(k, dtype=np.int64)
    substeps = int(p[SUBSTEPS])
    dt = p[CONTROL_DT] / substeps
    contact = 2.0 * p[RADIUS]
    light_acc = st.acc[e, 0]
    phi_acc = st.acc[e, 1]
    _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, best_q, best_j, sum_c, sum_s, seen)
    frame = 0
    if tr.every > 0:
        if t0 == 0:
            _record(e, 0, x, y, h, network, light, tr)
        frame = 1 + t0 // tr.every
    for t in range(t0, t1):
        if adaptive and t % sw.period == 0:
            row = t // sw.period
            for i in range(n):  # §8.4: express group 0's network with P_green(ℓ)
                band = 0
                for b in range(sw.thresholds.shape[0]):
                    if light[i] <= sw.thresholds[b]:
                        band += 1
                network[i] = 0 if sw.draws[e, row, i] < sw.p_green[band] else 1
        _ACT(ctrl, e, inputs, network, outputs, work)
        _wheels(outputs, p, u, omega)
        for sub in range(substeps):
            _move(x, y, h, u, omega, dt, contact, cos_h, sin_h, sub == 0)
        _sense(x, y, h, grid, cell, ceil, p, inputs, light, phi, cos_h, sin_h, best_q, best_j, sum_c, sum_s, seen)
        # §6 metrics of the state after the move, swarm and per group
        s_light = 0.0
        s_phi = 0.0
        for g in range(k):
            g_light[g] = 0.0
            g_phi[g] = 0.0
            g_count[g] = 0
        for i in range(n):
            s_light += light[i]
            s_phi += phi[i]
            g = network[i]
            g_light[g] += light[i]
            g_phi[g] += phi[i]
            g_count[g] += 1
        l_t = s_light / n
        phi_t = s_phi / n
        light_acc += l_t
        phi_acc += phi_t
        for g in range(k):
            if g_count[g] > 0:
                st.g_acc[e, g, 0] += g_light[g] / g_count[g]
                st.g_acc[e, g, 1] += g_phi[g] / g_count[g]
                st.g_steps[e, g] += 1
        if tr.every > 0:
            tr.lt[e, t, 0] = l_t
            tr.phi[e, t, 0] = phi_t
            for g in range(k):
                tr.lt[e, t, 1 + g] = g_light[g] / g_count[g] if g_count[g] > 0 else np.nan
                tr.phi[e, t, 1 + g] = g_phi[g] / g_count[g] if g_count[g] > 0 else np.nan
            if (t + 1) % tr.every == 0:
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
# act step and scratch) and `_EPISODE` (the kind's `_episode`): see `kernel_for`
_ACT = _WORK = _EPISODE = None


def _run_kernel(ctrl, world, st, sw, tr, out, t0, t1):
    """Advance E episodes from control period t0 to t1 (≤ T); the §6 means land in `out` at t1 = T.

    `_ACT(ctrl, e, inputs, network, outputs, work)` is the controller kind's step (`ControllerKind`),
    `ctrl` the arrays it reads. State `st` (a `State`), updated in place: x, y, h (E, N) positions
    and headings, network (E, N) the network each robot expresses, acc (E, 2) running sums of l_t
    and Φ_t, g_acc (E, K, 2) and g_steps (E, K) the per-group sums and their step counts. Start from
    the spawn, network = each robot's group (§5), zeros. `sw.period` > 0 switches on the adaptive
    controller with `sw.draws` (E, updates, N). `tr.every` > 0 fills the trace (E, frames, N, …)
    and tr.lt, tr.phi (E, T, K + 1). `out` (a `Means`): light, order (E,), group_light, group_order (E, K).
    """
    for e in prange(st.x.shape[0]):
        _EPISODE(e, ctrl, world, st, sw, tr, out, t0, t1)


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
_SOURCES = (Path(__file__), Path(sensors.__file__), *sorted(Path(controllers.__file__).parent.glob("*.py")))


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


_kernels: dict[str, tuple] = {}  # kind name → (its act step, its kernel)
_kernels_lock = threading.Lock()  # concurrent runs ask for the same kernel


def _copy(function, name: str, **names):
    """`function` under another name, reading `names` as globals (its own copy of the module's)."""
    copy = types.FunctionType(function.__code__, {**globals(), **names}, name)
    copy.__qualname__, copy.__doc__ = name, function.__doc__
    return copy


def kernel_for(kind):
    """The compiled kernel of a controller kind: `kernel(ctrl, world, st, sw, tr, out, t0, t1)`."""
    with _kernels_lock:
        known = _kernels.get(kind.name)
        if known is None or known[0] is not kind.act:
            known = _kernels[kind.name] = (kind.act, _new_kernel(kind))
        return known[1]


def _new_kernel(kind):
    cached = (getattr(getattr(kind.act, "py_func", None), "__module__", None) or "").startswith("hetswarm.")
    suffix = re.sub(r"\W", "_", kind.name)
    episode = njit(_copy(_episode, f"_episode_{suffix}", _ACT=kind.act, _WORK=kind.work))  # compiled into the kernel
    copy = _copy(_run_kernel, f"run_kernel_{suffix}", _EPISODE=episode)
    kernel = njit(parallel=True, cache=cached)(copy)
    if cached:
        kernel._cache = _KernelCache(copy)  # as `cache=True` sets it up, with the stamp above
    return kernel


@njit(cache=True)
def _sense_once(x, y, h, grid, cell, ceil, p):
    n = x.shape[0]
    inputs = np.empty((n, N_INPUTS))
    light = np.empty(n)
    phi = np.empty(n)
    _sense(
        x,
        y,
        h,
        grid,
        cell,
        ceil,
        p,
        inputs,
        light,
        phi,
        np.empty(n),
        np.empty(n),
        np.empty((n, 4)),
        np.empty((n, 4), dtype=np.int64),
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.int64),
    )
    return inputs, light, phi


def sense(positions, headings, arena, params, light_ceil: bool = False):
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
    )
