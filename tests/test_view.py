"""``taut view``: the scene a run or a workspace folder gives, the plotly figure of it, and the page in a real
headless browser (Debian's chromium and chromium-driver, driven by selenium).

The geometry is checked against an independent computation: every cable of every frame must end at
``a_i`` and at ``p + R b_i`` with ``R`` from the logged quaternion through scipy's Rotation (the view's
own path goes through a batched einsum), the platform must be where the same formula puts it, and a
cable's colour must be the colour scale's at its tension.  The browser test loads the page from a file
(no server, no network), reads the figure's state from plotly's graph div, drags the time slider with
the mouse and compares the platform's drawn position with the log's at the instant the slider names.
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from system_packages import SystemPackage, require
from taut.cli import main
from taut.errors import ViewError
from taut.sim.log import load_log

pytestmark = pytest.mark.integration

plotly = pytest.importorskip("plotly", reason="taut view needs plotly (pip install \"taut[view]\")")

from taut.view.page import COLOUR_SCALE, FIGURE_ID, build_figure, write_page  # noqa: E402
from taut.view.scene import MAX_INSTANTS, load_scene  # noqa: E402

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
#: What the browser test needs of the system (tests/system_packages.py: a skip naming them, or a failure in CI).
BROWSER = (SystemPackage("chromium", programs=(CHROMIUM,)), SystemPackage("chromium-driver", programs=(CHROMEDRIVER,)))




@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("view-run") / "cogiro-pick"
    # 3.5 s: past the pick at 3 s, so that tensions change while the platform moves down and dwells
    assert main(["simulate", "cogiro-pick", "--duration", "3.5", "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


@pytest.fixture(scope="module")
def workspace_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("view-workspace") / "cogiro"
    assert main(["workspace", "cogiro", "--step", "0.6", "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


def _platform_points(log, ticks: np.ndarray) -> np.ndarray:
    """p + R b_i at the given ticks, one tick at a time through scipy (independent of the view's einsum)."""
    platform = np.asarray(log.metadata["platform_anchors"])
    return np.array([log["x"][k, :3] + Rotation.from_quat(log["quaternion"][k]).apply(platform) for k in ticks])


def test_run_scene_puts_cables_and_platform_where_the_log_says(run_folder):
    log = load_log(run_folder)
    scene = load_scene(run_folder)
    n = len(log.metadata["cable_names"])
    assert scene.n_cables == n == 8
    assert len(scene.times) == MAX_INSTANTS and scene.times[0] == log["t"][0] and scene.times[-1] == log["t"][-1]
    ticks = np.searchsorted(log["t"], scene.times)
    np.testing.assert_array_equal(log["t"][ticks], scene.times)
    expected = _platform_points(log, ticks)
    np.testing.assert_allclose(scene.platform, expected, atol=1e-12)
    np.testing.assert_allclose(scene.cables[:, :, 0], np.broadcast_to(log.metadata["frame_anchors"], expected.shape))
    np.testing.assert_allclose(scene.cables[:, :, -1], expected, atol=1e-12)
    np.testing.assert_array_equal(scene.tensions, log["tensions"][ticks])
    # the platform moves: P goes down 1 m between 0.5 s and 2.5 s
    assert scene.reference[0, 2] - scene.reference[-1, 2] > 0.9


def test_run_figure_has_one_trace_per_cable_and_a_frame_per_instant(run_folder):
    from plotly.colors import sample_colorscale

    scene = load_scene(run_folder)
    figure = build_figure(scene)
    meta = figure["layout"]["meta"]
    cables = [figure["data"][i] for i in meta["cable_traces"]]
    assert [trace["name"] for trace in cables] == [f"cable {name}" for name in scene.cable_names]
    assert len(figure["frames"]) == len(scene.times)
    low, high = float(scene.tensions.min()), float(scene.tensions.max())
    for k in (0, len(scene.times) // 2, len(scene.times) - 1):
        frame = figure["frames"][k]
        assert frame["traces"] == meta["cable_traces"] + [meta["platform_trace"], meta["reference_trace"]]
        for i, trace in enumerate(frame["data"][:scene.n_cables]):
            np.testing.assert_allclose([trace["x"][-1], trace["y"][-1], trace["z"][-1]], scene.platform[k, i],
                                       atol=1e-4)      # the page rounds coordinates to 0.1 mm
            where = (scene.tensions[k, i] - low) / (high - low)
            assert trace["line"]["color"] == sample_colorscale(COLOUR_SCALE, [where])[0]
        reference = frame["data"][scene.n_cables + 1]
        np.testing.assert_allclose([reference["x"][0], reference["y"][0], reference["z"][0]], scene.reference[k])
    steps = figure["layout"]["sliders"][0]["steps"]
    assert [step["args"][0][0] for step in steps] == [frame["name"] for frame in figure["frames"]]
    bar = next(trace for trace in figure["data"] if trace.get("marker", {}).get("showscale"))
    assert (bar["marker"]["cmin"], bar["marker"]["cmax"]) == (low, high)
    assert bar["marker"]["colorbar"]["title"]["text"] == "cable tension T (N)"


def test_workspace_scene_colours_the_feasible_cells_and_slices_them(workspace_folder):
    summary = json.loads((workspace_folder / "summary.json").read_text())
    scene = load_scene(workspace_folder)
    assert scene.cells is not None and scene.tensions is None and len(scene.times) == 1
    assert int(scene.cells.feasible.sum()) == summary["feasible_cells"] > 0
    centre = scene.cells.positions[scene.cells.feasible].mean(axis=0)
    np.testing.assert_allclose(scene.reference[0], centre)
    np.testing.assert_allclose(scene.platform[0], centre + np.asarray(summary["geometry"]["platform_anchors_m"]))
    figure = build_figure(scene)
    cells = [trace for trace in figure["data"] if trace["name"].startswith("cells at z")]
    assert sum(len(trace["x"]) for trace in cells) == summary["feasible_cells"]
    assert all(min(trace["marker"]["color"]) >= 0.0 for trace in cells)
    assert [trace["marker"]["showscale"] for trace in cells].count(True) == 1
    steps = figure["layout"]["sliders"][0]["steps"]
    assert len(steps) == len(cells) + 1 and steps[0]["label"] == "all"
    first = figure["data"].index(cells[0])
    for k, step in enumerate(steps[1:]):
        visible = step["args"][0]["visible"]
        shown = [i - first for i, v in enumerate(visible) if v and first <= i < first + len(cells)]
        assert shown == [k]
        assert sum(visible) == len(figure["data"]) - len(cells) + 1   # the robot and the frame stay
    assert [figure["data"][i]["name"] for i in figure["layout"]["meta"]["cable_traces"]] == \
        [f"cable {name}" for name in scene.cable_names]


def test_view_command_writes_a_page_that_works_offline(run_folder, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert main(["view", str(run_folder), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    html = out.read_text(encoding="utf-8")
    assert re.search(r"<script[^>]+src=", html) is None     # plotly.js is inside, nothing is fetched
    assert "Plotly.newPlot" in html and f'id="{FIGURE_ID}"' in html


def test_view_refuses_what_it_cannot_draw(tmp_path, capsys):
    with pytest.raises(ViewError, match="not a folder"):
        load_scene(tmp_path / "missing")
    with pytest.raises(ViewError, match="neither a closed-loop run"):
        load_scene(tmp_path)
    planar = tmp_path / "crane"
    assert main(["simulate", "crane-reduced", "--duration", "0.01", "--out", str(planar), "--quiet",
                 "--no-plots"]) == 0
    assert main(["view", str(planar)]) == 2
    assert "planar run; taut view draws spatial robots" in capsys.readouterr().err
    workspace = tmp_path / "ws"
    workspace.mkdir()
    (workspace / "summary.json").write_text(json.dumps({"robot": "cogiro"}))
    (workspace / "workspace.csv").write_text("x_m,y_m,z_m,feasible,margin_N\n")
    with pytest.raises(ViewError, match="no 'geometry'"):
        load_scene(workspace)


# --- the page in a real browser ---------------------------------------------------------------------------

#: Flags this machine needs for a headless chromium that touches no network and no profile of its own.
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--enable-unsafe-swiftshader", "--window-size=1200,900")


@pytest.fixture(scope="module")
def browser():
    require(BROWSER, "the browser test of taut view")
    webdriver = pytest.importorskip("selenium.webdriver", reason="the browser test needs selenium (the test extra)")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="taut-chromium-")
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(240)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _wait(driver, script: str, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for: {script}")


GRAPH = f"document.getElementById('{FIGURE_ID}')"


def _errors(driver) -> list[str]:
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def _screenshot_statistics(png: bytes) -> tuple[float, float, int]:
    """Grey-level standard deviation, share of pixels that are not the page's background, distinct colours."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    grey = image.mean(axis=2)
    background = np.median(image.reshape(-1, 3), axis=0)
    drawn = np.abs(image - background).sum(axis=2) > 30
    colours = len(np.unique(image.reshape(-1, 3).astype(np.uint8), axis=0))
    return float(grey.std()), float(drawn.mean()), colours


def test_run_page_in_the_browser(run_folder, tmp_path, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    log = load_log(run_folder)
    page = write_page(load_scene(run_folder), tmp_path / "run.html")
    browser.get(page.as_uri())
    _wait(browser, f"var g = {GRAPH}; return !!(g && g._fullLayout && g._fullLayout.scene && g.data);")
    assert _errors(browser) == []
    state = browser.execute_script(f"""var g = {GRAPH}; var m = g.layout.meta;
        return {{n: g.data.length, cables: m.cable_traces.map(i => g.data[i].name), platform: m.platform_trace,
                 frames: g._transitionData._frames.length, steps: g.layout.sliders[0].steps.length}};""")
    assert state["cables"] == [f"cable {name}" for name in log.metadata["cable_names"]]
    assert state["frames"] == state["steps"] == MAX_INSTANTS

    def platform_now() -> np.ndarray:
        xyz = browser.execute_script(f"var t = {GRAPH}.data[{state['platform']}]; return [t.x, t.y, t.z];")
        return np.array([[np.nan if v is None else v for v in axis] for axis in xyz], dtype=float)

    before = platform_now()
    # Click the slider's rail three quarters of the way along, as a user would.
    rail = browser.find_element(By.CSS_SELECTOR, f"#{FIGURE_ID} .slider-rail-rect")
    ActionChains(browser).move_to_element_with_offset(rail, int(0.25 * rail.size["width"]), 0).click().perform()
    active = _wait(browser, f"var a = {GRAPH}._fullLayout.sliders[0].active; return a > 0 ? a : null;")
    _wait(browser, f"return {GRAPH}.data[{state['platform']}].z[0] !== {before[2, 0]};")
    after = platform_now()
    instant = browser.execute_script(f"return {GRAPH}.layout.sliders[0].steps[{active}].args[0][0];")
    moved = np.nanmax(np.abs(after - before))
    assert moved > 0.5, f"the platform moved {moved} m"
    # The drawn platform is the log's at the instant the slider chose (the frame's name: t to 1 ms, a tick).
    tick = int(np.argmin(np.abs(log["t"] - float(instant))))
    assert abs(log["t"][tick] - float(instant)) < 5e-4
    expected = _platform_points(log, np.array([tick]))[0]
    drawn = after[:, ~np.isnan(after[0])]
    for point in expected:
        assert np.min(np.linalg.norm(drawn.T - point, axis=1)) < 2e-4     # the page rounds to 0.1 mm
    assert _errors(browser) == []
    grey_std, drawn_share, colours = _screenshot_statistics(browser.get_screenshot_as_png())
    assert grey_std > 10.0 and drawn_share > 0.05 and colours > 100, (grey_std, drawn_share, colours)


def test_workspace_page_in_the_browser(workspace_folder, tmp_path, browser):
    page = write_page(load_scene(workspace_folder), tmp_path / "workspace.html")
    browser.get(page.as_uri())
    _wait(browser, f"var g = {GRAPH}; return !!(g && g._fullLayout && g._fullLayout.scene && g.data);")
    assert _errors(browser) == []
    shown = browser.execute_script(f"""var g = {GRAPH};
        return g.data.filter(t => t.name.startsWith('cells at z')).map(t => t.x.length);""")
    summary = json.loads((workspace_folder / "summary.json").read_text())
    assert sum(shown) == summary["feasible_cells"]
    grey_std, drawn_share, colours = _screenshot_statistics(browser.get_screenshot_as_png())
    assert grey_std > 10.0 and drawn_share > 0.05 and colours > 100, (grey_std, drawn_share, colours)
