"""The up axis of a BVH file: detected, converted to Y-up on the way in, and back on the way out.

Everything else in the project (reference poses, contacts, the networks) works in Y-up
coordinates. Blender's BVH exporter writes Z-up, a few tools X-up. `detect` decides from
where the head is relative to the feet, in the motion first and in the rest pose second
(a Bandai rest pose lies flat, so the motion decides where it can); without a mappable rig
it falls back on which axis the bones extend along most. A clip whose axis is not clear is
refused (UpAxisError), never guessed.

`to_y_up` turns the whole rig (offsets, End Sites, rotations, translations) by one rotation,
so every joint's world position is the original's turned; `from_y_up` undoes it exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motion import rotations as R
from motion.errors import InputError
from motion.kinematics import forward_kinematics
from motion.rigs.registry import resolve
from motion.skeleton import Motion, Skeleton

AXES = ("Y", "Z", "X")
_UNIT = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
# The rotation taking each axis onto +Y: Z-up by -90 degrees about X ((x, y, z) -> (x, z, -y),
# Blender's forward -Y becomes +Z), X-up by +90 degrees about Z.
_TO_Y = {
    "Y": R.identity(),
    "Z": R.from_axis_angle(np.array([1.0, 0, 0]), np.array(-np.pi / 2)),
    "X": R.from_axis_angle(np.array([0, 0, 1.0]), np.array(np.pi / 2)),
}
# The head-to-feet direction must lie within ~37 degrees of an axis for the motion to decide
# (a clip lying down most of the time does not), within ~26 degrees for the rest pose.
MOTION_AGREEMENT = 0.8
REST_AGREEMENT = 0.9
# Without joint names: the up axis's share of the bones' extent must lead the next by 25 %.
EXTENT_LEAD = 1.25
_MAX_FRAMES = 400  # frames sampled for detection; enough for any clip's median


class UpAxisError(InputError):
    """The up axis cannot be decided (or the figure stands on its head)."""


@dataclass(frozen=True)
class UpAxis:
    axis: str  # "X", "Y" or "Z"
    source: str  # how it was decided: "motion", "rest pose", "bone extent" or "given"

    def describe(self) -> str:
        return f"{self.axis} (from the {self.source})" if self.source != "given" else self.axis


def parse_up(value: str | None) -> str | None:
    """'auto' / None -> None (detect); 'x', 'y', 'z' -> the axis; else InputError."""
    if value is None or value.strip().lower() in ("", "auto"):
        return None
    axis = value.strip().upper()
    if axis not in AXES:
        exc = InputError(f"up must be auto, y, z or x, got {value!r}")
        exc.field = "up"
        raise exc
    return axis


def detect(motion: Motion, name_map=None, up: str | None = None) -> UpAxis:
    """The motion's up axis (`up` given: that one). Raises UpAxisError when unclear."""
    if up is not None:
        return UpAxis(parse_up(up) or "Y", "given")
    try:
        roles = resolve(motion.skeleton, name_map)[1]
    except InputError:
        roles = None
    step = max(1, motion.num_frames // _MAX_FRAMES)
    sample = motion.copy(
        rotations=motion.rotations[::step],
        root_translation=motion.root_translation[::step],
        translations=None if motion.translations is None else motion.translations[::step],
    )
    positions, _ = forward_kinematics(sample)
    rest = _rest_positions(motion.skeleton)
    if roles is not None:
        for source, pos, agreement in (
            ("motion", positions, MOTION_AGREEMENT),
            ("rest pose", rest[None], REST_AGREEMENT),
        ):
            found = _from_head_and_feet(pos, roles, agreement)
            if found is not None:
                axis, sign = found
                if sign < 0:
                    raise UpAxisError(
                        f"the figure stands on its head along {axis} (head below the feet in "
                        f"the {source}); give the up axis explicitly"
                    )
                return UpAxis(axis, source)
        raise UpAxisError(
            "cannot tell the up axis: the head is not above the feet along X, Y or Z, in "
            "the motion or in the rest pose; give it explicitly (up = y, z or x)"
        )
    extent = _from_bone_extent(positions, motion.skeleton.parents)
    if extent is None:
        raise UpAxisError(
            "cannot tell the up axis of this unrecognised rig from its bones; give it "
            "explicitly (up = y, z or x)"
        )
    return UpAxis(extent, "bone extent")


def _rest_positions(skeleton: Skeleton) -> np.ndarray:
    pos = np.zeros((skeleton.num_joints, 3))
    for j, p in enumerate(skeleton.parents):
        pos[j] = skeleton.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def _from_head_and_feet(positions, roles, agreement) -> tuple[str, int] | None:
    """(axis, sign) of the median head-minus-feet direction, if it is near one axis."""
    feet = 0.5 * (positions[:, roles["Foot_L"]] + positions[:, roles["Foot_R"]])
    d = positions[:, roles["Head"]] - feet
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    median = np.median(d, axis=0)
    k = int(np.argmax(np.abs(median)))
    if abs(median[k]) < agreement:
        return None
    return "XYZ"[k], int(np.sign(median[k]))


def _from_bone_extent(positions, parents) -> str | None:
    """The axis the bones extend along most (legs and spine are upright in most frames of
    most clips, arms hang or swing), if it clearly leads; None otherwise. The sign: more
    joints (spine, arms, head) lie above the root than below it."""
    bones = positions[:, 1:] - positions[:, parents[1:]]
    extent = np.median(np.abs(bones).sum(axis=1), axis=0)
    order = np.argsort(extent)[::-1]
    if extent[order[0]] < EXTENT_LEAD * extent[order[1]]:
        return None
    k = int(order[0])
    above = np.median(((positions[..., k] - positions[:, :1, k]) > 0).sum(axis=1))
    below = np.median(((positions[..., k] - positions[:, :1, k]) < 0).sum(axis=1))
    return "XYZ"[k] if above > below else None


def _turn_skeleton(skeleton: Skeleton, q: np.ndarray) -> Skeleton:
    return Skeleton(
        names=skeleton.names,
        parents=skeleton.parents,
        offsets=R.rotate(np.broadcast_to(q, (skeleton.num_joints, 4)), skeleton.offsets),
        channels=skeleton.channels,
        end_sites={j: R.rotate(q, e) for j, e in skeleton.end_sites.items()},
    )


def _turn(motion: Motion, q: np.ndarray, skeleton: Skeleton) -> Motion:
    """World positions turned by q: offsets and translations turned, rotations conjugated."""
    t, j = motion.rotations.shape[:2]
    qs = np.broadcast_to(q, (t, j, 4))
    rotations = R.normalize(R.multiply(R.multiply(qs, motion.rotations), R.inverse(qs)))
    root = R.rotate(np.broadcast_to(q, (t, 4)), motion.root_translation)
    translations = None if motion.translations is None else R.rotate(qs, motion.translations)
    return Motion(skeleton, rotations, root, motion.frame_time, translations)


def to_y_up(motion: Motion, axis: str) -> Motion:
    """The motion with `axis` turned onto +Y (a copy; Y-up motions come back unchanged)."""
    if axis == "Y":
        return motion.copy()
    q = _TO_Y[axis]
    return _turn(motion, q, _turn_skeleton(motion.skeleton, q))


def from_y_up(motion: Motion, axis: str, skeleton: Skeleton) -> Motion:
    """The inverse of to_y_up, onto the file's own `skeleton` (same joints, its offsets)."""
    if axis == "Y":
        return motion.copy(skeleton=skeleton)
    return _turn(motion, R.inverse(_TO_Y[axis]), skeleton)
