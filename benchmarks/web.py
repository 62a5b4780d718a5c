"""Speed of the clicking page (issue 15): a frame change, and a match round trip, in a real headless Chromium.

Frame change: from the key press to the new frame drawn on the canvas, for videos of 720p and 1080p (synthetic
broadcast clips written as MPEG-4) and the real Pose2Sim demo video (1080x1920 H.264, fetched into the cache with
``pip download --no-deps pose2sim==0.10.49``). Three cases: stepping to the next frame (the page prefetches the
next two), jumping to a frame the server has cached but the browser has not, and jumping to a frame nobody has
(the server decodes and encodes it). The baseline is OpenCV alone in-process: seek, decode and JPEG-encode a frame,
which every frame change would cost without the cache. Target: < 100 ms with the frames cached.

Frame change while the cache warms (in-process, ``Clip.jpeg``): the page opened, the background warming started,
jumps to 8 uncached frames of the second half, 50 ms apart; the warming thread reading through its own twin of the
footage (as the page does) beside it sharing the page's one decoder (as it did before), where every jump moves the
decoder away from the warmer and back. Also the frames the warming thread encoded meanwhile (of 60 and 100).

Match round trip: the match button to the answer on the page, for teaching sets of 300, 1 000 and 3 000 rows and
3 annotated frames, beside ``match_annotations`` called directly (the baseline: the matcher's own time) and the
HTTP request alone. Target: < 1 s at 1 000 rows. The first match of a set reads and prepares it (with
``kind = "similarity"`` it builds its coarse index); it is shown apart.

    python benchmarks/web.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np

from base.joints import COCO17, LIMB_JOINTS
from match.annotations import AnnotatedFrame, Annotations, save_annotations
from match.config import MatchConfig
from match.result import Clicks
from match.run import match_annotations
from mitori.synthetic import batting_swing, body_proportions, broadcast_camera
from mitori.synthetic.broadcast import performances, query_body
from mitori.synthetic.broadcast_clip import render_broadcast_clip
from mitori.web.app import WebApp, load_library
from mitori.web.frames import open_clip
from mitori.web.server import start
from mitori.web.store import AnnotationStore
from teaching.teaching_set import TeachingSet
from triangulate.motion import Motion3D

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1500,950")
REAL_WHEEL = "pose2sim==0.10.49"
REAL_VIDEO = "Pose2Sim/Demo_SinglePerson/videos/cam01.mp4"


def browser():
    os.environ["SE_OFFLINE"] = "true"
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in (*FLAGS, f"--user-data-dir={tempfile.mkdtemp(prefix='mitori-bench-')}"):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service("/usr/bin/chromedriver"))


def real_video() -> Path | None:
    """The Pose2Sim demo's cam01.mp4 from the cache, downloaded and unzipped there when missing."""
    cache = Path(os.environ.get("MITORI_CACHE", Path.home() / ".cache" / "mitori" / "realdata"))
    root = cache / "pose2sim-0.10.49-py3-none-any"
    if not (root / REAL_VIDEO).exists():
        cache.mkdir(parents=True, exist_ok=True)
        done = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", "-d", str(cache),
                               REAL_WHEEL], capture_output=True)
        wheels = sorted(cache.glob("pose2sim-0.10.49-*.whl"))
        if done.returncode or not wheels:
            return None
        with zipfile.ZipFile(wheels[0]) as z:
            z.extractall(root)
    return root / REAL_VIDEO


def synthetic_video(folder: Path, height: int, frames: int) -> Path:
    swing = batting_swing(body_proportions(1.75), seed=0, name="swing")
    clip = render_broadcast_clip(swing, np.arange(60, 60 + frames), broadcast_camera(body_height_px=300.0))
    w = round(1920 * height / 1080)
    path = folder / f"clip_{height}p.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 60.0, (w, height))
    for image in clip.images:
        writer.write(cv2.resize(image, (w, height), interpolation=cv2.INTER_AREA) if height != 1080 else image)
    writer.release()
    return path


def decode_baseline(path: Path, frames) -> float:
    """Median ms to seek, decode and JPEG-encode one frame with OpenCV alone."""
    capture, times = cv2.VideoCapture(str(path)), []
    for i in frames:
        t = time.perf_counter()
        capture.set(cv2.CAP_PROP_POS_FRAMES, int(i))
        ok, image = capture.read()
        cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


_CHANGE = """const [target, done] = arguments, t0 = performance.now();
mitori.goTo(target);
(function poll() { if (mitori.drawn && mitori.drawn.frame === target) done(performance.now() - t0);
                   else requestAnimationFrame(poll); })();"""


def wait_ready(driver, what="!!mitori.drawn") -> None:
    end = time.monotonic() + 30
    while not driver.execute_script(f"return !!(window.mitori && mitori.ready && {what})"):
        if time.monotonic() > end:
            raise RuntimeError(f"the page never got ready ({what})")
        time.sleep(0.05)


def frame_change_rows(driver, path: Path, label: str, tmp: Path) -> list[tuple]:
    clip = open_clip(path)
    store = AnnotationStore(tmp / f"{label}.json", clip.size_wh, clip.frame_count, 60.0)
    server = start(WebApp("annotate", clip=clip, store=store))
    n, rng = clip.frame_count, np.random.default_rng(0)
    for i in range(n // 2):        # warm the server's cache with the first half of the frames only
        clip.jpeg(i)
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": True})   # only the page's own cache
    driver.get(server.url)
    wait_ready(driver)
    step = [driver.execute_async_script(_CHANGE, i) for i in range(1, n // 2)]
    # Jump targets 4 apart, so that no target is among the neighbours the page prefetched for an earlier one.
    jumps = [int(i) for i in rng.permutation(np.arange(2, n // 2, 4))]
    cold = [int(i) for i in rng.permutation(np.arange(n // 2 + 1, n, 4))]
    driver.refresh()               # a fresh page: its image cache is empty, the server's is warm
    wait_ready(driver)
    jump = [driver.execute_async_script(_CHANGE, i) for i in jumps]
    uncached = [driver.execute_async_script(_CHANGE, i) for i in cold]
    server.shutdown()
    server.server_close()
    base = decode_baseline(path, cold)
    size = f"{clip.size_wh[0]}x{clip.size_wh[1]}"
    driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": False})
    return [(label, size, case, len(v), float(np.median(v)), float(np.max(v)), base)
            for case, v in (("next frame", step), ("jump, server cached", jump), ("jump, uncached", uncached))]


class _SharedReader:
    """The warming thread reading through the page's own decoder (the page's design before Footage.twin)."""

    def __init__(self, clip):
        self.read, self.close = clip.image, lambda: None


def warming_rows(path: Path, label: str, repeats: int) -> list[tuple]:
    out = []
    for design in ("shared decoder", "own twin"):
        times, warmed = [], []
        for rep in range(repeats):
            clip = open_clip(path)
            if design == "shared decoder":
                clip.footage.twin = lambda clip=clip: _SharedReader(clip)
            clip.warm()
            n = clip.frame_count
            for target in np.random.default_rng(rep).permutation(np.arange(n // 2, n))[:8]:
                time.sleep(0.05)
                t = time.perf_counter()
                clip.jpeg(int(target))
                times.append(1000 * (time.perf_counter() - t))
            warmed.append(len(clip._jpegs) - 8)       # frames the warming thread encoded meanwhile
            clip.close()
        out.append((label, design, len(times), float(np.median(times)), float(np.max(times)), np.mean(warmed)))
    return out


def teaching_set(path: Path, rows: int) -> Path:
    """A set of exactly ``rows`` rows: the three motions by bodies of other proportions, the last one cut."""
    rng, motions, total, seed = np.random.default_rng(1), [], 0, 0
    while total < rows:
        for m in performances(query_body(rng) if seed else body_proportions(1.75), seed):
            take = min(m.n_frames, rows - total)
            if take > 0:
                motions.append(Motion3D(m.xyz[:take], m.joint_names, m.fps, f"{m.name}_{seed}"))
                total += take
        seed += 1
    with TeachingSet(path, "w") as ts:
        for m in motions:
            ts.add_motion(m)
    return path


def clicks(path: Path) -> Annotations:
    swing = batting_swing(body_proportions(1.75), seed=0, name="swing")
    camera, rows, rng = broadcast_camera(body_height_px=300.0), [COCO17.index(j) for j in LIMB_JOINTS], \
        np.random.default_rng(2)
    xy = [camera.project(swing.xyz[k, rows])[0] + rng.normal(0, 2, (12, 2)) for k in (80, 84, 88)]
    frames = tuple(AnnotatedFrame(Clicks(LIMB_JOINTS, p, camera.image_wh[0], frame=i), "c") for i, p in enumerate(xy))
    notes = Annotations(tuple(camera.image_wh[0]), 60.0, frames)
    save_annotations(notes, path)
    return notes


def match_rows(driver, sizes, tmp: Path, repeats: int) -> list[tuple]:
    out = []
    images = tmp / "frames"
    images.mkdir()
    for i in range(3):
        cv2.imwrite(str(images / f"{i}.png"), np.zeros((1080, 1920, 3), np.uint8))
    for rows in sizes:
        teaching = teaching_set(tmp / f"set_{rows}.h5", rows)
        library, conf = load_library(teaching), MatchConfig()
        notes_path = tmp / f"clicks_{rows}.json"
        notes = clicks(notes_path)
        first = time.perf_counter()
        match_annotations(conf, teaching, notes, library)
        first = 1000 * (time.perf_counter() - first)
        direct = []
        for _ in range(repeats):
            t = time.perf_counter()
            match_annotations(conf, teaching, notes, library)
            direct.append(1000 * (time.perf_counter() - t))
        clip = open_clip(images)
        store = AnnotationStore(tmp / f"page_{rows}.json", clip.size_wh, clip.frame_count, 60.0)
        store.save({"image_size": [1920, 1080], "fps": 60.0, "frames": [
            {"frame": f.clicks.frame, "clip": "c", "points": dict(zip(f.clicks.joint_names, f.clicks.xy.tolist()))}
            for f in notes.frames]})
        server = start(WebApp("annotate", clip=clip, store=store, teaching=teaching, library=library))
        driver.get(server.url)
        wait_ready(driver, "true")
        page = []
        for k in range(repeats):
            driver.find_element("id", "match").click()
            while driver.execute_script("return mitori.matches || 0") < k + 1:
                time.sleep(0.01)
            page.append(driver.execute_script("return mitori.lastMatchMs"))
        server.shutdown()
        server.server_close()
        out.append((rows, first, float(np.median(direct)), float(np.median(page)), float(max(page))))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and sizes")
    args = parser.parse_args()
    if not Path("/usr/bin/chromium").exists():
        sys.exit("benchmarks/web.py needs Chromium: apt-get install chromium chromium-driver")
    tmp = Path(tempfile.mkdtemp(prefix="mitori-web-bench-"))
    driver = browser()
    try:
        videos = [(f"synthetic {h}p", synthetic_video(tmp, h, 32 if args.quick else 60)) for h in (720, 1080)]
        real = real_video()
        videos += [("real (Pose2Sim cam01)", real)] if real else []
        rows = [r for label, path in videos for r in frame_change_rows(driver, path, label, tmp)]
        print("frame change: key to frame drawn, headless Chromium, ms (2-core machine shared with other sessions)")
        print(f"{'video':<22} {'size':>10} {'case':<20} {'n':>3} {'median':>7} {'max':>7} {'OpenCV alone':>13} "
              f"{'ratio':>6}")
        for label, size, case, n, med, worst, base in rows:
            print(f"{label:<22} {size:>10} {case:<20} {n:>3} {med:7.1f} {worst:7.1f} {base:13.1f} {med / base:6.2f}")
        if not real:
            print("(real row missing: pip download of pose2sim failed)")
        print("\nframe change while the cache warms, in-process, ms per jump to an uncached frame")
        print(f"{'video':<22} {'warming thread reads':<22} {'n':>3} {'median':>7} {'max':>7} {'frames warmed':>14}")
        for label, design, n, med, worst, warmed in [r for label, path in videos[1:]
                                                     for r in warming_rows(path, label, 2 if args.quick else 3)]:
            print(f"{label:<22} {design:<22} {n:>3} {med:7.1f} {worst:7.1f} {warmed:14.1f}")
        sizes = (300, 1000) if args.quick else (300, 1000, 3000)
        print("\nmatch round trip, 3 annotated frames, ms")
        print(f"{'rows':>6} {'first (index)':>14} {'matcher alone':>14} {'page median':>12} {'page max':>9} "
              f"{'page/matcher':>13}")
        for n, first, direct, page, worst in match_rows(driver, sizes, tmp, 3 if args.quick else 5):
            print(f"{n:>6} {first:14.0f} {direct:14.0f} {page:12.0f} {worst:9.0f} {page / direct:13.2f}")
    finally:
        driver.quit()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
