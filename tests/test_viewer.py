"""The HTML replay file: what it embeds, how big it is, and the `view` command (no browser here; docs/viewer.md)."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from conftest import run_cli
from hetswarm.report.frames import episode_view, view_bounds
from hetswarm.report.style import GROUP_COLOURS
from hetswarm.report.viewer import replay_data, write_replay
from test_viewer_traces import long_trace, trace_of


def embedded(path) -> dict:
    """The JSON data block of a replay page."""
    text = path.read_text(encoding="utf-8")
    match = re.search(r'<script type="application/json" id="hetswarm-data">(.*?)</script>', text, re.S)
    return json.loads(match.group(1))


def decode(b64: str, dtype) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype=dtype)


def test_replay_is_one_self_contained_file(tmp_path):
    """No network, no CDN: nothing is loaded from elsewhere; the script is inlined."""
    path = write_replay(trace_of("pair"), tmp_path / "r.html")
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"(src|href)\s*=\s*[\"'](https?:)?//", text)
    assert "http://" not in text and "https://" not in text
    assert "window.hetswarmViewer" in text and "/*@" not in text
    assert embedded(path)["field"].startswith("data:image/png;base64,")


def test_embedded_positions_round_trip_to_a_millimetre(tmp_path):
    """§6 trace: positions quantised over the view's bounding box decode within 1 mm."""
    trace = trace_of("outside")
    data = embedded(write_replay(trace, tmp_path / "r.html", episode=1))
    x0, x1, y0, y1 = data["bounds"]
    q = decode(data["positions"], "<u2").reshape(data["nFrames"], data["nRobots"], 2).astype(float)
    xy = np.stack([x0 + q[..., 0] / 65535 * (x1 - x0), y0 + q[..., 1] / 65535 * (y1 - y0)], axis=-1)
    assert np.abs(xy - trace["positions"][1]).max() < 1e-3
    heading = decode(data["headings"], "u1").reshape(data["nFrames"], -1) / 256 * 2 * np.pi
    diff = np.angle(np.exp(1j * (heading - trace["headings"][1])))
    assert np.abs(diff).max() <= np.pi / 256 + 1e-6


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200)), min_size=1, max_size=6))
def test_any_position_decodes_within_half_a_quantum(points):
    """Wherever the robots are (§1: also far outside the arena), the page's uint16 positions decode
    to within half a step of the bounding box / 65535."""
    trace = trace_of("one")
    xy = np.array(points, dtype=np.float32).reshape(1, -1, 1, 2)
    trace.update(
        positions=xy,
        headings=np.zeros(xy.shape[:3], np.float32),
        network=np.zeros(xy.shape[:3], np.int8),
        light=np.zeros(xy.shape[:3], np.float32),
        time=(np.arange(xy.shape[1]) * 0.1).astype(np.float32),
    )
    data = replay_data(episode_view(trace), "t")
    x0, x1, y0, y1 = data["bounds"]
    q = decode(data["positions"], "<u2").reshape(-1, 2).astype(float)
    back = np.column_stack([x0 + q[:, 0] / 65535 * (x1 - x0), y0 + q[:, 1] / 65535 * (y1 - y0)])
    step = np.array([x1 - x0, y1 - y0]) / 65535
    assert (np.abs(back - xy.reshape(-1, 2)) <= step / 2 + 1e-6).all()


def test_bounds_cover_the_arena_and_robots_outside_it():
    """§1: robots may leave the arena; the view keeps both the arena and every robot in sight."""
    view = episode_view(trace_of("outside"))
    x0, x1, y0, y1 = view_bounds(view)
    pos = view.positions
    assert x0 < min(0.0, pos[..., 0].min()) and x1 > max(30.0, pos[..., 0].max())
    assert y0 < min(0.0, pos[..., 1].min()) and y1 > max(30.0, pos[..., 1].max())


def test_group_colours_and_labels_are_passed_to_the_page():
    """Group 0 green, group 1 red (style.GROUP_COLOURS); K = 3 gets a third colour."""
    data = replay_data(episode_view(trace_of("three")), "t")
    assert data["colours"] == list(GROUP_COLOURS[:3])
    assert data["labels"] == ["group 0 (2)", "group 1 (2)", "group 2 (2)"]
    assert data["network"] is None  # fixed groups: colour = group, not stored per frame


def test_adaptive_trace_embeds_the_network_of_every_frame():
    """§8.4: the adaptive controller's robots are coloured by the network they express now."""
    trace = trace_of("adaptive")
    data = replay_data(episode_view(trace), "t")
    assert data["adaptive"] is True and data["labels"] == ["network 0", "network 1"]
    net = decode(data["network"], "u1").reshape(data["nFrames"], data["nRobots"])
    assert np.array_equal(net, trace["network"][0])
    assert len(np.unique(net)) == 2


def test_curves_carry_swarm_and_group_metrics():
    """§6: l_t and Φ_t for the swarm and per group, NaN kept for an empty group."""
    trace = trace_of("pair")
    trace["group_order"][:, :, 1] = np.nan
    curves = replay_data(episode_view(trace, 0), "t")["curves"]
    assert np.allclose(decode(curves["swarmLight"], "<f4"), trace["swarm_light"][0])
    group_order = decode(curves["groupOrder"], "<f4").reshape(curves["n"], 2)
    assert np.isnan(group_order[:, 1]).all()
    assert np.allclose(group_order[:, 0], trace["group_order"][0, :, 0])


def test_600_s_of_50_robots_is_under_5_mb(tmp_path):
    """A full 600 s × 50-robot episode (adaptive, worst case) gives a page under 5 MB."""
    path = write_replay(long_trace(), tmp_path / "long.html")
    size = path.stat().st_size
    print(f"600 s x 50 robots replay: {size / 1e6:.2f} MB")
    assert size < 5_000_000


def test_title_is_escaped(tmp_path):
    """A title with HTML in it cannot break the page."""
    path = write_replay(trace_of("one"), tmp_path / "r.html", title="</script><b>x</b> & y")
    text = path.read_text(encoding="utf-8")
    assert "<title>&lt;/script&gt;&lt;b&gt;x&lt;/b&gt; &amp; y</title>" in text
    assert embedded(path)["title"] == "</script><b>x</b> & y"


def test_view_command_writes_replay_beside_trace(capsys, tmp_path):
    """`hetswarm view TRACE.npz` writes TRACE.html; -o and --episode choose file and episode."""
    hs.save_trace(tmp_path / "t.npz", trace_of("pair"))
    code, out, _ = run_cli(capsys, "view", str(tmp_path / "t.npz"))
    assert code == 0 and (tmp_path / "t.html").is_file() and "t.html" in out
    code, _, _ = run_cli(capsys, "view", str(tmp_path / "t.npz"), "-o", str(tmp_path / "e1.html"), "--episode", "1")
    assert code == 0 and embedded(tmp_path / "e1.html")["episode"] == 1


def test_view_open_uses_webbrowser(capsys, tmp_path, monkeypatch):
    """--open hands the file URL to `webbrowser`."""
    import webbrowser

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url))
    hs.save_trace(tmp_path / "t.npz", trace_of("one"))
    code, _, _ = run_cli(capsys, "view", str(tmp_path / "t.npz"), "--open")
    assert code == 0 and opened == [(tmp_path / "t.html").resolve().as_uri()]


def test_simulate_trace_also_writes_the_replay(capsys, tmp_path):
    """`hetswarm simulate --trace FILE.npz` writes FILE.html beside the trace."""
    code, out, _ = run_cli(capsys, "simulate", "--duration", "1", "-n", "4", "--trace", str(tmp_path / "s.npz"))
    assert code == 0
    assert (tmp_path / "s.html").is_file() and f"replay written to {tmp_path / 's.html'}" in out
    assert embedded(tmp_path / "s.html")["nRobots"] == 4


def _bad_inputs(tmp_path):
    hs.save_trace(tmp_path / "good.npz", trace_of("one"))
    (tmp_path / "text.npz").write_text("not a zip")
    (tmp_path / "t.txt").write_text("x")
    np.savez(tmp_path / "partial.npz", positions=np.zeros((1, 2, 1, 2)))
    good = str(tmp_path / "good.npz")
    return [
        (["view", str(tmp_path / "missing.npz")], "does not exist"),
        (["view", str(tmp_path / "t.txt")], ".npz"),
        (["view", str(tmp_path / "text.npz")], "cannot read"),
        (["view", str(tmp_path / "partial.npz")], "lacks required arrays"),
        (["view", good, "-o", str(tmp_path / "t.txt" / "r.html")], "is a file"),  # io makes missing folders
        (["view", good, "-o", str(tmp_path / "r.png")], ".html"),
        (["view", good, "--episode", "3"], "episode 3"),
    ]


def test_view_bad_input_is_one_line_exit_2(capsys, tmp_path):
    """Missing / non-.npz / incomplete traces, missing output dirs: one line, exit 2."""
    for argv, needle in _bad_inputs(tmp_path):
        code, out, err = run_cli(capsys, *argv)
        assert code == 2, argv
        assert err.startswith("error: ") and err.count("\n") == 1 and needle in err, (argv, err)
    assert not list(tmp_path.glob("*.html"))  # nothing written on bad input


def test_write_replay_refuses_a_bad_trace_dict(tmp_path):
    """The Python API names what is wrong (hetswarm.UserError), writing nothing."""
    trace = trace_of("one")
    del trace["headings"]
    with pytest.raises(hs.UserError, match="headings"):
        write_replay(trace, tmp_path / "r.html")
    with pytest.raises(hs.UserError, match="positions"):
        write_replay({**trace_of("one"), "positions": np.zeros((2, 3))}, tmp_path / "r.html")
    bad_order = {**trace_of("one"), "order": np.zeros((1, 7))}
    with pytest.raises(hs.UserError, match="disagree in length"):
        write_replay(bad_order, tmp_path / "r.html")
    with pytest.raises(hs.UserError, match="light"):
        write_replay({**trace_of("pair"), "light": np.zeros((1, 2, 3))}, tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()
