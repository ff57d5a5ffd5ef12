"""`hetswarm view` (the browser replay) and `hetswarm video` (MP4 / GIF) of a trace file."""

from __future__ import annotations

from pathlib import Path

import typer

from hetswarm import limits
from hetswarm.errors import UserError


def read_trace(path: Path) -> dict:
    """A trace .npz as written by `hetswarm simulate --trace` (one-line errors otherwise)."""
    from hetswarm.sim.batch import load_trace

    if path.suffix.lower() != ".npz":
        raise UserError(f"a trace is an .npz file (from `hetswarm simulate --trace`), got {str(path)!r}")
    return load_trace(path)


def view(
    trace: Path = typer.Argument(..., help="Trace file (.npz) from `hetswarm simulate --trace`."),
    output: Path | None = typer.Option(
        None, "--output", "-o", help="Replay file (default: TRACE.html beside the trace)."
    ),
    episode: int = typer.Option(0, help="Episode of the trace to show (the trace's first axis)."),
    title: str | None = typer.Option(None, help="Page title (default: arena, robots, groups, episode)."),
    open_page: bool = typer.Option(False, "--open", help="Open the replay in the default web browser."),
    max_mb: float = typer.Option(
        limits.MAX_OUTPUT_MB, "--max-mb", help="Refuse a replay estimated larger than this many MB."
    ),
) -> None:
    """Write a self-contained HTML replay of a trace: the swarm in its arena, l_t and Φ_t below."""
    from hetswarm.report.viewer import check_replay_target, write_replay

    output = output if output is not None else trace.with_suffix(".html")
    if output.suffix.lower() not in (".html", ".htm"):
        raise UserError(f"--output must name an .html file, got {str(output)!r}")
    check_replay_target(output)  # before reading a possibly large trace
    limits.check_max_mb(max_mb)
    if title is not None and len(title) > 1_000:
        raise UserError(f"--title is {len(title):,} characters long; at most 1,000")
    path = write_replay(read_trace(trace), output, episode=episode, title=title, max_mb=max_mb)
    typer.echo(f"replay written to {path}")
    if open_page:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())


def video(
    trace: Path = typer.Argument(..., help="Trace file (.npz) from `hetswarm simulate --trace`."),
    output: Path | None = typer.Option(None, "--output", "-o", help="Video file, .mp4 or .gif (default: TRACE.mp4)."),
    fps: float = typer.Option(30.0, help="Video frames per second."),
    speed: float = typer.Option(10.0, help="Speed-up: simulated seconds per second of video."),
    size: int = typer.Option(720, help="Width and height of the video in pixels (even)."),
    episode: int = typer.Option(0, help="Episode of the trace to show (the trace's first axis)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    max_mb: float = typer.Option(
        limits.MAX_OUTPUT_MB, "--max-mb", help="Refuse a video estimated larger than this many MB."
    ),
) -> None:
    """Render a trace as a video (MP4 with the bundled ffmpeg, or GIF) of the swarm in its arena."""
    from hetswarm.report.video import check_video_options, write_video

    output = output if output is not None else trace.with_suffix(".mp4")
    check_video_options(output, fps, speed, size, max_mb)  # before reading a possibly large trace
    path = write_video(
        read_trace(trace), output, fps=fps, speed=speed, size=size, episode=episode, progress=progress, max_mb=max_mb
    )
    typer.echo(f"video written to {path}")


def register(app: typer.Typer) -> None:
    app.command()(view)
    app.command()(video)
