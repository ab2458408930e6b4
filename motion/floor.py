"""No joint under the floor: a smooth vertical lift of the whole motion where a joint of the
output goes lower than the content ever does.

The floor is the content's lowest joint height over the clip (so the content itself, and a
transfer that gives it back, is never moved). Where the output's lowest joint goes under it
by more than MARGIN of the body height, the root is lifted by a smooth curve that covers
every such frame: the deficits' running maximum over a window, low-passed by a Gaussian no
wider than that window, is at least the deficit on every frame (each frame's average is
over maxima that all include it), and smooth (no pop). A lift moves the planted feet too,
by the same small amount; root-relative motion is unchanged.
"""

from __future__ import annotations

import numpy as np

from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

MARGIN = 0.005  # body heights a joint may go under the floor before the lift acts
SIGMA_S = 0.1  # the lift's smoothing (seconds); the window is three of it either side


def body_height(positions: np.ndarray) -> float:
    """Median over frames of the vertical extent of the joints (T, J, 3), Y up."""
    return float(np.median(positions[..., 1].max(axis=1) - positions[..., 1].min(axis=1)))


def floor_of(content: Motion) -> tuple[float, float]:
    """(floor height, body height) of a Y-up content motion."""
    positions, _ = forward_kinematics(content)
    return float(positions[..., 1].min()), body_height(positions)


def lift(deficit: np.ndarray, frame_time: float) -> np.ndarray:
    """(T,) a smooth curve >= deficit (T,) (0 where no frame near is under)."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    deficit = np.maximum(np.asarray(deficit, dtype=float), 0.0)
    if not deficit.any():
        return np.zeros_like(deficit)
    sigma = max(SIGMA_S / frame_time, 1.0)
    radius = int(np.ceil(3 * sigma))
    top = maximum_filter1d(deficit, 2 * radius + 1, mode="nearest")
    return gaussian_filter1d(top, sigma, mode="nearest", truncate=radius / sigma)


def keep_above_floor(out: Motion, content: Motion, margin: float = MARGIN) -> Motion:
    """The output (Y up) lifted where a joint goes under the content's floor by more than
    `margin` body heights: every joint ends at or above floor - margin H on every frame."""
    floor, height = floor_of(content)
    positions, _ = forward_kinematics(out)
    deficit = (floor - margin * height) - positions[..., 1].min(axis=1)
    up = lift(deficit, out.frame_time)
    if not up.any():
        return out
    fixed = out.copy()
    fixed.root_translation[:, 1] += up
    if fixed.translations is not None:
        fixed.translations[:, 0] = fixed.root_translation
    return fixed
