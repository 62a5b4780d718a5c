"""Random access into videos (capture.footage.VideoFile): milliseconds per frame for the ways a tool asks for frames.

Patterns over a clip of F frames (seeded): ``forward 1`` (stepping on), ``ahead 5-40`` (jumps forward by 5..40
frames), ``back 1-10`` (jumps back by 1..10), ``random`` (any frame). Each read decodes (the frame cache is off).
Readers, side by side:

- ``OpenCV seek``: one ``cv2.VideoCapture``, ``CAP_PROP_POS_FRAMES`` set whenever the frame is not the next one
  (what the web page read frames with before it read through capture.footage): the baseline;
- ``fixed rule``: VideoFile without its keyframe list: grab up to GRAB_AHEAD = 48 frames ahead, otherwise seek;
- ``keyframes``: VideoFile as it is: the way (grab forward, seek, reopen) that decodes the fewest frames, from the
  keyframes its packet scan found.

Videos: synthetic broadcast clips written as MPEG-4 Part 2 (720p and 1080p, a keyframe every 12 frames) and the
real Pose2Sim demo's cam01 (H.264 1080x1920, one keyframe) and cam02 (VP9, keyframes at 0 and 60), fetched into the
cache with ``pip download --no-deps pose2sim==0.10.49`` when missing. Every frame read is checked against a plain
sequential decode.

    python benchmarks/footage.py [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from web import real_video, synthetic_video

from capture.footage.video import VideoFile

PATTERNS = ("forward 1", "ahead 5-40", "back 1-10", "random")


def pattern(name: str, n: int, reads: int, rng: np.random.Generator) -> list[int]:
    """Frame numbers to read, in order, from a decoder that has just read frame n // 2."""
    at, out = n // 2, []
    for _ in range(reads):
        step = {"forward 1": 1, "ahead 5-40": int(rng.integers(5, 41)), "back 1-10": -int(rng.integers(1, 11)),
                "random": int(rng.integers(0, n)) - at}[name]
        at = (at + step) % n
        out.append(at)
    return out


class OpenCVSeek:
    """The baseline: seek whenever the frame asked for is not the next one."""

    def __init__(self, path: Path):
        self.capture, self.next = cv2.VideoCapture(str(path)), 0

    def read(self, index: int) -> np.ndarray:
        if index != self.next:
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, frame = self.capture.read()
        self.next = index + 1
        return frame


def fixed_rule(path: Path) -> VideoFile:
    video = VideoFile(path, cache_frames=0)
    video.keyframes = None
    return video


def time_reads(reader, frames: list[int], truth: list[np.ndarray], start: int) -> tuple[float, float, int]:
    """Median wall-clock and CPU ms per read (CPU: all of the process's threads, FFmpeg's decoding threads included;
    steadier than wall-clock time on a machine others use too), and the frames that differ from a sequential
    decode."""
    reader.read(start)
    wall, cpu, wrong = [], [], 0
    for i in frames:
        t, c = time.perf_counter(), time.process_time()
        image = reader.read(i)
        wall.append(1000 * (time.perf_counter() - t))
        cpu.append(1000 * (time.process_time() - c))
        wrong += not np.array_equal(image, truth[i])
    return float(np.median(wall)), float(np.median(cpu)), wrong


def decode_all(path: Path) -> list[np.ndarray]:
    capture, frames = cv2.VideoCapture(str(path)), []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer reads")
    args = parser.parse_args()
    reads = 8 if args.quick else 20
    tmp = Path(tempfile.mkdtemp(prefix="mitori-footage-bench-"))
    try:
        videos = [(f"synthetic {h}p", synthetic_video(tmp, h, 90)) for h in (720, 1080)]
        real = real_video()
        if real:
            videos += [("real cam01 (H.264)", real), ("real cam02 (VP9)", real.with_name("cam02.mp4"))]
        readers = (("OpenCV seek", OpenCVSeek), ("fixed rule", fixed_rule),
                   ("keyframes", lambda p: VideoFile(p, cache_frames=0)))
        print("random access, ms per frame read: median wall-clock / median CPU, 2-core machine shared with other "
              "sessions")
        print(f"{'video':<20} {'keyframes':<16} {'pattern':<11} " + " ".join(f"{n:>15}" for n, _ in readers)
              + f" {'CPU keyframes/seek':>19}")
        for label, path in videos:
            truth, keys = decode_all(path), VideoFile(path).keyframes
            shown = "unknown" if keys is None else ",".join(map(str, keys[:4])) + ("..." if len(keys) > 4 else "")
            for name in PATTERNS:
                frames = pattern(name, len(truth), reads, np.random.default_rng(0))
                cells = [time_reads(make(path), frames, truth, len(truth) // 2) for _, make in readers]
                if any(c[2] for c in cells):
                    print(f"  wrong frames read: {[c[2] for c in cells]}")
                row = " ".join(f"{m:7.1f} /{c:6.1f}" for m, c, _ in cells)
                print(f"{label:<20} {shown:<16} {name:<11} {row} {cells[2][1] / cells[0][1]:19.2f}")
        if not real:
            print("(real rows missing: pip download of pose2sim failed)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
