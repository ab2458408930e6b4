"""A style that changes within one style clip: per-window codes, change points, stretches.

    window_codes   (T, J2, 2) 2D style positions -> a code per window (WINDOW frames, every
                   STEP frames) and the window centres
    change_points  binary segmentation of the window codes: split where the two sides' mean
                   codes differ most (weighted by their sizes), keep the split if the means are
                   more than `threshold` apart and both sides last `min_seconds`, recurse
    stretches      [first, stop) frames of the stable stretches between change points

Each stretch then gets its own code from E_S^2D on all of its frames (Stylizer.code_2d), so
a video whose style changes gives one code per stable stretch (model/pipeline.py
style_segments_from_tracks). numpy only.
"""

from __future__ import annotations

import numpy as np

WINDOW = 48  # frames at the model's 30 fps: longer than a network window, for steadier codes
STEP = 8
# Code distance between two stretches' means. Library styles lie a median 8 apart (min 1.8);
# the codes of one style's 1.6 s windows scatter by ~1.5 around their mean, more from video.
THRESHOLD = 4.0


def window_codes(stylizer, positions2d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((W, 144) codes, (W,) centre frames) of the windows of 2D style positions."""
    t = len(positions2d)
    length = min(WINDOW, t)
    starts = list(range(0, t - length + 1, STEP)) or [0]
    codes = np.stack([stylizer.code_2d(positions2d[s : s + length]) for s in starts])
    return codes.astype(np.float64), np.asarray(starts) + length / 2


def change_points(codes: np.ndarray, min_windows: int, threshold: float = THRESHOLD) -> list[int]:
    """Window indices k where a new stretch starts (sorted; none for a steady clip)."""
    out: list[int] = []

    def split(a: int, b: int) -> None:
        n = b - a
        if n < 2 * min_windows:
            return
        cumulative = np.cumsum(codes[a:b], axis=0)
        total = cumulative[-1]
        best, best_gain, best_distance = None, 0.0, 0.0
        for k in range(min_windows, n - min_windows + 1):
            left = cumulative[k - 1] / k
            right = (total - cumulative[k - 1]) / (n - k)
            distance = float(np.linalg.norm(left - right))
            gain = k * (n - k) / n * distance**2
            if gain > best_gain:
                best, best_gain, best_distance = k, gain, distance
        if best is None or best_distance <= threshold:
            return
        out.append(a + best)
        split(a, a + best)
        split(a + best, b)

    split(0, len(codes))
    return sorted(out)


def stretches(
    frames: int, centres: np.ndarray, points: list[int], cuts: list[int] | None = None
) -> list[tuple[int, int]]:
    """[first, stop) frames of each stretch: a change point falls midway between the centres
    of the last window before it and the first after it, unless `cuts` (refine) gives its
    frame."""
    if cuts is None:
        cuts = [midway(centres, k) for k in points]
    edges = [0, *cuts, frames]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def midway(centres: np.ndarray, k: int) -> int:
    """The frame midway between window k - 1's centre and window k's."""
    return int(round((centres[k - 1] + centres[k]) / 2))


def refine(stylizer, positions2d: np.ndarray, frame: int, window: int = WINDOW) -> int:
    """The frame near `frame` (within one window) where the window just before and the
    window just after differ most. The windows' codes follow a change late (a window that
    straddles it reads mostly as the old style: measured 0.8 s late on a spliced clip with
    the detector-format encoder), so the mean-code split only says roughly where it is."""
    t = len(positions2d)
    lo, hi = max(window, frame - window), min(t - window, frame + window)
    if lo > hi:
        return frame
    candidates = range(lo, hi + 1, 2)
    gaps = [
        np.linalg.norm(
            stylizer.code_2d(positions2d[c - window : c])
            - stylizer.code_2d(positions2d[c : c + window])
        )
        for c in candidates
    ]
    return int(candidates[int(np.argmax(gaps))])
