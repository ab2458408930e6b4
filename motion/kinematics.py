"""Forward kinematics, body measures and facing direction (numpy, pure)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from motion import rotations as R
from motion.skeleton import Motion, Skeleton

UP = np.array([0.0, 1.0, 0.0])  # every rig in the project is Y-up


def forward_kinematics_arrays(
    parents: np.ndarray,
    local_rotations: np.ndarray,
    local_translations: np.ndarray,
    only: Iterable[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (..., J, 3) and global rotations (..., J, 4) of a joint hierarchy.

    local_translations[..., 0, :] is the root's world position. only: compute just these
    joints and their ancestors (the same numbers; every other joint is NaN), for callers
    that need one limb of a long clip.
    """
    num_joints = len(parents)
    if only is None:
        joints: Iterable[int] = range(num_joints)
        positions = np.empty(local_translations.shape)
        globals_ = np.empty(local_rotations.shape)
    else:
        needed: set[int] = set()
        for j in only:
            while j >= 0 and j not in needed:
                needed.add(j)
                j = parents[j]
        joints = sorted(needed)  # parents come before their children
        positions = np.full(local_translations.shape, np.nan)
        globals_ = np.full(local_rotations.shape, np.nan)
    for j in joints:
        p = parents[j]
        if p < 0:
            globals_[..., j, :] = local_rotations[..., j, :]
            positions[..., j, :] = local_translations[..., j, :]
        else:
            globals_[..., j, :] = R.multiply(globals_[..., p, :], local_rotations[..., j, :])
            positions[..., j, :] = positions[..., p, :] + R.rotate(
                globals_[..., p, :], local_translations[..., j, :]
            )
    return positions, globals_


def forward_kinematics(
    motion: Motion, only: Iterable[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 3) world joint positions and (T, J, 4) global rotations of a motion (only:
    just these joints and their ancestors, the others NaN)."""
    return forward_kinematics_arrays(
        motion.skeleton.parents, motion.rotations, motion.local_translations(), only
    )


def end_site_positions(
    motion: Motion, positions=None, global_rotations=None
) -> dict[int, np.ndarray]:
    """World positions (T, 3) of each joint's End Site, keyed by the joint that carries it."""
    if positions is None or global_rotations is None:
        positions, global_rotations = forward_kinematics(motion)
    return {
        j: positions[:, j] + R.rotate(global_rotations[:, j], offset)
        for j, offset in motion.skeleton.end_sites.items()
    }


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """(J, 3) world joint positions of the rest pose (all rotations identity, root at 0)."""
    positions = np.zeros((skeleton.num_joints, 3))
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            positions[j] = positions[p] + skeleton.offsets[j]
    return positions


def body_height(skeleton: Skeleton) -> float:
    """The rest pose's vertical extent, End Sites included: the unit for all tolerances."""
    points = [rest_positions(skeleton)]
    rest = points[0]
    points += [rest[j] + off for j, off in skeleton.end_sites.items()]
    heights = np.vstack(points)[:, 1]
    extent = float(heights.max() - heights.min())
    if extent > 0:
        return extent
    # A rig whose rest pose is not upright: fall back to its overall size.
    all_points = np.vstack(points)
    return float(np.linalg.norm(all_points.max(0) - all_points.min(0))) or 1.0


def facing_direction(
    positions: np.ndarray, left_hip: int, right_hip: int, left_shoulder: int, right_shoulder: int
) -> np.ndarray:
    """(..., 3) unit horizontal forward vector per frame, from hips and shoulders.

    Forward is perpendicular to the averaged right-to-left across-body vector and to up.
    """
    across = (positions[..., left_hip, :] - positions[..., right_hip, :]) + (
        positions[..., left_shoulder, :] - positions[..., right_shoulder, :]
    )
    forward = np.cross(across, UP)  # left x up = forward for a Y-up, right-handed rig
    forward[..., 1] = 0.0
    norm = np.linalg.norm(forward, axis=-1, keepdims=True)
    return forward / np.maximum(norm, 1e-9)


def yaw_rotation(forward: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) about Y that turn +Z onto the given horizontal forward vectors."""
    angle = np.arctan2(forward[..., 0], forward[..., 2])
    return R.from_axis_angle(np.broadcast_to(UP, forward.shape), angle)
