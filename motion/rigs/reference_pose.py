"""The reference pose of a rig: the rig posed in one standard T-pose.

Y up, facing +Z, arms along +-X, legs straight down, feet kept at their own pitch. Two rigs
standing in that pose are taken to be the same pose, which aligns their rest poses bone by
bone in world space (motion/rigs/retargeting.py). It also gives each rig its body-size unit,
the leg length.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from functools import lru_cache

import numpy as np

from motion import rotations as R
from motion.errors import RigError
from motion.kinematics import forward_kinematics_arrays
from motion.rigs.canonical import (
    BASE_HIPS_TRANSLATION,
    BASE_ROTATIONS,
    CANONICAL,
    CANONICAL_NAMES,
    FEET,
    HIPS,
)
from motion.rigs.registry import orient_name_map, resolve
from motion.skeleton import Skeleton

_X, _Y = np.eye(3)[:2]
_EPS = 1e-9

# Bones pointed along a standard direction, parents first: (joint, child candidates, dir).
_STRAIGHTEN: tuple[tuple[str, tuple[str, ...], np.ndarray], ...] = (
    ("Spine", ("Chest", "Neck", "Head"), _Y),
    ("Neck", ("Head",), _Y),
    ("Shoulder_L", ("UpperArm_L",), _X),
    ("UpperArm_L", ("LowerArm_L",), _X),
    ("LowerArm_L", ("Hand_L",), _X),
    ("Shoulder_R", ("UpperArm_R",), -_X),
    ("UpperArm_R", ("LowerArm_R",), -_X),
    ("LowerArm_R", ("Hand_R",), -_X),
    ("UpperLeg_L", ("LowerLeg_L",), -_Y),
    ("LowerLeg_L", ("Foot_L",), -_Y),
    ("UpperLeg_R", ("LowerLeg_R",), -_Y),
    ("LowerLeg_R", ("Foot_R",), -_Y),
)


def _frame_rotation(up: np.ndarray, left: np.ndarray) -> np.ndarray:
    """The rotation taking a body frame (up exact, left orthogonalised) onto (+Y, +X)."""
    up = up / np.linalg.norm(up)
    left = left - np.dot(left, up) * up
    left = left / np.linalg.norm(left)
    m = np.stack([left, up, np.cross(left, up)], axis=-1)  # columns: images of X, Y, Z
    return R.from_matrix(m.T)


class RigPose:
    """A skeleton with its name mapping and reference pose, precomputed once."""

    def __init__(
        self, skeleton: Skeleton, roles: dict[str, int], base: np.ndarray, clearance: float = 0.0
    ):
        self.skeleton = skeleton
        self.roles = roles
        self.locals = _reference_pose(skeleton, roles, base)
        offsets = skeleton.offsets.copy()
        self.positions, self.globals = forward_kinematics_arrays(
            skeleton.parents, self.locals, offsets
        )
        heights = self.positions[:, 1]
        feet = [roles[c] for c in ("Foot_L", "Foot_R", "Toes_L", "Toes_R") if c in roles]
        ends = [
            heights[j] + R.rotate(self.globals[j], skeleton.end_sites[j])[1]
            for j in feet
            if j in skeleton.end_sites
        ]
        hips = roles["Hips"]
        ankles = [roles["Foot_L"], roles["Foot_R"]]
        # Leg length: how far the hips stand above the ankles in the T-pose.
        self.leg_length = float(heights[hips] - heights[ankles].mean())
        # Hip height: above the floor, i.e. the lowest foot point plus `clearance` (for rigs
        # whose lowest joint stands above the floor). Rigs disagree on how high the ankle
        # sits, so the floor only decides a constant vertical lift, not the scale.
        lowest = min([heights[feet].min()] + ends)
        self.hip_height = float(heights[hips] - lowest + clearance)
        if self.leg_length <= _EPS:
            raise RigError("the rig's hips are not above its ankles in the reference pose")
        # Each ankle's T-pose place seen from the hips, in the hips' reference frame.
        self.ankle_offsets = {
            side: R.rotate(
                R.inverse(self.globals[hips]),
                self.positions[roles[f"Foot_{side}"]] - self.positions[hips],
            )
            for side in ("L", "R")
        }


def _reference_pose(skeleton: Skeleton, roles: dict[str, int], base: np.ndarray) -> np.ndarray:
    """(J, 4) local rotations posing the skeleton in the standard T-pose.

    Starting from `base` (the rest pose, or a standing frame for rigs whose rest pose is not
    a human pose), each mapped bone is turned, parents first, by the smallest rotation that
    points it along the standard direction, so twists stay as natural as in `base`.
    """
    parents = skeleton.parents
    q = np.array(base, dtype=np.float64)
    offsets = skeleton.offsets

    def fk():
        return forward_kinematics_arrays(parents, q, offsets)

    def turn(j: int, world: np.ndarray) -> None:
        _, g = fk()
        new = R.multiply(world, g[j])
        q[j] = new if parents[j] < 0 else R.multiply(R.inverse(g[parents[j]]), new)

    def first(names):
        return next((roles[n] for n in names if n in roles), None)

    def bone(j, k):
        p, _ = fk()
        d = p[k] - p[j]
        n = np.linalg.norm(d)
        return d / n if n > _EPS * max(1.0, np.abs(offsets).max()) else None

    # Hips and chest get a whole frame: up along the spine, left across the hips/shoulders.
    for joint, ups, lefts in (
        ("Hips", ("Spine", "Chest", "Neck", "Head"), ("UpperLeg_L", "UpperLeg_R")),
        ("Chest", ("Neck", "Head"), ("UpperArm_L", "UpperArm_R")),
    ):
        if joint not in roles:
            continue
        j, up = roles[joint], first(ups)
        up_dir = bone(j, up) if up is not None else None
        p, _ = fk()
        left = p[roles[lefts[0]]] - p[roles[lefts[1]]]
        if up_dir is not None and np.linalg.norm(np.cross(up_dir, left)) > _EPS:
            turn(j, _frame_rotation(up_dir, left))
        if joint == "Hips":
            # Straighten the spine before the chest frame is measured.
            for name, children, target in _STRAIGHTEN[:1]:
                _straighten(roles, name, children, target, first, bone, turn)
    for name, children, target in _STRAIGHTEN[1:]:
        _straighten(roles, name, children, target, first, bone, turn)
    # Feet: point forward but keep their own pitch (how far the toes sit below the ankle).
    for foot, toes in (("Foot_L", "Toes_L"), ("Foot_R", "Toes_R")):
        if foot in roles and toes in roles:
            d = bone(roles[foot], roles[toes])
            if d is not None:
                flat = np.array([0.0, d[1], np.sqrt(max(0.0, 1.0 - d[1] ** 2))])
                turn(roles[foot], R.between(d, flat))
    return R.normalize(q)


def _straighten(roles, name, children, target, first, bone, turn):
    if name not in roles:
        return
    child = first(children)
    if child is None:
        return
    d = bone(roles[name], child)
    if d is not None:
        turn(roles[name], R.between(d, target))


@lru_cache(maxsize=1)
def _canonical_pose() -> RigPose:
    return RigPose(CANONICAL, resolve(CANONICAL)[1], BASE_ROTATIONS, _canonical_clearance())


def _canonical_clearance() -> float:
    """How high the lowest foot joint of the standing Bandai frame is above its floor (y=0)."""
    local = np.array(np.broadcast_to(CANONICAL.offsets, (CANONICAL.num_joints, 3)))
    local[HIPS] = BASE_HIPS_TRANSLATION
    pos, _ = forward_kinematics_arrays(CANONICAL.parents, BASE_ROTATIONS, local)
    return float(pos[list(FEET), 1].min())


# Posing a rig takes tens of FK passes (about 0.2 s): each rig is posed once per process and
# kept, keyed by what the pose depends on (a parsed BVH is a new Skeleton object each time).
_POSES: OrderedDict[tuple, RigPose] = OrderedDict()
_POSES_KEPT = 64
_POSES_LOCK = threading.Lock()


def _rig_key(skeleton: Skeleton, name_map) -> tuple:
    return (
        skeleton.names,
        np.asarray(skeleton.parents, np.int64).tobytes(),
        np.asarray(skeleton.offsets, np.float64).tobytes(),
        tuple(
            (j, np.asarray(offset, np.float64).tobytes())
            for j, offset in sorted(skeleton.end_sites.items())
        ),
        None if name_map is None else tuple(sorted(name_map.items())),
    )


def rig_pose(skeleton: Skeleton, name_map=None) -> RigPose:
    """The skeleton's reference pose (shared: treat it as read-only)."""
    if skeleton is CANONICAL:
        return _canonical_pose()
    key = _rig_key(skeleton, name_map)
    with _POSES_LOCK:
        if key in _POSES:
            _POSES.move_to_end(key)
            return _POSES[key]
    rig = _posed(skeleton, name_map)
    for array in (rig.locals, rig.positions, rig.globals):
        array.flags.writeable = False
    with _POSES_LOCK:
        _POSES[key] = rig
        if len(_POSES) > _POSES_KEPT:
            _POSES.popitem(last=False)
    return rig


def _posed(skeleton: Skeleton, name_map) -> RigPose:
    roles = _roles_for(skeleton, name_map)
    if skeleton.names == CANONICAL_NAMES:
        # The Bandai rest pose (every bone along +-X) is no human pose: use a standing frame.
        rig = RigPose(skeleton, roles, BASE_ROTATIONS, _canonical_clearance())
        # Bandai clips differ in their End Sites; they all stand on the same floor.
        rig.hip_height = _canonical_pose().hip_height
        return rig
    return RigPose(skeleton, roles, R.identity((skeleton.num_joints,)))


def _roles_for(skeleton: Skeleton, name_map) -> dict[str, int]:
    """The user's name map where it names this skeleton's joints, else the built-in maps."""
    if name_map is not None:
        table = orient_name_map(name_map)
        if any(n in skeleton.names for n in table.values()):
            return resolve(skeleton, table)[1]
    return resolve(skeleton)[1]


def leg_length(skeleton: Skeleton, name_map=None) -> float:
    """How far the hips stand above the ankles in the rig's T-pose: the body-size unit for
    thresholds (contacts, velocity) that must work for centimetre and metre rigs alike."""
    return rig_pose(skeleton, name_map).leg_length
