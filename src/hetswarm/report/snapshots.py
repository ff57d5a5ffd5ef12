"""Snapshot figures of a trace: a strip like the paper's Figure 6, and single stills (SPEC §8.1)."""

from __future__ import annotations

import io
from pathlib import Path

from hetswarm.errors import UserError
from hetswarm.io import writable_dir, write_bytes
from hetswarm.report import style
from hetswarm.report.frames import FramePainter, episode_view, frame_at, view_bounds

PANEL_INCHES = 1.9  # width of one snapshot panel in the strip


def _check_target(path: Path) -> None:
    """A figure's folder must be or become a writable directory (io makes a missing one)."""
    writable_dir(path.parent)


def plot_snapshots(trace: dict, times: list[float], stem, episode: int = 0) -> list[Path]:
    """A strip of snapshots at `times` seconds (the paper shows 6) → STEM.png + STEM.pdf."""
    import matplotlib.pyplot as plt

    view = episode_view(trace, episode)
    times = list(times)
    if not times:
        raise UserError("plot_snapshots needs at least one time, e.g. [0, 60, 120, 240, 420, 600]")
    frames = [frame_at(view, float(t)) for t in times]  # checks every time before drawing anything
    stem = Path(stem)
    _check_target(stem)
    style.apply()
    fig, axes = plt.subplots(1, len(frames), figsize=(PANEL_INCHES * len(frames), PANEL_INCHES + 0.45), squeeze=False)
    painter = None
    for ax, frame in zip(axes[0], frames):
        painter = FramePainter(ax, view, trails=0.0, clock=False, min_radius_px=1.6)
        painter.draw(frame)
        ax.set_title(f"t = {round(float(view.time[frame]), 1):g} s", fontsize=8)
    painter.legend(loc="lower center", ncol=view.n_groups + 1, fontsize=7, bbox_to_anchor=(0.5, -0.02))
    fig.subplots_adjust(left=0.01, right=0.99, top=0.88, bottom=0.14, wspace=0.04)
    try:
        return style.save(fig, stem)
    finally:
        plt.close(fig)


def render_still(trace: dict, path, time: float | None = None, episode: int = 0) -> Path:
    """One frame (the last if `time` is None) as a PNG with trails, clock and legend."""
    import matplotlib.pyplot as plt

    view = episode_view(trace, episode)
    frame = frame_at(view, time)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise UserError(f"a still is a .png file, got {str(path)!r}")
    _check_target(path)
    style.apply()
    x0, x1, y0, y1 = view_bounds(view)
    height = 5.0 * (y1 - y0) / (x1 - x0)  # the picture's aspect, plus a strip for the legend
    fig = plt.figure(figsize=(5.0, height + 0.35))
    ax = fig.add_axes((0.0, 0.35 / (height + 0.35), 1.0, height / (height + 0.35)))
    painter = FramePainter(ax, view)
    painter.draw(frame)
    painter.legend(loc="lower center", ncol=view.n_groups + 1, fontsize=8)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", bbox_inches=None)
    finally:
        plt.close(fig)
    write_bytes(path, buf.getvalue())
    return path
