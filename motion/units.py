"""Which length unit a rig is in, guessed from its standing height (BVH files do not say)."""

from __future__ import annotations

import numpy as np

from motion.kinematics import body_height, forward_kinematics
from motion.skeleton import Motion

# Plausible standing body heights per unit, tried in this order (first match wins), and the
# unit in metres.
UNIT_RANGES = (
    ("metres", 0.8, 2.5, 1.0),
    ("centimetres", 80.0, 250.0, 0.01),
    ("inches", 30.0, 80.0, 0.0254),
    ("CMU units (about 5.6 cm)", 10.0, 30.0, 0.0254 / 0.45),
    ("millimetres", 800.0, 2500.0, 0.001),
)


def guess_units(height: float) -> str:
    for name, low, high, _ in UNIT_RANGES:
        if low <= height < high:
            return name
    return "unknown"


def standing_height(motion: Motion) -> float:
    """Body height of a Y-up motion: the rest pose's, or the posed body's median vertical
    extent when larger (some rigs, Bandai's among them, lie flat in their rest pose)."""
    positions, _ = forward_kinematics(motion)
    posed = np.median(positions[..., 1].max(axis=1) - positions[..., 1].min(axis=1))
    return max(body_height(motion.skeleton), float(posed))


def metres_per_unit(motion: Motion) -> float:
    """The guessed unit in metres (a Y-up motion); an unknown unit is scaled to 1.7 m tall."""
    height = standing_height(motion)
    for _, low, high, metres in UNIT_RANGES:
        if low <= height < high:
            return metres
    return 1.7 / height if height > 0 else 1.0
