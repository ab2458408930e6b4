"""One style code from the per-window codes of a clip: a robust, confidence-weighted mean.

A clip's 2D style input is cut into the training's windows (model.json `window` frames,
`step` apart); each window gets a weight from the keypoint confidence of its frames, and
the windows whose codes lie far from the others (a stumble, a misdetection, the few frames
of another shot) are down-weighted by an iteratively reweighted mean with Cauchy weights
(scale: the median distance to the current estimate). numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# A window counts as usable when its frames' mean keypoint confidence is at least this.
MIN_WINDOW_CONFIDENCE = 0.3
ROBUST_ITERATIONS = 10
CAUCHY_SCALE = 2.0  # in median distances


@dataclass(frozen=True)
class Aggregate:
    code: np.ndarray  # (C,) float32
    confidence: float  # 0..1: keypoint confidence x the share of weight the outliers kept
    windows: int  # windows with a weight
    weights: np.ndarray  # (N,) final weights of the windows, summing to 1


def window_starts(frames: int, window: int, step: int) -> list[int]:
    """First frames of the windows covering `frames` frames (the last one ends at the end);
    one window of the whole clip when it is shorter than `window`."""
    if frames <= window:
        return [0]
    starts = list(range(0, frames - window + 1, step))
    if starts[-1] != frames - window:
        starts.append(frames - window)
    return starts


def robust_mean(codes: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(weighted robust mean (C,), final normalised weights (N,)) of codes (N, C)."""
    codes = np.asarray(codes, dtype=np.float64)
    base = np.asarray(weights, dtype=np.float64)
    base = base / base.sum()
    w = base.copy()
    mean = (w[:, None] * codes).sum(0)
    for _ in range(ROBUST_ITERATIONS):
        d = np.linalg.norm(codes - mean, axis=1)
        scale = CAUCHY_SCALE * max(float(np.median(d[base > 0])), 1e-6)
        w = base / (1.0 + (d / scale) ** 2)
        w = w / w.sum()
        mean = (w[:, None] * codes).sum(0)
    return mean, w


def aggregate(codes: np.ndarray, window_confidence: np.ndarray) -> Aggregate | None:
    """The clip's code from per-window codes (N, C) and mean keypoint confidences (N,);
    None when no window is usable."""
    conf = np.asarray(window_confidence, dtype=np.float64)
    usable = conf >= MIN_WINDOW_CONFIDENCE
    if not usable.any():
        return None
    base = np.where(usable, conf, 0.0)
    mean, w = robust_mean(codes, base)
    # How much the windows agree: the confidence-weighted mean of their Cauchy factors,
    # relative to the factor of a window at the median distance (so 1 when no window is
    # farther out than the others), times the keypoint confidence of the usable windows.
    d = np.linalg.norm(np.asarray(codes, np.float64) - mean, axis=1)
    median = max(float(np.median(d[usable])), 1e-6)
    factor = 1.0 / (1.0 + (d / (CAUCHY_SCALE * median)) ** 2)
    at_median = 1.0 / (1.0 + (1.0 / CAUCHY_SCALE) ** 2)
    share = min(1.0, float(np.sum(base * factor) / base.sum()) / at_median)
    keypoints = float(np.sum(base * conf) / base.sum())
    return Aggregate(
        code=mean.astype(np.float32),
        confidence=round(keypoints * share, 4),
        windows=int(usable.sum()),
        weights=w,
    )
