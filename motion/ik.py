"""Analytic two-bone leg IK on world positions and global rotations (no rig knowledge)."""

from __future__ import annotations

import numpy as np

from motion import rotations as R

_EPS = 1e-9
HINGE_WEIGHT = 0.17  # sin(10 deg): the hinge's pull, strong on a straight leg, weak on a bent one


def two_bone_ik(
    hip: np.ndarray,
    knee: np.ndarray,
    ankle: np.ndarray,
    target: np.ndarray,
    thigh: np.ndarray,
    shin: np.ndarray,
    bend_normal: np.ndarray | None = None,
    hinge: np.ndarray | None = None,
    soft: float | np.ndarray = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """New global rotations (thigh, shin) that put the ankle at `target` (or as near as the
    bones reach), keeping the leg in its current bending plane.

    hip, knee, ankle, target: (..., 3) world positions; thigh, shin: (..., 4) the global
    rotations of the hip and knee joints. bend_normal (..., 3): the knee's hinge axis to use
    where the leg is too straight to tell (for a forward-bending knee, the body's left).
    hinge (..., 3), given: the knee's own axis (world, any length up to 1), added to the
    leg's plane normal (whose length is the sine of the knee's bend) with weight
    HINGE_WEIGHT: a nearly straight leg has a plane only noise defines, and asked to bend it
    would bend about that noise (sideways, backwards); the hinge makes it bend the way the
    knee bends (a soft pull: a hinge at right angles to the leg's own plane turns that plane
    by about 44 degrees at a 10-degree bend, 18 at 30, 7 at 90). A zero hinge keeps the
    leg's own plane (and its pose, at its own ankle).
    soft (a share of the reach, or one per target (..., 1)) > 0: the last `soft` of the
    reach is approached softly (soft_reach), the ankle stopping a little short of targets
    that need the leg nearly straight; 0 is the hard limit.
    The caller keeps the ankle's own global rotation, so the foot keeps its orientation.
    """
    upper = knee - hip
    lower = ankle - knee
    a = np.linalg.norm(upper, axis=-1, keepdims=True)
    b = np.linalg.norm(lower, axis=-1, keepdims=True)
    to_target = target - hip
    dist = np.linalg.norm(to_target, axis=-1, keepdims=True)
    if np.any(np.asarray(soft) > 0):
        dist = soft_reach(dist, a + b, soft)
    # Keep the leg a hair short of straight so the hinge stays defined.
    dist = np.clip(dist, np.abs(a - b) + 1e-6 * (a + b), (a + b) * (1.0 - 1e-6))
    direction = to_target / np.maximum(np.linalg.norm(to_target, axis=-1, keepdims=True), _EPS)

    normal = np.cross(upper, lower)
    size = np.linalg.norm(normal, axis=-1, keepdims=True)
    straight = size < 1e-4 * a * b
    if bend_normal is None:
        bend_normal = np.broadcast_to(np.array([1.0, 0.0, 0.0]), normal.shape)
    normal = np.where(straight, bend_normal, normal / np.maximum(size, _EPS))
    if hinge is not None:
        mixed = normal * np.minimum(size / (a * b), 1.0) + HINGE_WEIGHT * hinge
        length = np.linalg.norm(mixed, axis=-1, keepdims=True)
        # a straight leg with a zero hinge: no plane to mix, keep the fallback above
        normal = np.where(length > 1e-9, mixed / np.maximum(length, _EPS), normal)
    # The bending plane must contain the new hip-to-ankle direction.
    normal = normal - np.sum(normal * direction, axis=-1, keepdims=True) * direction
    normal = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), _EPS)
    side = np.cross(direction, normal)  # towards the knee, for a leg bending about `normal`

    cos_hip = np.clip((a * a + dist * dist - b * b) / (2 * a * dist), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip * cos_hip)
    new_knee = hip + a * (cos_hip * direction + sin_hip * side)
    new_thigh = R.multiply(R.between(upper, new_knee - hip), thigh)

    swung_lower = R.rotate(R.multiply(new_thigh, R.inverse(thigh)), lower)
    new_ankle = hip + dist * direction
    new_shin = R.multiply(
        R.between(swung_lower, new_ankle - new_knee),
        R.multiply(R.multiply(new_thigh, R.inverse(thigh)), shin),
    )
    return R.normalize(new_thigh), R.normalize(new_shin)


def soft_reach(dist: np.ndarray, reach: np.ndarray, soft) -> np.ndarray:
    """The hip-to-ankle distance to solve for, given the hip-to-target distance (soft IK):
    the same up to (1 - soft) of the reach, then approaching the reach exponentially (smooth
    in value and slope, never quite straight). Near full extension the knee's angle changes
    without bound for a small change of distance; softened, it unbends gradually."""
    width = soft * reach
    start = reach - width
    eased = reach - width * np.exp(-np.maximum(dist - start, 0.0) / np.maximum(width, _EPS))
    return np.where(dist > start, eased, dist)
