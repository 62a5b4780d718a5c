"""The page in a real headless Chromium (Debian's ``chromium`` and ``chromium-driver``, driven by Selenium).

On the synthetic broadcast clip (known camera, known joint pixels) the test clicks the 12 limb joints on 3 frames:
frame 0 zoomed and panned, frame 1 with a joint skipped (and one joint dragged, one click undone), frame 2 swapped
left/right; the saved JSON equals the clicked pixels; a reload shows the clicks again; the match button returns
the frame each image shows; ``mitori view`` shows a command-line result. Screenshots go to the test's tmp dir
(and to ``$MITORI_SCREENSHOTS`` when set), for a person to look at.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from base.joints import mirror_name
from match.config import MatchConfig
from mitori.cli import main
from mitori.web.app import CLICK_ORDER, WebApp, load_library, view_app
from mitori.web.frames import open_clip
from mitori.web.proposals import Proposer
from mitori.web.server import start
from mitori.web.store import AnnotationStore

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
# The closed network makes Chromium stall on its background services without these.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1500,950")
SKIPPED = "left_wrist"               # frame 1: not visible
DRAGGED = "right_knee"               # frame 1: corrected by dragging


@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        pytest.skip("Chromium is not installed (apt-get install chromium chromium-driver)")
    os.environ["SE_OFFLINE"] = "true"       # Selenium Manager never downloads (the paths below skip it anyway)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    profile = tempfile.mkdtemp(prefix="mitori-chromium-")
    for flag in (*FLAGS, f"--user-data-dir={profile}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def shoot(driver, tmp_path, name):
    path = tmp_path / f"{name}.png"
    driver.save_screenshot(str(path))
    if os.environ.get("MITORI_SCREENSHOTS"):
        Path(os.environ["MITORI_SCREENSHOTS"]).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(os.environ["MITORI_SCREENSHOTS"]) / path.name)
    return path


def wait(driver, script, timeout=15.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(f"return {script}")
        if value:
            return value
        time.sleep(0.05)
    answer, status = driver.execute_script("var a = document.getElementById('answer'), s = "
                                           "document.getElementById('status'); "
                                           "return [a && a.textContent, s && s.textContent]")
    raise AssertionError(f"timed out waiting for {script} (the answer panel says {answer!r}, the status line "
                         f"{status!r})")


def client(driver, x, y):
    """Image pixel -> the client coordinates (CSS px, fractional) where the page draws it."""
    return driver.execute_script(
        "const r = document.getElementById('frame').getBoundingClientRect();"
        "const [sx, sy] = mitori.toScreen(arguments[0], arguments[1]); return [r.left + sx, r.top + sy];",
        float(x), float(y))


def mouse(driver, kind, x, y, button="left"):
    driver.execute_cdp_cmd("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": button,
                                                        "buttons": 1 if kind != "mouseReleased" else 0,
                                                        "clickCount": 1})


def click_at(driver, xy):
    x, y = client(driver, *xy)
    mouse(driver, "mousePressed", x, y)
    mouse(driver, "mouseReleased", x, y)


def drag(driver, start, end, steps=5):
    mouse(driver, "mousePressed", *start)
    for t in np.linspace(0, 1, steps + 1)[1:]:
        mouse(driver, "mouseMoved", start[0] + t * (end[0] - start[0]), start[1] + t * (end[1] - start[1]))
    mouse(driver, "mouseReleased", *end)


def answer_is(frame, motion, teaching_frame):
    """JS: the answer panel names ``frame``'s choice."""
    return (f"/^frame {frame} .*\u2192 {motion} frame {teaching_frame}\\n/"
            ".test(document.getElementById('answer').textContent)")


def key(driver, k):
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(driver).send_keys(k).perform()


def saved(out: Path, frames: int) -> dict:
    """The annotation file once it holds ``frames`` frames (saves are asynchronous)."""
    end = time.monotonic() + 10
    while time.monotonic() < end:
        if out.exists():
            doc = json.loads(out.read_text())
            if len(doc["frames"]) == frames:
                return doc
        time.sleep(0.05)
    raise AssertionError(f"{out} never held {frames} frames")


@pytest.fixture
def page(browser, scene, tmp_path):
    root, clip, teaching = scene
    frames = open_clip(root / "frames")
    out = tmp_path / "clicks.json"
    store = AnnotationStore(out, frames.size_wh, frames.frame_count, 60.0, frames.image_path)
    # Noise-free clicks: without smoothing the answer is the exact frame (see test_web_server.EXACT).
    app = WebApp("annotate", clip=frames, store=store, teaching=teaching, library=load_library(teaching),
                 match_config=MatchConfig(smoothing="none"))
    servers = [start(app)]
    browser.get(servers[0].url)
    wait(browser, "window.mitori && window.mitori.ready")
    yield browser, servers, out, clip
    for server in servers:
        server.shutdown()
        server.server_close()


def zoom_on(driver, clip, k, steps):
    """Wheel-zoom ``steps`` times (x1.25 each) about the player's hips in image ``k``."""
    hips = (clip.pixel(k, "left_hip") + clip.pixel(k, "right_hip")) / 2
    at = client(driver, *hips)
    for _ in range(steps):
        driver.execute_cdp_cmd("Input.dispatchMouseEvent", {"type": "mouseWheel", "x": at[0], "y": at[1],
                                                            "deltaX": 0, "deltaY": -100})
    return hips


def annotate_three_frames(driver, clip, out):
    """Click frame 0 zoomed and panned, frame 1 with a skip, a drag and an undo, frame 2 then swap it; the clip
    id and fps set on the page."""
    for field, text in (("clip-id", "batter_1"), ("fps", "59.94")):
        box = driver.find_element("id", field)
        driver.execute_script("arguments[0].select()", box)
        box.send_keys(text + "\ue004")                     # over the selection, then tab: the change event
    hips = zoom_on(driver, clip, 0, 4)
    empty = client(driver, hips[0] + 150, hips[1] + 120)
    drag(driver, empty, (empty[0] - 120, empty[1] - 70))
    view = driver.execute_script("return mitori.view")
    assert view["s"] > 1.2 and abs(view["ox"]) > 1        # zoomed in (1.25^4 of the fit) and moved
    for joint in CLICK_ORDER:
        click_at(driver, clip.pixel(0, joint))
    key(driver, "0")                                       # back to the whole frame
    key(driver, "\ue014")                                  # arrow right: frame 1
    for joint in CLICK_ORDER:
        if joint == SKIPPED:
            key(driver, "s")
        elif joint == DRAGGED:                             # placed off by (12, -8) px, corrected below
            click_at(driver, clip.pixel(1, joint) + [12.0, -8.0])
        else:
            click_at(driver, clip.pixel(1, joint))
    click_at(driver, clip.pixel(1, "nose"))                # a stray click places the skipped joint...
    key(driver, "z")                                       # ...and is undone
    drag(driver, client(driver, *(clip.pixel(1, DRAGGED) + [12.0, -8.0])), client(driver, *clip.pixel(1, DRAGGED)))
    key(driver, "\ue014")                                  # frame 2
    for joint in CLICK_ORDER:
        click_at(driver, clip.pixel(2, joint))
    key(driver, "w")                                       # swap left/right in this frame


def test_click_save_reload_match(page, tmp_path):
    driver, page, out, clip = page
    server = page[0]
    annotate_three_frames(driver, clip, out)
    shoot(driver, tmp_path, "annotate_swapped_frame")
    doc = saved(out, 3)
    assert wait(driver, "!mitori.saving && !mitori.dirty")
    doc = json.loads(out.read_text())
    points = {f["frame"]: f["points"] for f in doc["frames"]}
    assert doc["fps"] == 59.94 and {f["clip"] for f in doc["frames"]} == {"batter_1"}
    assert set(points[0]) == set(CLICK_ORDER) and set(points[1]) == set(CLICK_ORDER) - {SKIPPED}
    errors = [np.subtract(points[0][j], clip.pixel(0, j)) for j in CLICK_ORDER]
    errors += [np.subtract(points[1][j], clip.pixel(1, j)) for j in CLICK_ORDER if j != SKIPPED]
    errors += [np.subtract(points[2][mirror_name(j)], clip.pixel(2, j)) for j in CLICK_ORDER]
    # Clicks and the drag are dispatched at fractional CSS pixels, so the saved pixels are the clicked ones up to
    # the browser's coordinate precision: measured max error 2.4e-5 px at zoom 0.55 and 1.35.
    assert np.abs(errors).max() < 0.5

    for relaunch in (False, True):          # the page reloaded; then a new launch resuming the file from disk
        if relaunch:
            server = start(WebApp("annotate", clip=server.app.clip, teaching=server.app.teaching,
                                  store=AnnotationStore(out, (1920, 1080), 3, 30.0), library=server.app.library,
                                  match_config=server.app.match_config))
            page.append(server)
            driver.get(server.url)
        else:
            driver.refresh()
        wait(driver, "window.mitori && window.mitori.ready")
        again = driver.execute_script("return Object.fromEntries([...mitori.marks].map(([f, m]) => [f, m.points]))")
        assert {int(f): p for f, p in again.items()} == points
        assert ("resumed" if relaunch else "reloaded") in driver.find_element("id", "status").text
        assert len(driver.find_elements("css selector", "#marks span")) == 3

    driver.find_element("id", "match").click()
    wait(driver, "mitori.matches === 1", timeout=30)
    results = driver.execute_script("return mitoriResults.frames")
    assert [(r["query_frame"], r["motion"], r["teaching_frame"]) for r in results] == [
        (0, "swing", 80), (1, "swing", 84), (2, "swing", 88)]
    assert [r["swapped"] for r in results] == [False, False, True]
    assert driver.execute_script("return mitori.frame") == 0
    key(driver, "]")
    key(driver, "]")                                       # the next annotated frame, twice
    wait(driver, answer_is(2, "swing", 88))
    assert "left/right swapped" in driver.find_element("id", "flags").text
    rival = results[2]["runner_up"]                        # the answer names the runner-up's teaching frame
    assert f"runner-up: {rival['motion']} frame {rival['teaching_frame']} (" in driver.find_element("id", "answer").text
    before = driver.execute_script("return mitoriResults.rot")
    pose = driver.find_element("id", "pose3d").rect
    drag(driver, (pose["x"] + 100, pose["y"] + 160), (pose["x"] + 180, pose["y"] + 140))
    assert driver.execute_script("return mitoriResults.rot") != before          # the 3D view turned
    # The answer panel opened below the frame: the canvas's pixels follow its new size (no stretched drawing).
    assert driver.execute_script("const c = document.getElementById('frame'), d = devicePixelRatio;"
                                 "return [c.width, c.height]") == driver.execute_script(
        "const c = document.getElementById('frame'), d = devicePixelRatio;"
        "return [Math.round(c.clientWidth * d), Math.round(c.clientHeight * d)]")
    key(driver, "f")                                       # zoom onto the clicked player
    assert driver.execute_script("return mitori.view.s") > 1.0      # the whole frame is 0.55
    shoot(driver, tmp_path, "annotate_matched")

    # 3-tap smoothing (the default for frames without a clip id; these share one, which by default matches them
    # jointly): the curve minimised is the score's 3-tap mean, drawn over the grey score, and the chosen row is
    # its minimum (where the score's own minimum need not be).
    server.app.match_config = MatchConfig(smoothing="3tap")
    key(driver, "m")
    wait(driver, "mitori.matches === 2", timeout=30)
    wait(driver, "mitoriResults.drawn && mitoriResults.drawn.curves.length === 2")
    drawn, entry = driver.execute_script("return [mitoriResults.drawn, mitoriResults.shown]")
    assert drawn == {"frame": 2, "curves": ["scores", "smoothed_scores"], "bold": "smoothed_scores",
                     "chosen": entry["library_index"]}
    smoothed = np.array([np.inf if v is None else v for v in entry["smoothed_scores"]])
    assert entry["library_index"] == int(np.argmin(smoothed)) and entry["score"] == pytest.approx(smoothed.min())
    assert "(its 3-tap mean: the coloured curve's minimum)" in driver.find_element("id", "answer").text
    shoot(driver, tmp_path, "annotate_matched_3tap")


def test_view_shows_a_command_line_result(browser, scene, tmp_path):
    root, clip, teaching = scene
    notes = {"image_size": [1920, 1080], "fps": 60.0, "frames": [
        {"frame": k, "clip": "a", "points": {j: clip.pixel(k, j).tolist() for j in CLICK_ORDER}} for k in range(3)]}
    (tmp_path / "clicks.json").write_text(json.dumps(notes))
    result = tmp_path / "result.json"
    assert main(["match", str(teaching), str(tmp_path / "clicks.json"), "-o", str(result),
                 "--set", "match.smoothing=none"]) == 0
    server = start(view_app(result, open_clip(root / "frames")))
    try:
        browser.get(server.url)
        wait(browser, "window.mitori && window.mitori.ready")
        wait(browser, answer_is(0, "swing", 80))
        assert browser.find_element("id", "pose3d").is_displayed()
        assert browser.execute_script("return mitoriResults.rows.motions") == ["swing", "squat"]
        rows = len(browser.execute_script("return mitoriResults.rows.frame_index"))
        assert browser.execute_script("return mitoriResults.shown.scores.length") == rows     # the curve's values
        assert browser.find_element("id", "match").get_attribute("disabled") == "true"
        key(browser, "\ue014")
        wait(browser, answer_is(1, "swing", 84))
        key(browser, "f")
        wait(browser, "mitori.drawn && mitori.drawn.frame === 1")          # the frame's image is drawn
        shoot(browser, tmp_path, "view_result")
    finally:
        server.shutdown()
        server.server_close()


class FixedBackend:
    """A :class:`~capture.detect.backend.PoseBackend` that 'finds' one person at given pixels of the whole frame."""

    name, joint_names = "fixed", CLICK_ORDER

    def __init__(self, xy: dict, size_wh):
        self.xy, self.size_wh = np.array([xy[j] for j in CLICK_ORDER], float), tuple(size_wh)

    def detect(self, image, tracked, wanted, time_s=0.0):
        from capture.detect import People

        assert image.shape[1::-1] == self.size_wh            # asked about the whole frame (nothing clicked)
        return People(self.xy[None], np.full((1, 12), 0.9), np.ones(1), np.full((1, 4), np.nan))


def test_detector_proposals_are_accepted_or_dragged(browser, scene, tmp_path):
    """``--detect``: proposals drawn as rings; ``a`` accepts them, a dragged one is accepted where it is dropped.
    The detector is replaced at the backend boundary (the PoseBackend protocol) by one that returns the true
    pixels + 3 px; tests/web/test_web_proposals.py runs the real one."""
    root, clip, _ = scene
    truth = {j: clip.pixel(0, j) + 3.0 for j in CLICK_ORDER}
    truth["left_knee"] = clip.pixel(0, "left_knee") + [15.0, -10.0]     # a bad proposal, corrected by a drag
    frames = open_clip(root / "frames")
    out = tmp_path / "clicks.json"
    server = start(WebApp("annotate", clip=frames, proposer=Proposer(backend=FixedBackend(truth, frames.size_wh)),
                          store=AnnotationStore(out, frames.size_wh, frames.frame_count, 60.0)))
    try:
        browser.get(server.url)
        wait(browser, "window.mitori && mitori.ready && mitori.proposals.has(0)")
        assert not out.exists()                              # proposals are not clicks until accepted
        assert "12 joints proposed" in browser.find_element("id", "status").text
        key(browser, "f")                                    # zoom onto the proposals
        wait(browser, "mitori.drawn && mitori.drawn.frame === 0")
        shoot(browser, tmp_path, "annotate_proposals")
        start_at = client(browser, *truth["left_knee"])
        drag(browser, start_at, client(browser, *clip.pixel(0, "left_knee")))
        key(browser, "a")
        doc = saved(out, 1)
        assert wait(browser, "!mitori.saving && !mitori.dirty")
        points = json.loads(out.read_text())["frames"][0]["points"]
        assert set(points) == set(CLICK_ORDER)
        np.testing.assert_allclose(points["left_knee"], clip.pixel(0, "left_knee"), atol=1e-3)
        for j in set(CLICK_ORDER) - {"left_knee"}:
            np.testing.assert_allclose(points[j], truth[j], atol=1e-9)
        assert doc["fps"] == 60.0
        shoot(browser, tmp_path, "annotate_proposals_accepted")
    finally:
        server.shutdown()
        server.server_close()
