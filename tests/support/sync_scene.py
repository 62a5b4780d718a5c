"""Test helper: a swing filmed by cameras that started at different moments (and frame rates)."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from capture.keypoints.tracks2d import Tracks2D
from mitori.synthetic import batting_swing, body_proportions, observe, ring_rig
from triangulate.motion import Motion3D


def filmed(offsets_frames, fps=None, seed=0, noise_px=1.0, duration_s=1.6, still=False):
    """A swing filmed by a 4-camera ring; camera c's frame k shows the reference time k / fps_c + offset_c.

    The swing (60 fps) is a cubic spline in time, so every camera samples the same continuous motion.
    Returns the rig and tracks padded to the longest camera (NaN beyond a camera's last frame).
    """
    rig = ring_rig(len(offsets_frames), seed=seed)
    swing = batting_swing(body_proportions(1.75), seed=seed)
    motion = CubicSpline(np.arange(swing.n_frames) / swing.fps, swing.xyz, axis=0)
    fps = fps or [60.0] * len(rig)
    n = [int(duration_s * f) for f in fps]
    xy, score = np.full((len(rig), max(n), 17, 2), np.nan), np.zeros((len(rig), max(n), 17))
    for c, (offset, rate) in enumerate(zip(offsets_frames, fps)):
        t = 0.4 + np.arange(n[c]) / rate + offset / 60.0                # world time of each of its frames
        xyz = np.repeat(motion(0.4)[None], n[c], 0) if still else motion(t)
        seen = observe(rig.subset([c]), Motion3D(xyz, swing.joint_names, rate), noise_px=noise_px,
                       seed=100 * seed + c)
        xy[c, :n[c]], score[c, :n[c]] = seen.xy[0], seen.score[0]
    return rig, Tracks2D(xy, score, swing.joint_names, rig.names, 60.0), dict(zip(rig.names, fps))
