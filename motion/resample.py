"""Frame-rate conversion through a smooth curve over the keys.

With four frames or more, rotations (sign-continuous quaternion components, renormalised) and
translations follow a cubic spline through the frames: upsampling 30 fps keys to 120 fps
with straight segments (slerp / lerp) puts a kink in every curve at every key, which reads as
a tick in the motion at the key rate. Shorter clips fall back to slerp and lerp.
"""

from __future__ import annotations

import math

import numpy as np

from motion import rotations as R
from motion.errors import InputError
from motion.skeleton import Motion


def resample(motion: Motion, fps: float) -> Motion:
    """The motion at `fps` frames per second, over the same time span.

    Frame k of the result samples the input at time k / fps. The span (first to last frame)
    is kept to within half a new frame, and the new last frame samples the input's last
    frame, so the end of the motion is not cut off. Asking for the motion's own rate
    returns an unchanged copy.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"the frame rate must be a positive number, got {fps}")
    if abs(fps * motion.frame_time - 1.0) < 1e-9:
        return motion.copy()

    frame_time = 1.0 / fps
    span = (motion.num_frames - 1) * motion.frame_time
    count = round(span / frame_time) + 1
    # Fractional index of each new frame in the old frames.
    source = np.minimum(np.arange(count) * (frame_time / motion.frame_time), motion.num_frames - 1)
    if motion.num_frames >= MIN_SPLINE_FRAMES:
        interpolate = _spline(source, motion.num_frames)
        rotations = R.normalize(interpolate(R.make_continuous(motion.rotations)))
    else:
        interpolate = _piecewise_linear(source, motion.num_frames)
        lo, hi, w = _brackets(source, motion.num_frames)
        rotations = R.slerp(motion.rotations[lo], motion.rotations[hi], w[:, None, None])
    return Motion(
        skeleton=motion.skeleton,
        rotations=rotations,
        root_translation=interpolate(motion.root_translation),
        frame_time=frame_time,
        translations=None if motion.translations is None else interpolate(motion.translations),
    )


MIN_SPLINE_FRAMES = 4


def _spline(source: np.ndarray, frames: int):
    """x (frames, ...) -> the cubic spline through its frames, at fractional frames `source`."""
    from scipy.interpolate import CubicSpline  # here: importing scipy.interpolate takes ~0.6 s

    keys = np.arange(frames, dtype=np.float64)
    return lambda x: CubicSpline(keys, x, axis=0)(source)


def _brackets(source: np.ndarray, frames: int):
    lo = np.floor(source).astype(np.int64)
    hi = np.minimum(lo + 1, frames - 1)
    return lo, hi, source - lo


def _piecewise_linear(source: np.ndarray, frames: int):
    lo, hi, w = _brackets(source, frames)

    def lerp(x):
        shape = (len(source),) + (1,) * (x.ndim - 1)
        return x[lo] + w.reshape(shape) * (x[hi] - x[lo])

    return lerp
