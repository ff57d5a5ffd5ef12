"""Videos of a trace episode: MP4 through imageio-ffmpeg's bundled ffmpeg, GIF through Pillow."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.io import default_mode, ensure_dir, writable_dir, write_bytes
from hetswarm.report.frames import EpisodeView, FramePainter, episode_view

FORMATS = (".mp4", ".gif")
GIF_TO_MP4 = 10.0  # a GIF estimated this many times larger than the same MP4 is refused
MAX_SPEED = 1e6  # simulated seconds per second of video


def frame_count(view: EpisodeView, fps: float, speed: float) -> int:
    """Video frames: one every speed / fps simulated seconds, spawn to end."""
    span = float(view.time[-1]) - float(view.time[0])
    return int(np.floor(span * fps / speed + 1e-9)) + 1


def frame_times(view: EpisodeView, fps: float, speed: float) -> np.ndarray:
    """Simulated seconds shown by each video frame: one every speed / fps s, spawn to end."""
    return float(view.time[0]) + np.arange(frame_count(view, fps, speed)) * speed / fps


def mp4_bytes(n_frames: int, size: int, n_robots: int = 20) -> float:
    """Estimated MP4 size. Measured on 20-robot episodes (libx264, quality 7): a header of
    ≈ 37 kB + 66 B per pixel of side, and ≈ 1.2 B per pixel of side per frame (only the robots,
    their trails and the clock change); more robots change more pixels, ∝ √(N / 20) here."""
    crowd = max(1.0, n_robots / 20.0) ** 0.5
    return 37e3 + 66.0 * size + n_frames * 1.2 * size * crowd


def gif_bytes(n_frames: int, size: int, n_robots: int = 20) -> float:
    """Estimated GIF size, measured like `mp4_bytes`: a first full frame of ≈ 25 kB + 0.15 B per
    pixel, then ≈ 11 B per pixel of side + 0.008 B per pixel per frame (no motion compression)."""
    crowd = max(1.0, n_robots / 20.0) ** 0.5
    return 25e3 + 0.15 * size * size + n_frames * (11.0 * size + 0.008 * size * size) * crowd


def check_video_options(path: Path, fps: float, speed: float, size: int, max_mb: float = limits.MAX_OUTPUT_MB) -> None:
    """Refuse bad options before anything is drawn or written."""
    if path.suffix.lower() not in FORMATS:
        raise UserError(f"unknown video format {path.suffix or '(none)'!r} in {str(path)!r}; valid: .mp4, .gif")
    if path.is_dir():
        raise UserError(f"cannot write {str(path)!r}: it is a directory")
    writable_dir(path.parent)  # a missing folder is made when the video is written
    if not (np.isfinite(fps) and 1 <= fps <= 120):
        raise UserError(f"fps must be between 1 and 120, got {fps}")
    if not (np.isfinite(speed) and 0 < speed <= MAX_SPEED):
        raise UserError(f"speed must be a positive speed-up (simulated s per real s) ≤ {MAX_SPEED:g}, got {speed}")
    if isinstance(size, bool) or int(size) != size or not 64 <= size <= 4096 or size % 2:
        raise UserError(f"size must be an even number of pixels between 64 and 4096, got {size}")
    limits.check_max_mb(max_mb)


def check_video_size(path: Path, n_frames: int, size: int, n_robots: int, max_mb: float) -> None:
    """§8.1 video, sized up front: refuse one estimated past `max_mb`, and a GIF that would be more
    than GIF_TO_MP4 times the MP4 of the same frames (GIFs have no motion compression)."""
    mp4 = mp4_bytes(n_frames, size, n_robots)
    what = f"a video of {n_frames:,} frames of {size}×{size} px"
    if path.suffix.lower() == ".gif":
        gif = gif_bytes(n_frames, size, n_robots)
        if gif > GIF_TO_MP4 * mp4:
            raise UserError(
                f"{what} as GIF would be ≈ {limits.megabytes(gif)}, more than {GIF_TO_MP4:g}× the "
                f"≈ {limits.megabytes(mp4)} of an MP4: write an .mp4, or shorten the GIF "
                "(raise --speed, lower --fps or --size)"
            )
        limits.check_output(what, gif, max_mb)
    else:
        limits.check_output(what, mp4, max_mb)


class _Renderer:
    """A square size × size matplotlib figure that turns frame indices into RGB arrays."""

    def __init__(self, view: EpisodeView, size: int):
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from hetswarm.report import style

        style.apply()
        self.size, dpi = size, 100.0
        self.fig = Figure(figsize=(size / dpi, size / dpi), dpi=dpi, facecolor="white")
        FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.0, 0.07, 1.0, 0.93))
        self.painter = FramePainter(ax, view, min_radius_px=max(2.5, size / 220))
        if size >= 240:  # below that the legend would cover the picture
            self.painter.legend(
                loc="lower center", ncol=view.n_groups + 1, fontsize=max(6, size / 90), bbox_to_anchor=(0.5, 0.0)
            )

        # blitting: draw the still parts (field, border, legend) once, then only the moving artists
        canvas = self.fig.canvas
        for artist in self.painter.moving:
            artist.set_visible(False)
        canvas.draw()
        self.background = canvas.copy_from_bbox(self.fig.bbox)
        for artist in self.painter.moving:
            artist.set_visible(True)

    def rgb(self, frame: int) -> np.ndarray:
        canvas, ax = self.fig.canvas, self.painter.ax
        self.painter.draw(frame)
        canvas.restore_region(self.background)
        for artist in self.painter.moving:
            ax.draw_artist(artist)
        image = np.asarray(canvas.buffer_rgba())[..., :3]
        return np.array(image[: self.size, : self.size])  # a copy: the buffer is reused


def frame_image(view: EpisodeView, frame: int, size: int = 720) -> np.ndarray:
    """One frame as the videos draw it: (size, size, 3) uint8 RGB (the environments' `render`)."""
    return _Renderer(view, int(size)).rgb(int(frame))


def gif_palette():
    """A fixed 256-colour palette: the group colours exactly, greys, and the field's colour map.

    An adaptive palette per frame would drop colours that few pixels have, such as a group's.
    """
    import matplotlib
    from PIL import Image

    from hetswarm.report.style import FIELD_CMAP, GROUP_COLOURS

    exact = [matplotlib.colors.to_rgb(c) for c in GROUP_COLOURS]
    greys = [(g, g, g) for g in np.linspace(0.0, 1.0, 24)]
    field = matplotlib.colormaps[FIELD_CMAP](np.linspace(0.0, 1.0, 256 - len(exact) - len(greys)))[:, :3]
    colours = np.round(np.vstack([exact, greys, field]) * 255).astype(np.uint8)
    image = Image.new("P", (1, 1))
    image.putpalette(colours.ravel().tolist())
    return image


def _frames(view: EpisodeView, times: np.ndarray, size: int, progress: bool, label: str):
    """Yield one RGB frame per time, with a rich progress bar on stderr."""
    renderer = _Renderer(view, size)
    index = np.clip(np.searchsorted(view.time, times + 1e-6, side="right") - 1, 0, len(view.time) - 1)
    if not progress:
        yield from (renderer.rgb(int(f)) for f in index)
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        task = bar.add_task(label, total=len(index))
        for f in index:
            yield renderer.rgb(int(f))
            bar.advance(task)


@contextlib.contextmanager
def _atomic_target(path: Path):
    """A temporary file beside `path` (same suffix) that replaces `path` only on success."""
    ensure_dir(path.parent)
    try:  # ffmpeg picks the container from the suffix: the temporary file keeps it
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    except OSError as exc:
        raise UserError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, default_mode())  # a video is for sharing: not mkstemp's private 0600
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_video(
    trace: dict,
    path,
    fps: float = 30,
    speed: float = 10.0,
    size: int = 720,
    episode: int = 0,
    progress: bool = True,
    max_mb: float = limits.MAX_OUTPUT_MB,
) -> Path:
    """Render one episode as MP4 or GIF: `fps` frames per second of video, `speed` simulated
    seconds per video second, `size` × `size` pixels. Returns the path written."""
    path = Path(path)
    check_video_options(path, fps, speed, size, max_mb)
    view = episode_view(trace, episode)
    check_video_size(path, frame_count(view, fps, speed), int(size), view.positions.shape[1], max_mb)
    times = frame_times(view, fps, speed)
    frames = _frames(view, times, int(size), progress, f"video {path.name}")
    if path.suffix.lower() == ".mp4":
        import imageio.v2 as imageio

        with _atomic_target(path) as tmp:
            # macro_block_size=1 keeps the exact size (even sides suit yuv420p)
            writer = imageio.get_writer(
                tmp,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                quality=7,
                pixelformat="yuv420p",
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
            try:
                for image in frames:
                    writer.append_data(image)
            finally:
                writer.close()
        return path
    from PIL import Image

    palette = gif_palette()
    images = [Image.fromarray(image).quantize(palette=palette, dither=Image.Dither.NONE) for image in frames]
    buf = io.BytesIO()
    # GIF delays are in 1/100 s; Pillow merges identical consecutive frames into one longer frame
    images[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=1000.0 / fps,
        loop=0,
        optimize=False,
        disposal=1,
    )
    write_bytes(path, buf.getvalue())
    return path
