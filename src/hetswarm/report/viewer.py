"""The browser replay: one self-contained HTML file per trace episode (no network, works from file://).

The page is `assets/viewer.html` with `assets/viewer.js` inlined and the episode embedded as one
JSON block: positions as uint16 over the view's bounding box, headings as uint8, networks and
light as uint8, metric curves as float32, all little-endian and base64; the light field as a small
PNG data URL. A 600 s × 50-robot episode stays under 5 MB.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
from importlib import resources
from pathlib import Path

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.io import writable_dir, write_text
from hetswarm.report.frames import MIN_RADIUS_PX, TRAIL_SECONDS, EpisodeView, episode_view, group_labels, view_bounds
from hetswarm.report.style import FIELD_CMAP, GROUP_COLOURS, SWARM_COLOUR

FIELD_PIXELS = 200  # longest side of the embedded light-field image
MAX_CURVE_POINTS = 6000  # l_t and Φ_t are thinned to at most this many samples
_TOKEN = re.compile(r"/\*@(\w+)@\*/")


PAGE_BYTES = 150_000  # the page, its script and the field image, about


def replay_bytes(n_frames: int, n_robots: int, n_steps: int, n_groups: int) -> float:
    """Estimated size of a replay page: 7 bytes per robot and frame (positions u2 × 2, heading,
    network, light u1) and 4 per curve value, base64 (× 4/3), plus the page itself."""
    curves = min(n_steps, MAX_CURVE_POINTS) * (3 + 2 * n_groups) * 4.0
    return (float(n_frames) * n_robots * 7.0 + curves) * 4.0 / 3.0 + PAGE_BYTES


def check_replay_size(n_frames: int, n_robots: int, n_steps: int, n_groups: int, max_mb: float) -> None:
    """Refuse a replay estimated larger than `max_mb` megabytes, before anything is drawn."""
    limits.check_output(
        f"the replay of {n_frames:,} frames × {n_robots:,} robots",
        replay_bytes(n_frames, n_robots, n_steps, n_groups),
        max_mb,
    )


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def field_png(view: EpisodeView, pixels: int = FIELD_PIXELS) -> str:
    """The light field in the figures' colour map, as a PNG data URL (row 0 = top = largest y, §1)."""
    import matplotlib
    from PIL import Image

    rgb = matplotlib.colormaps[FIELD_CMAP](np.clip(view.field / 255.0, 0.0, 1.0))[..., :3]
    image = Image.fromarray(np.round(rgb[::-1] * 255).astype(np.uint8), "RGB")
    rows, cols = view.field.shape
    scale = min(1.0, pixels / max(rows, cols))
    image = image.resize((max(1, round(cols * scale)), max(1, round(rows * scale))), Image.BOX)
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _curves(view: EpisodeView) -> dict | None:
    """l_t and Φ_t, swarm and per group, thinned to MAX_CURVE_POINTS (§6)."""
    if view.swarm_light is None or view.order is None or len(view.swarm_light) == 0:
        return None
    stride = -(-len(view.swarm_light) // MAX_CURVE_POINTS)
    pick = slice(stride - 1, None, stride)  # keep the last sample, so the curve reaches the end
    k = view.n_groups

    def per_group(values):
        if values is None:
            return None
        out = np.full((len(view.swarm_light), k), np.nan)
        out[:, : values.shape[1]] = values[:, :k]
        return _b64(out[pick], "<f4")

    return {
        "n": len(view.swarm_light[pick]),
        "time": _b64(view.metric_time[pick], "<f4"),
        "swarmLight": _b64(view.swarm_light[pick], "<f4"),
        "groupLight": per_group(view.group_light),
        "order": _b64(view.order[pick], "<f4"),
        "groupOrder": per_group(view.group_order),
    }


def replay_data(view: EpisodeView, title: str) -> dict:
    """Everything the page needs, compact and JSON-ready."""
    import matplotlib

    x0, x1, y0, y1 = view_bounds(view)
    span = np.array([x1 - x0, y1 - y0])
    q = np.round(np.nan_to_num((view.positions - [x0, y0]) / span * 65535.0))
    heading = np.round(np.mod(view.headings, 2 * np.pi) / (2 * np.pi) * 256.0) % 256
    network = view.network
    constant = bool(np.all(network == network[:1]))
    counts = np.bincount(view.groups, minlength=view.n_groups)
    outside = matplotlib.colors.to_hex(matplotlib.colormaps[FIELD_CMAP](0.0))
    n_frames, n_robots = view.positions.shape[:2]
    return {
        "title": title,
        "arena": view.arena,
        "adaptive": view.adaptive,
        "episode": view.episode,
        "nEpisodes": view.n_episodes,
        "nFrames": n_frames,
        "nRobots": n_robots,
        "nGroups": view.n_groups,
        "counts": counts.tolist(),
        "labels": group_labels(view),
        "colours": [GROUP_COLOURS[k % len(GROUP_COLOURS)] for k in range(view.n_groups)],
        "swarmColour": SWARM_COLOUR,
        "outsideColour": outside,
        "fitness": view.fitness if view.fitness is not None and np.isfinite(view.fitness) else None,
        "bounds": [x0, x1, y0, y1],
        "extent": list(view.extent),
        "source": view.source.tolist(),
        "senseRange": view.sense_range,
        "radius": view.radius,
        "minRadiusPx": MIN_RADIUS_PX,
        "trailSeconds": TRAIL_SECONDS,
        "time": _b64(view.time, "<f4"),
        "positions": _b64(np.clip(q, 0, 65535), "<u2"),  # (S, N, 2) over the bounding box
        "headings": _b64(heading, "u1"),  # (S, N), 256 steps per turn
        "groups": view.groups.tolist(),
        "network": None if constant else _b64(network, "u1"),  # (S, N); None: always `groups`
        "light": None if view.light is None else _b64(np.clip(np.round(view.light), 0, 255), "u1"),
        "field": field_png(view),
        "curves": _curves(view),
    }


def _asset(name: str) -> str:
    return resources.files("hetswarm.report").joinpath("assets", name).read_text(encoding="utf-8")


def render_html(data: dict) -> str:
    """Fill the page template with the viewer script and the data block."""
    # `</` inside a <script> element would end it early; JSON allows `<\/`
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    values = {"TITLE": html.escape(data["title"]), "DATA": blob, "SCRIPT": _asset("viewer.js")}
    return _TOKEN.sub(lambda m: values[m.group(1)], _asset("viewer.html"))


def default_title(view: EpisodeView) -> str:
    """'hetswarm replay — circle, 20 robots (10:10), episode 0'."""
    n = view.positions.shape[1]
    split = "adaptive" if view.adaptive else ":".join(str(c) for c in np.bincount(view.groups, minlength=view.n_groups))
    return f"hetswarm replay — {view.arena or 'custom arena'}, {n} robots ({split}), episode {view.episode}"


def check_replay_target(path) -> Path:
    """An .html path that can be written (its folder is made if missing), checked without writing."""
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise UserError(f"a replay is an .html file, got {str(path)!r}")
    if path.is_dir():
        raise UserError(f"cannot write {str(path)!r}: it is a directory")
    writable_dir(path.parent)
    return path


def write_replay(
    trace: dict, path, episode: int = 0, title: str | None = None, max_mb: float = limits.MAX_OUTPUT_MB
) -> Path:
    """Write the replay of one episode of `trace` as a self-contained HTML file; return its path."""
    path = check_replay_target(path)
    view = episode_view(trace, episode)
    check_replay_size(len(view.time), view.positions.shape[1], len(view.metric_time), view.n_groups, max_mb)
    data = replay_data(view, title if title is not None else default_title(view))
    write_text(path, render_html(data))
    return path
