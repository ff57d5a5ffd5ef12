"""One frame of a trace, drawn with matplotlib: light field, source, oriented robots (SPEC §6 trace).

`episode_view` checks a trace and cuts out one episode; `FramePainter` draws its frames on an axes
and is shared by the video writer and the snapshot figures. The browser replay (viewer.py) uses
the same `episode_view` and `view_bounds`, so all three show the same picture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.report.style import FIELD_CMAP, GROUP_COLOURS, SWARM_COLOUR

# arrays a picture cannot be drawn without (the rest have defaults, see `episode_view`)
REQUIRED = ("positions", "headings", "time", "groups", "field", "cell")
MIN_RADIUS_PX = 3.5  # a 0.055 m robot is ~1 px in a 30 m arena: drawn at least this big
TRAIL_SECONDS = 10.0  # length of the trails behind the robots, simulated seconds
MAX_TIME = 10 * limits.MAX_DURATION  # seconds: a trace's times beyond this are corrupt, not long


@dataclass(frozen=True)
class EpisodeView:
    """One episode of a trace: positions (S, N, 2), headings (S, N), network (S, N), time (S,), ..."""

    positions: np.ndarray
    headings: np.ndarray
    network: np.ndarray  # the network each robot expresses: its group, or the adaptive choice (§8.4)
    light: np.ndarray | None
    time: np.ndarray
    groups: np.ndarray
    n_groups: int
    adaptive: bool
    field: np.ndarray  # (rows = y, cols = x), 0–255 (§1)
    cell: float
    source: np.ndarray
    sense_range: float
    radius: float
    metric_time: np.ndarray
    swarm_light: np.ndarray | None  # l_t (T,)
    group_light: np.ndarray | None  # (T, K)
    order: np.ndarray | None  # Φ_t (T,)
    group_order: np.ndarray | None  # (T, K)
    arena: str
    fitness: float | None
    episode: int
    n_episodes: int

    @property
    def extent(self) -> tuple[float, float]:
        """Width (x) and height (y) of the arena, metres (§1)."""
        rows, cols = self.field.shape
        return cols * self.cell, rows * self.cell


def _scalar(trace, name, default, cast=float):
    if name not in trace:
        return default
    value = np.asarray(trace[name])
    if value.size != 1:
        raise UserError(f"trace {name!r} must be a single value, got shape {value.shape}")
    try:
        value = cast(value.item())
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"trace {name!r} must be a {cast.__name__}, got {limits.shown(value.item())}") from None
    if cast is float and not np.isfinite(value):
        raise UserError(f"trace {name!r} must be finite, got {value}")
    return value


def _numbers(trace, name, dtype=np.float64) -> np.ndarray:
    """A trace array as numbers of `dtype`; strings, objects or complex values are a UserError."""
    value = np.asarray(trace[name])
    kinds = "biu" if np.issubdtype(dtype, np.integer) else "biuf"
    if value.dtype.kind not in kinds:
        valid = "integers" if kinds == "biu" else "numbers"
        raise UserError(f"trace array {name!r} must hold {valid}, got dtype {value.dtype}")
    return value.astype(dtype)


def _finite(name: str, value: np.ndarray) -> None:
    """§6: a trace holds finite positions, headings and light; NaN or inf would be drawn as nonsense."""
    bad = ~np.isfinite(value)
    if bad.any():
        raise UserError(
            f"trace array {name!r} holds {int(bad.sum()):,} NaN or infinite values; "
            "the trace is corrupt (write it again with `hetswarm simulate --trace`)"
        )


def _metrics(trace, episode: int, n_episodes: int) -> dict:
    """l_t, Φ_t (swarm (T,) and per group (T, K)) and their times of one episode, checked (§6)."""
    out = {}
    for name, key, ndim in (
        ("swarm_light", "swarm_light", 2),
        ("group_light", "group_light", 3),
        ("order", "order", 2),
        ("group_order", "group_order", 3),
    ):
        if name not in trace:
            out[key] = None
            continue
        value = _numbers(trace, name)
        if value.ndim != ndim or value.shape[0] != n_episodes:
            raise UserError(
                f"trace array {name!r} has shape {value.shape}; expected {ndim} axes, "
                f"the first of {n_episodes} episodes"
            )
        value = value[episode]
        top = 255.0 if "light" in name else 1.0  # §6: l_t ∈ [0, 255], Φ_t ∈ [0, 1]
        inside = (value >= 0) & (value <= top * (1 + 1e-5))
        if not np.all(inside | (np.isnan(value) if ndim == 3 else False)):  # NaN only for an empty group
            raise UserError(f"trace array {name!r} holds values outside [0, {top:g}] (or NaN); the trace is corrupt")
        out[key] = value
    lengths = {len(v) for v in out.values() if v is not None}
    dt = _scalar(trace, "dt", 0.1)
    length = max(lengths, default=0)
    out["metric_time"] = (
        _numbers(trace, "metric_time").reshape(-1) if "metric_time" in trace else np.arange(1, length + 1) * dt
    )
    mt = out["metric_time"]
    if not np.all((mt >= 0) & (mt <= MAX_TIME)):  # NaN fails too
        raise UserError(f"trace 'metric_time' must hold seconds in [0, {MAX_TIME:g}]")
    if len(lengths | {len(out["metric_time"])}) > 1:
        raise UserError(
            "trace metrics disagree in length: " + ", ".join(f"{k} {len(v)}" for k, v in out.items() if v is not None)
        )
    return out


def episode_view(trace: dict, episode: int = 0) -> EpisodeView:
    """Check a trace (as `run_batch` or `load_trace` give it) and return one episode of it."""
    try:
        return _episode_view(trace, episode)
    except UserError:
        raise
    except (TypeError, ValueError, IndexError, OverflowError) as exc:  # a shape or type no check above foresaw
        raise UserError(f"the trace is malformed: {limits.shown(str(exc), 200)}") from None


def _episode_view(trace: dict, episode: int) -> EpisodeView:
    missing = [name for name in REQUIRED if name not in trace]
    if missing:
        raise UserError(f"the trace lacks required arrays: {', '.join(missing)}")
    pos = _numbers(trace, "positions")
    if pos.ndim != 4 or pos.shape[-1] != 2:
        raise UserError(f"trace 'positions' must be (episodes, frames, robots, 2), got shape {pos.shape}")
    n_ep, n_frames, n_robots = pos.shape[:3]
    if n_frames < 1 or n_robots < 1:
        raise UserError(f"the trace has {n_frames} frames of {n_robots} robots; need at least one of each")
    if isinstance(episode, bool) or not isinstance(episode, (int, np.integer)) or not 0 <= episode < n_ep:
        raise UserError(f"episode {limits.shown(episode)} is not in the trace; valid: 0 … {n_ep - 1}")
    head = _numbers(trace, "headings")
    time = _numbers(trace, "time")
    groups = _numbers(trace, "groups", np.int64)
    field = _numbers(trace, "field")
    if head.shape != pos.shape[:3] or time.shape != (n_frames,) or groups.shape != (n_robots,):
        raise UserError(
            f"trace arrays disagree: positions {pos.shape}, headings {head.shape}, "
            f"time {time.shape}, groups {groups.shape}"
        )
    if field.ndim != 2 or min(field.shape) < 1:
        raise UserError(f"trace 'field' must be a 2-D grid, got shape {field.shape}")
    network = _numbers(trace, "network", np.int64) if "network" in trace else np.broadcast_to(groups, pos.shape[:3])
    if network.shape != pos.shape[:3]:
        raise UserError(f"trace 'network' has shape {network.shape}; expected {pos.shape[:3]}")
    light = _numbers(trace, "light") if "light" in trace else None
    if light is not None and light.shape != pos.shape[:3]:
        raise UserError(f"trace 'light' has shape {light.shape}; expected {pos.shape[:3]}")
    for name, value in (("positions", pos[episode]), ("headings", head[episode]), ("time", time), ("field", field)):
        _finite(name, value)
    if light is not None:
        _finite("light", light[episode])
    if time[0] < 0 or time[-1] > MAX_TIME:
        raise UserError(f"trace 'time' runs from {time[0]:g} to {time[-1]:g} s; it must lie in [0, {MAX_TIME:g}] s")
    if np.any(np.diff(time) <= 0):
        at = int(np.flatnonzero(np.diff(time) <= 0)[0])
        raise UserError(
            f"trace 'time' must increase from frame to frame; frame {at + 1} is at {time[at + 1]:g} s "
            f"after {time[at]:g} s"
        )
    if field.min() < 0 or field.max() > 255:
        raise UserError(
            f"trace 'field' has light values in [{field.min():g}, {field.max():g}]; they must lie in [0, 255] (§1)"
        )
    if groups.min() < 0 or network.min() < 0:
        raise UserError("trace 'groups' and 'network' must hold group indices ≥ 0")
    if max(groups.max(), network.max()) >= limits.MAX_GROUPS:
        raise UserError(f"trace 'groups' and 'network' must hold group indices below {limits.MAX_GROUPS}")
    counts = np.asarray(trace.get("counts", np.bincount(groups))).reshape(-1)
    if len(counts) > limits.MAX_GROUPS:
        raise UserError(f"trace 'counts' lists {len(counts)} groups; at most {limits.MAX_GROUPS}")
    n_groups = int(max(len(counts), groups.max() + 1, network.max() + 1, 1))
    cell = _scalar(trace, "cell", 0.04)
    if not 0 < cell * max(field.shape) <= limits.MAX_FIELD_SIDE:
        raise UserError(
            f"trace 'cell' must be a positive size in metres (the field at most "
            f"{limits.MAX_FIELD_SIDE:g} m wide), got {cell}"
        )
    if "source" in trace:
        source = _numbers(trace, "source")
        if source.size != 2 or not np.all(np.isfinite(source)):
            raise UserError(f"trace 'source' must be a finite (x, y), got {limits.shown(source.tolist())}")
        source = source.reshape(2)
    else:  # §2: the source is the arg-max of G
        r, c = np.unravel_index(np.argmax(field), field.shape)
        source = np.array([(c + 0.5) * cell, (r + 0.5) * cell])
    fitness = None
    if "fitness" in trace:
        values = _numbers(trace, "fitness").reshape(-1)
        fitness = float(values[episode]) if len(values) == n_ep else None
    radius, sense_range = _scalar(trace, "radius", 0.055), _scalar(trace, "sense_range", 2.0)
    if not (0 < radius <= 10 and 0 <= sense_range <= 1e3):
        raise UserError(f"trace 'radius' and 'sense_range' must be sizes in metres, got {radius}, {sense_range}")
    return EpisodeView(
        positions=pos[episode],
        headings=head[episode],
        network=network[episode],
        light=None if light is None else light[episode],
        time=time,
        groups=groups,
        n_groups=n_groups,
        adaptive=_scalar(trace, "adaptive", False, bool),
        field=field,
        cell=cell,
        source=source,
        sense_range=sense_range,
        radius=radius,
        **_metrics(trace, episode, n_ep),
        arena=_scalar(trace, "arena", "", str),
        fitness=fitness,
        episode=int(episode),
        n_episodes=n_ep,
    )


def view_bounds(view: EpisodeView, margin: float = 0.04) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) metres: the arena plus every position of the episode, padded by `margin`."""
    width, height = view.extent
    finite = view.positions[np.isfinite(view.positions).all(axis=-1)]
    x0, y0 = np.minimum([0.0, 0.0], finite.min(axis=0)) if len(finite) else (0.0, 0.0)
    x1, y1 = np.maximum([width, height], finite.max(axis=0)) if len(finite) else (width, height)
    pad = margin * max(x1 - x0, y1 - y0)
    return float(x0 - pad), float(x1 + pad), float(y0 - pad), float(y1 + pad)


def frame_at(view: EpisodeView, time: float | None) -> int:
    """Index of the last frame at or before `time` seconds (None: the last frame)."""
    if time is None:
        return len(view.time) - 1
    end = float(view.time[-1])
    if not (np.isfinite(time) and view.time[0] - 1e-9 <= time <= end + 1e-6):
        raise UserError(f"time {time!r} s is outside the trace; valid: {float(view.time[0]):g} … {end:g} s")
    return int(np.clip(np.searchsorted(view.time, time + 1e-6, side="right") - 1, 0, len(view.time) - 1))


def network_colours(n_groups: int) -> np.ndarray:
    """RGBA (K, 4) of the group colours (§5: group 0 green, group 1 red)."""
    from matplotlib.colors import to_rgba

    return np.array([to_rgba(GROUP_COLOURS[k % len(GROUP_COLOURS)]) for k in range(n_groups)])


def group_labels(view: EpisodeView) -> list[str]:
    """Legend labels: 'group k (n)' or, for the adaptive controller, 'network of group k'."""
    if view.adaptive:
        return [f"network {k}" for k in range(view.n_groups)]
    counts = np.bincount(view.groups, minlength=view.n_groups)
    return [f"group {k} ({counts[k]})" for k in range(view.n_groups)]


class FramePainter:
    """Draws frames of one episode on a matplotlib axes; `draw(frame)` only moves the artists."""

    def __init__(
        self,
        ax,
        view: EpisodeView,
        trails: float = TRAIL_SECONDS,
        clock: bool = True,
        min_radius_px: float = MIN_RADIUS_PX,
    ):
        from matplotlib.collections import EllipseCollection, LineCollection

        self.ax, self.view, self.colours = ax, view, network_colours(view.n_groups)
        x0, x1, y0, y1 = view_bounds(view)
        width, height = view.extent
        cmap = _cmap()
        ax.set_facecolor(cmap(0.0))  # §1: G = 0 outside the arena
        ax.imshow(
            view.field,
            origin="lower",
            extent=(0, width, 0, height),
            cmap=cmap,
            vmin=0,
            vmax=255,
            interpolation="bilinear",
            zorder=0,
        )
        ax.plot([0, width, width, 0, 0], [0, 0, height, height, 0], color="white", lw=0.6, alpha=0.6, zorder=1)
        (self.source,) = ax.plot(*view.source, marker="*", ms=11, color="white", mec=SWARM_COLOUR, mew=0.8, zorder=5)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.grid(False)
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
        # robots are tiny next to the arena: draw them at least MIN_RADIUS_PX pixels wide
        fig = ax.figure
        px_per_m = ax.get_position().width * fig.get_figwidth() * fig.dpi / (x1 - x0)
        self.r_draw = max(view.radius, min_radius_px / px_per_m)
        n = view.positions.shape[1]
        diam = np.full(n, 2 * self.r_draw)
        self.discs = EllipseCollection(
            diam,
            diam,
            np.zeros(n),
            units="xy",
            offsets=view.positions[0],
            offset_transform=ax.transData,
            edgecolors="black",
            linewidths=0.4,
            zorder=4,
        )
        ax.add_collection(self.discs)
        self.ticks = LineCollection([], colors="black", linewidths=0.9, zorder=4.5)
        ax.add_collection(self.ticks)
        step = float(view.time[1] - view.time[0]) if len(view.time) > 1 else 1.0
        self.trail_frames = int(round(trails / step)) if trails > 0 else 0
        self.trails = LineCollection([], linewidths=0.8, alpha=0.55, zorder=3) if self.trail_frames else None
        if self.trails is not None:
            ax.add_collection(self.trails)
        self.clock = (
            ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", color="white", fontsize=9, zorder=6)
            if clock
            else None
        )

    @property
    def moving(self) -> list:
        """The artists that change between frames (and the source, drawn over them), in z-order."""
        artists = [self.trails, self.discs, self.ticks, self.source, self.clock]
        return [a for a in artists if a is not None]

    def draw(self, frame: int) -> None:
        """Move the robots (and trails, clock) to `frame`."""
        v = self.view
        pos, head = v.positions[frame], v.headings[frame]
        colours = self.colours[v.network[frame]]
        self.discs.set_offsets(pos)
        self.discs.set_facecolor(colours)
        # heading tick from inside the disc to beyond its rim, leaving the centre in the group colour
        u = np.column_stack([np.cos(head), np.sin(head)])
        self.ticks.set_segments(np.stack([pos + 0.35 * self.r_draw * u, pos + 1.7 * self.r_draw * u], axis=1))
        if self.trails is not None:
            start = max(0, frame - self.trail_frames)
            path = v.positions[start : frame + 1].transpose(1, 0, 2)  # (N, frames, 2)
            self.trails.set_segments(list(path) if path.shape[1] > 1 else [])
            self.trails.set_color(colours)
        if self.clock is not None:
            self.clock.set_text(f"t = {v.time[frame]:.1f} s")

    def legend(self, **kwargs):
        """A legend of the group (or network) colours and the source."""
        from matplotlib.lines import Line2D

        handles = [
            Line2D([], [], ls="", marker="o", mfc=c, mec="black", mew=0.4, ms=6, label=label)
            for c, label in zip(self.colours, group_labels(self.view))
        ]
        handles.append(Line2D([], [], ls="", marker="*", mfc="white", mec=SWARM_COLOUR, ms=9, label="source"))
        return self.ax.figure.legend(handles=handles, **kwargs)


def _cmap():
    import matplotlib

    return matplotlib.colormaps[FIELD_CMAP]
