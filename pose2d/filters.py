"""Track clean-up: short-gap interpolation and temporal smoothing (Gaussian or One-Euro)."""

from __future__ import annotations

import numpy as np

from motion.gaps import fill_gaps as interpolate
from motion.gaps import runs

GAP_CONFIDENCE = 0.1  # confidence ceiling for keypoints interpolated across a gap


def fill_gaps(keypoints: np.ndarray, max_gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Linearly interpolate runs of at most `max_gap` missing frames between two found ones.

    keypoints: (T, K, 3) with NaN rows for missing frames. Returns the filled copy and a
    bool (T,) mask of filled frames, whose confidences are capped at GAP_CONFIDENCE.
    Longer gaps, and gaps at the clip's ends, stay missing.
    """
    found = np.isfinite(keypoints[:, :, 0]).all(axis=1)
    filled, interpolated = interpolate(keypoints, found, max_gap)
    filled[interpolated, :, 2] = np.minimum(filled[interpolated, :, 2], GAP_CONFIDENCE)
    return filled, interpolated


def gaussian_smooth(keypoints: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian filter of x, y over time (sigma in frames), separately within each segment."""
    from scipy.ndimage import gaussian_filter1d  # here: a slow import (see motion.resample)

    smoothed = keypoints.copy()
    for start, stop in runs(np.isfinite(keypoints[:, :, 0]).all(axis=1)):
        smoothed[start:stop, :, :2] = gaussian_filter1d(
            keypoints[start:stop, :, :2], sigma, axis=0, mode="nearest"
        )
    return smoothed


def one_euro_smooth(
    keypoints: np.ndarray,
    times: np.ndarray,
    min_cutoff: float = 1.0,
    beta: float = 0.01,
    d_cutoff: float = 1.0,
) -> np.ndarray:
    """One-Euro filter (Casiez et al. 2012) of x, y, restarted at each segment.

    Cut-offs in Hz; beta trades lag for jitter (higher follows fast motion more closely).
    """

    def alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
        tau = 1.0 / (2 * np.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    smoothed = keypoints.copy()
    for start, stop in runs(np.isfinite(keypoints[:, :, 0]).all(axis=1)):
        value = keypoints[start, :, :2].astype(np.float64)
        speed = np.zeros_like(value)
        for i in range(start + 1, stop):
            dt = max(times[i] - times[i - 1], 1e-6)
            raw = keypoints[i, :, :2]
            speed = speed + alpha(d_cutoff, dt) * ((raw - value) / dt - speed)
            cutoff = min_cutoff + beta * np.abs(speed)
            value = value + alpha(cutoff, dt) * (raw - value)
            smoothed[i, :, :2] = value
    return smoothed
