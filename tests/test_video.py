"""Videos (MP4, GIF), snapshot strips and stills of a trace, and the `video` command (docs/viewer.md)."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

import hetswarm as hs
from conftest import run_cli
from hetswarm.report.frames import episode_view, frame_at
from hetswarm.report.snapshots import plot_snapshots, render_still
from hetswarm.report.video import frame_times, write_video
from test_viewer_traces import trace_of


@pytest.mark.parametrize("ext", ["mp4", "gif"])
def test_video_has_the_expected_frames_and_size(tmp_path, ext):
    """A 4 s trace at fps 10 and speed ×2 gives 4·10/2 + 1 = 21 frames of size × size px."""
    path = write_video(trace_of("pair"), tmp_path / f"v.{ext}", fps=10, speed=2.0, size=128, progress=False)
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (21, 128, 128)
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_video_shows_the_group_colours(tmp_path):
    """Robots are drawn in their group colours (group 0 green, group 1 red) on the light field."""
    path = write_video(trace_of("pair"), tmp_path / "v.gif", fps=4, speed=4.0, size=320, progress=False)
    last = iio.imread(path, index=None)[-1][..., :3].astype(int)
    for colour in ((0x00, 0x9E, 0x73), (0xD5, 0x5E, 0x00)):
        assert (np.abs(last - colour).max(axis=-1) <= 30).sum() >= 10


@settings(max_examples=40, deadline=None)
@given(fps=st.floats(1, 120), speed=st.floats(0.1, 200))
def test_frame_times_span_the_episode_at_speed_over_fps(fps, speed):
    """Frame i shows simulated time t0 + i·speed/fps; the last is within one step of the end."""
    view = episode_view(trace_of("pair"))
    times = frame_times(view, fps, speed)
    assert times[0] == view.time[0]
    assert np.allclose(np.diff(times), speed / fps)
    assert view.time[-1] - speed / fps < times[-1] <= view.time[-1] + 1e-6


def test_frame_at_picks_the_last_frame_not_after_the_time():
    """A snapshot at t shows the frame recorded at or just before t; times outside are refused."""
    view = episode_view(trace_of("adaptive"))  # a frame every 0.2 s
    assert frame_at(view, 0.0) == 0 and frame_at(view, 0.39) == 1 and frame_at(view, 0.4) == 2
    assert frame_at(view, None) == len(view.time) - 1
    with pytest.raises(hs.UserError, match="outside the trace"):
        frame_at(view, 99.0)


def test_snapshot_strip_writes_png_and_pdf(tmp_path):
    """§8.1: a strip of 6 snapshots like the paper's Figure 6, as STEM.png and STEM.pdf."""
    paths = plot_snapshots(trace_of("pair"), [0, 0.8, 1.6, 2.4, 3.2, 4.0], tmp_path / "snaps")
    assert [p.name for p in paths] == ["snaps.png", "snaps.pdf"]
    width, height = Image.open(paths[0]).size
    assert width > 4 * height  # one row of six panels
    with pytest.raises(hs.UserError, match="outside the trace"):
        plot_snapshots(trace_of("pair"), [0, 10], tmp_path / "bad")
    assert not list(tmp_path.glob("bad*"))


@pytest.mark.parametrize("kind", ["one", "three", "outside", "adaptive"])
def test_edge_traces_render_stills_snapshots_and_videos(tmp_path, kind):
    """1 robot, K = 3 groups, robots outside the arena, adaptive networks: all render."""
    trace = trace_of(kind)
    still = render_still(trace, tmp_path / "still.png", time=1.0)
    assert Image.open(still).size[0] > 100
    plot_snapshots(trace, [0.0, 1.0, 2.0], tmp_path / "strip")
    frames = iio.imread(write_video(trace, tmp_path / "v.mp4", fps=5, speed=2.0, size=96, progress=False), index=None)
    assert frames.shape[1:3] == (96, 96)


def test_video_command_with_progress_bar(capsys, tmp_path):
    """`hetswarm video TRACE.npz -o run.gif --fps --speed --size` writes the video and says where."""
    hs.save_trace(tmp_path / "t.npz", trace_of("one"))
    code, out, err = run_cli(
        capsys,
        "video",
        str(tmp_path / "t.npz"),
        "-o",
        str(tmp_path / "run.gif"),
        "--fps",
        "5",
        "--speed",
        "2",
        "--size",
        "64",
    )
    assert code == 0 and "video written to" in out
    assert "━" in err or "100%" in err or "6/6" in err  # rich progress bar on stderr
    assert iio.imread(tmp_path / "run.gif", index=None).shape[:3] == (6, 64, 64)
    code, _, _ = run_cli(capsys, "video", str(tmp_path / "t.npz"), "--size", "64", "--no-progress")
    assert code == 0 and (tmp_path / "t.mp4").is_file()  # default output: TRACE.mp4


def test_video_bad_input_is_one_line_exit_2(capsys, tmp_path):
    """Unknown extension, missing trace, not an .npz, missing arrays, missing output dir,
    bad fps / speed / size, unknown episode: one line on stderr, exit 2, nothing written or lost."""
    hs.save_trace(tmp_path / "good.npz", trace_of("one"))
    (tmp_path / "text.npz").write_text("not a zip")
    (tmp_path / "t.txt").write_text("x")
    np.savez(tmp_path / "partial.npz", positions=np.zeros((1, 2, 1, 2)))
    keep = tmp_path / "keep.mp4"
    keep.write_bytes(b"precious")
    good, out = str(tmp_path / "good.npz"), str(tmp_path / "v.mp4")
    cases = [
        (["video", good, "-o", str(tmp_path / "v.avi")], "unknown video format"),
        (["video", good, "-o", str(tmp_path / "v")], "unknown video format"),
        (["video", str(tmp_path / "missing.npz"), "-o", out], "does not exist"),
        (["video", str(tmp_path / "t.txt"), "-o", out], ".npz"),
        (["video", str(tmp_path / "text.npz"), "-o", out], "cannot read"),
        (["video", str(tmp_path / "partial.npz"), "-o", out], "lacks required arrays"),
        (["video", good, "-o", str(tmp_path / "t.txt" / "v.mp4")], "is a file"),  # io makes missing folders
        (["video", good, "-o", out, "--fps", "0"], "fps"),
        (["video", good, "-o", out, "--speed", "-1"], "speed"),
        (["video", good, "-o", out, "--size", "101"], "size"),
        (["video", good, "-o", str(keep), "--episode", "2"], "episode 2"),
    ]
    for argv, needle in cases:
        code, _, err = run_cli(capsys, *argv)
        assert code == 2, argv
        assert err.startswith("error: ") and err.count("\n") == 1 and needle in err, (argv, err)
    assert keep.read_bytes() == b"precious"
    assert not (tmp_path / "v.mp4").exists() and not list(tmp_path.glob(".*"))


def test_blitted_frames_equal_a_full_redraw():
    """The video draws only the moving artists over a cached background; that picture is the full one."""
    from hetswarm.report.video import _Renderer

    renderer = _Renderer(episode_view(trace_of("pair")), 160)
    fast = renderer.rgb(30)
    renderer.fig.canvas.draw()
    full = np.asarray(renderer.fig.canvas.buffer_rgba())[:160, :160, :3]
    assert np.abs(fast.astype(int) - full).max() <= 1
