"""The paper's global-velocity heuristic (eq. 2): a velocity factor and a time warp.

V = mean over frames of the largest local joint speed, where "local" means relative to the
root, so walking on the spot and walking across the room count alike. Speeds are measured
per second and in units of body size, so clips of any frame rate, rig or unit compare.
The content is then warped in time by V_sty / V_con; warping the result with the two
factors swapped gives the original back.
"""

from __future__ import annotations

import numpy as np

from motion import rigs
from motion import rotations as R
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion


def velocity_factor_positions(
    positions: np.ndarray, frame_time: float, root: int | None = 0, scale: float = 1.0
) -> float:
    """V of joint positions (T, J, D), D = 2 or 3 (so 2D tracks work too), in scale units/s.

    root: the joint that positions are made local to; None uses the centroid of the joints
    (for 2D tracks without a reliable hip point). NaN joints (undetected) are ignored.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 2:
        return 0.0
    origin = np.nanmean(p, axis=1, keepdims=True) if root is None else p[:, root : root + 1]
    local = p - origin
    speed = np.linalg.norm(np.diff(local, axis=0), axis=-1) / frame_time
    with np.errstate(all="ignore"):
        largest = np.nanmax(np.where(np.isnan(speed), -np.inf, speed), axis=1)
    largest = largest[np.isfinite(largest)]
    return float(largest.mean() / scale) if len(largest) else 0.0


def velocity_factor(motion: Motion, name_map=None) -> float:
    """V of a motion, in leg lengths per second, local to its hips."""
    positions, _ = forward_kinematics(motion)
    hips = rigs.joint_map(motion.skeleton, name_map)["Hips"]
    return velocity_factor_positions(
        positions, motion.frame_time, hips, rigs.leg_length(motion.skeleton, name_map)
    )


def time_warp(motion: Motion, factor: float) -> Motion:
    """The motion played `factor` times faster (fewer frames for factor > 1), same frame time.

    Every channel, the root path included, is resampled at times i * factor (in source
    frames): the root travels the same trajectory, only at another pace. A quintic spline
    through the frames keeps a warp and its inverse within a small fraction of the body size
    (speeding a clip up drops frames, so detail above the new Nyquist rate cannot come back).
    """
    if not np.isfinite(factor) or factor <= 0:
        raise ValueError(f"time warp factor must be positive, got {factor}")
    n = motion.num_frames
    times = np.arange(0.0, n - 1 + 1e-9, factor) if n > 1 else np.zeros(1)
    rotations = _spline(R.make_continuous(motion.rotations), times)
    rotations = R.normalize(rotations)
    root = _spline(motion.root_translation, times)
    translations = None if motion.translations is None else _spline(motion.translations, times)
    if translations is not None:
        translations[:, 0] = root
    return Motion(motion.skeleton, rotations, root, motion.frame_time, translations)


def retime(motion: Motion, source_frames: np.ndarray) -> Motion:
    """The motion sampled at fractional source frames (one per output frame, within
    [0, num_frames - 1]), same frame time: rotations slerped and translations lerped between
    the two frames around each. Every channel, the root's path included, is sampled at the
    same time, so the body travels at the pace its legs move. Between neighbours, not
    through a spline: a spline rings across a small jump (the seam of a prolonged cycle,
    motion/cycles.py prolong), and the ringing slides planted feet (+12 % skating measured
    on the held-out walks, +5 % this way)."""
    times = np.clip(np.asarray(source_frames, dtype=np.float64), 0, motion.num_frames - 1)
    lo = np.floor(times).astype(np.int64)
    hi = np.minimum(lo + 1, motion.num_frames - 1)
    w = times - lo
    q = R.make_continuous(motion.rotations)
    rotations = R.slerp(q[lo], q[hi], w[:, None, None])

    def lerp(x: np.ndarray) -> np.ndarray:
        shape = (len(w),) + (1,) * (x.ndim - 1)
        return x[lo] + w.reshape(shape) * (x[hi] - x[lo])

    root = lerp(motion.root_translation)
    translations = None if motion.translations is None else lerp(motion.translations)
    if translations is not None:
        translations[:, 0] = root
    return Motion(motion.skeleton, rotations, root, motion.frame_time, translations)


def _spline(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Quintic interpolating spline through values[0..n-1] (lower order for short clips)."""
    from scipy.interpolate import make_interp_spline  # here: a slow import (see resample)

    n = len(values)
    if n == 1:
        return np.repeat(values, len(times), axis=0)
    order = min(5, n - 1 if (n - 1) % 2 else n - 2) if n > 2 else 1
    return make_interp_spline(np.arange(n), values, k=max(order, 1), axis=0)(times)
