"""Frame-rate conversion: slerp the rotations, interpolate the translations linearly."""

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
    lo = np.floor(source).astype(np.int64)
    hi = np.minimum(lo + 1, motion.num_frames - 1)
    w = source - lo

    def lerp(x):
        shape = (count,) + (1,) * (x.ndim - 1)
        return x[lo] + w.reshape(shape) * (x[hi] - x[lo])

    rotations = R.slerp(motion.rotations[lo], motion.rotations[hi], w[:, None, None])
    return Motion(
        skeleton=motion.skeleton,
        rotations=rotations,
        root_translation=lerp(motion.root_translation),
        frame_time=frame_time,
        translations=None if motion.translations is None else lerp(motion.translations),
    )
