"""The replay page in a real headless Chromium (Debian's `chromium`, driven by Playwright; docs/viewer.md)."""

from __future__ import annotations

import base64
import io
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hetswarm.report.style import GROUP_COLOURS
from hetswarm.report.viewer import write_replay
from test_viewer_traces import trace_of

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright for Python is not installed")
if not Path(CHROMIUM).is_file():
    pytest.skip("Debian's chromium is not installed (apt-get install chromium)", allow_module_level=True)

ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"

# the arena canvas as a PNG data URL (much faster to pass back than its pixel array)
CANVAS_PNG = "document.getElementById('arena').toDataURL('image/png')"


def rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield chromium
        chromium.close()


def open_replay(browser, path: Path):
    """A page showing `path` from its file:// URL, with its console errors collected in page.errors."""
    page = browser.new_page(viewport={"width": 820, "height": 1000}, device_scale_factor=1)
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(path.resolve().as_uri())
    page.wait_for_function("window.hetswarmViewer && window.hetswarmViewer.fieldLoaded()", timeout=10_000)
    return page


def canvas_pixels(page) -> np.ndarray:
    """The arena canvas as (rows, cols, 3) RGB, read back from the page."""
    url = page.evaluate(CANVAS_PNG)
    image = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB")
    return np.asarray(image, dtype=np.int64)


@pytest.fixture(scope="module")
def pair(browser, tmp_path_factory):
    trace = trace_of("pair")
    path = write_replay(trace, tmp_path_factory.mktemp("replay") / "pair.html", episode=1)
    page = open_replay(browser, path)
    yield page, trace
    assert page.errors == [], page.errors
    page.close()


def test_canvas_is_not_blank_and_shows_the_group_colours(pair):
    """The arena canvas is drawn (field, many colours) and both group colours appear."""
    page, _ = pair
    page.evaluate("window.hetswarmViewer.seek(0)")
    pixels = canvas_pixels(page)
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100  # a light field, not a flat fill
    for k in (0, 1):
        close = np.abs(pixels - rgb(GROUP_COLOURS[k])).max(axis=-1) <= 12
        assert close.sum() >= 20, f"group {k}'s colour {GROUP_COLOURS[k]} is not on the canvas"


def test_play_advances_the_time_readout(pair):
    """Space plays: after a while the simulated time and its readout have moved on; space pauses."""
    page, _ = pair
    page.evaluate("window.hetswarmViewer.seek(0)")
    before = page.inner_text("#clock")
    page.keyboard.press("Space")
    page.wait_for_function("window.hetswarmViewer.time > 0.5", timeout=5_000)
    page.keyboard.press("Space")
    assert page.evaluate("window.hetswarmViewer.playing") is False
    assert page.inner_text("#clock") != before
    assert float(page.inner_text("#clock").split()[2]) >= 0.5


def test_play_button_and_arrow_keys(pair):
    """The Play button toggles playback; → and ← step one frame, shift+→ ten."""
    page, _ = pair
    page.evaluate("window.hetswarmViewer.seek(5)")
    page.keyboard.press("ArrowRight")
    assert page.evaluate("window.hetswarmViewer.frame") == 6
    page.keyboard.press("Shift+ArrowRight")
    assert page.evaluate("window.hetswarmViewer.frame") == 16
    page.keyboard.press("ArrowLeft")
    assert page.evaluate("window.hetswarmViewer.frame") == 15
    page.click("#play")
    assert page.evaluate("window.hetswarmViewer.playing") is True
    page.click("#play")
    assert page.evaluate("window.hetswarmViewer.playing") is False
    # the button now has focus: space must still toggle exactly once per press
    page.keyboard.press("Space")
    assert page.evaluate("window.hetswarmViewer.playing") is True
    page.keyboard.press("Space")
    assert page.evaluate("window.hetswarmViewer.playing") is False
    # so must the slider: an arrow key steps one frame, not two
    page.focus("#timeline")
    frame = page.evaluate("window.hetswarmViewer.frame")
    page.keyboard.press("ArrowRight")
    assert page.evaluate("window.hetswarmViewer.frame") == frame + 1


def test_clicking_a_chart_jumps_to_that_time(pair):
    """A click in the middle of the l_t chart seeks to about half the episode."""
    page, trace = pair
    box = page.locator("#chart-light").bounding_box()
    pad_left, pad_right = 34, 8  # the chart's plot area (viewer.js)
    x = pad_left + 0.5 * (box["width"] - pad_left - pad_right)
    page.click("#chart-light", position={"x": x, "y": box["height"] / 2})
    assert abs(page.evaluate("window.hetswarmViewer.time") - trace["time"][-1] / 2) <= 0.15


def test_scrub_to_end_draws_robots_at_the_last_positions(pair):
    """The timeline's end shows every robot where the trace's last frame has it (§6)."""
    page, trace = pair
    page.evaluate("""() => { const t = document.getElementById('timeline');
                      t.value = t.max; t.dispatchEvent(new Event('input')); }""")
    assert page.evaluate("window.hetswarmViewer.frame") == trace["positions"].shape[1] - 1
    drawn = np.array(page.evaluate("window.hetswarmViewer.robotsOnCanvas()"))
    last = trace["positions"][1, -1]
    expected = np.array(
        [page.evaluate("([x, y]) => window.hetswarmViewer.worldToCanvas(x, y)", [float(x), float(y)]) for x, y in last]
    )
    assert np.abs(drawn - expected).max() < 0.5
    # and the pixel under each robot's centre has its group's colour (robots may overlap a little)
    pixels = canvas_pixels(page)
    groups = trace["groups"]
    hits = [
        np.abs(pixels[int(py), int(px)] - rgb(GROUP_COLOURS[groups[i]])).max() <= 40 for i, (px, py) in enumerate(drawn)
    ]
    assert np.mean(hits) >= 0.75, hits
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "viewer.png"
    page.evaluate("window.hetswarmViewer.select(0)")
    page.screenshot(path=str(shot), full_page=True)
    print(f"screenshot: {shot}")


def test_between_frames_robots_are_drawn_between_their_positions(pair):
    """Playback glides: a quarter of the way from frame 10 to 11, each robot is a quarter of the way."""
    page, trace = pair
    t10, t11 = (float(t) for t in trace["time"][10:12])
    page.evaluate("(t) => window.hetswarmViewer.seekTime(t)", t10 + 0.25 * (t11 - t10))
    drawn = np.array(page.evaluate("window.hetswarmViewer.robotsOnCanvas()"))
    a, b = trace["positions"][1, 10], trace["positions"][1, 11]

    def to_canvas(p):
        return page.evaluate("([x, y]) => window.hetswarmViewer.worldToCanvas(x, y)", [float(p[0]), float(p[1])])

    expected = np.array([to_canvas(p) for p in a + 0.25 * (b - a)])
    assert np.abs(drawn - expected).max() < 0.5
    assert page.evaluate("window.hetswarmViewer.frame") == 10


def test_clicking_a_robot_shows_its_sensing_range(pair):
    """A click on a robot selects it: the info line names it; the sensing-range toggle hides the circle."""
    page, _ = pair
    page.evaluate("window.hetswarmViewer.seek(10)")
    x, y = page.evaluate("window.hetswarmViewer.robotsOnCanvas()[2]")
    page.click("#arena", position={"x": x, "y": y})
    assert page.inner_text("#info").startswith("robot 2 ")
    with_range = canvas_pixels(page)
    page.click("#sensing")
    without = canvas_pixels(page)
    assert np.abs(with_range - without).sum() > 0
    page.click("#sensing")


def test_no_console_errors(pair):
    """After all the above on one page, the browser reported no error."""
    page, _ = pair
    assert page.errors == [], page.errors


@pytest.mark.parametrize("kind", ["one", "three", "outside", "adaptive"])
def test_edge_traces_render_without_errors(browser, tmp_path, kind):
    """1 robot, K = 3 groups, robots outside the arena, adaptive networks: drawn, on the canvas, no errors."""
    trace = trace_of(kind)
    page = open_replay(browser, write_replay(trace, tmp_path / f"{kind}.html"))
    n_frames, n_robots = trace["positions"].shape[1:3]
    page.keyboard.press("End")
    drawn = np.array(page.evaluate("window.hetswarmViewer.robotsOnCanvas()"))
    width, height = page.evaluate(
        "[document.getElementById('arena').clientWidth, document.getElementById('arena').clientHeight]"
    )
    assert drawn.shape == (n_robots, 2)
    assert (drawn >= 0).all() and (drawn[:, 0] <= width).all() and (drawn[:, 1] <= height).all()
    pixels = canvas_pixels(page)
    colours = trace["network"][0, -1]
    hits = [
        np.abs(pixels[int(py), int(px)] - rgb(GROUP_COLOURS[colours[i]])).max() <= 40
        for i, (px, py) in enumerate(drawn)
    ]
    assert np.mean(hits) >= 0.75, (kind, hits)
    page.keyboard.press("Home")
    page.keyboard.press("Space")
    page.wait_for_function("window.hetswarmViewer.frame > 0", timeout=5_000)
    assert page.errors == [], page.errors
    page.close()
