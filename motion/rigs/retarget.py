"""Rigs: the canonical rig, recognising a rig by its joint names, and retargeting.

The model works in one canonical rig, the 22-joint Bandai Namco rig of the training data
(`joint_Root`, a static world anchor, then the 21 body joints; the body's translation lives
in the position channels of `Hips`). Other rigs are mapped onto it by joint names.

Retargeting (`retarget`) goes through a *reference pose* per rig: the rig posed in one
standard T-pose (Y up, facing +Z, arms along +-X, legs straight down, feet kept at their
own pitch). Both rigs standing in that pose are taken to be the same pose, which aligns
their rest poses bone by bone in world space. A mapped joint then gets the source's global
rotation, carried across that alignment; unmapped joints keep their reference-pose local
rotation; root motion is scaled by the ratio of hip heights. Finally the positions that
global rotations alone cannot carry between rigs of different structure (where the spine
chain ends, where the head and the ankles are) are matched by swinging the chain above
them (spine, neck) and by two-bone leg IK. A rig whose hip joints hang off a pelvis joint
of their own (CMU's LHipJoint) can put its ankles beyond the reach of a rigid pelvis (the
canonical rig's); such goals are eased into reach by an invertible soft-IK curve
(`_soft_reach`), undone on the way back, so a round trip still gets the ankles back.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from motion import rotations as R
from motion.errors import RigError
from motion.kinematics import forward_kinematics, forward_kinematics_arrays
from motion.skeleton import Motion, Skeleton

# ----------------------------------------------------------------------------- canonical rig

_DATA = json.loads(Path(__file__).with_name("canonical_rig.json").read_text())

CANONICAL = Skeleton(
    names=tuple(_DATA["names"]),
    parents=np.array(_DATA["parents"]),
    offsets=np.array(_DATA["offsets"]),
    channels=tuple(tuple(c) for c in _DATA["channels"]),
    end_sites={int(k): np.array(v) for k, v in _DATA["end_sites"].items()},
)
CANONICAL_NAMES = CANONICAL.names
# The standing frame the canonical reference pose is built from (see canonical_rig.json).
_CANONICAL_BASE = R.normalize(np.array(_DATA["base_rotations"]))

ROOT = CANONICAL.index("joint_Root")
HIPS = CANONICAL.index("Hips")
SPINE = CANONICAL.index("Spine")
CHEST = CANONICAL.index("Chest")
NECK = CANONICAL.index("Neck")
HEAD = CANONICAL.index("Head")
LEFT_SHOULDER = CANONICAL.index("UpperArm_L")  # the shoulder joint proper, not the clavicle
RIGHT_SHOULDER = CANONICAL.index("UpperArm_R")
LEFT_HAND = CANONICAL.index("Hand_L")
RIGHT_HAND = CANONICAL.index("Hand_R")
LEFT_HIP = CANONICAL.index("UpperLeg_L")
RIGHT_HIP = CANONICAL.index("UpperLeg_R")
LEFT_KNEE = CANONICAL.index("LowerLeg_L")
RIGHT_KNEE = CANONICAL.index("LowerLeg_R")
LEFT_ANKLE = CANONICAL.index("Foot_L")
RIGHT_ANKLE = CANONICAL.index("Foot_R")
LEFT_TOES = CANONICAL.index("Toes_L")
RIGHT_TOES = CANONICAL.index("Toes_R")

HANDS = (LEFT_HAND, RIGHT_HAND)
SHOULDERS = (LEFT_SHOULDER, RIGHT_SHOULDER)
UPPER_LEGS = (LEFT_HIP, RIGHT_HIP)
# Foot contact joints, in the column order of contacts.foot_contacts.
FEET = (LEFT_ANKLE, LEFT_TOES, RIGHT_ANKLE, RIGHT_TOES)
END_EFFECTORS = (HEAD, LEFT_HAND, RIGHT_HAND, LEFT_ANKLE, LEFT_TOES, RIGHT_ANKLE, RIGHT_TOES)
# (hip, knee, ankle, toes) per leg, left first.
LEGS = (
    (LEFT_HIP, LEFT_KNEE, LEFT_ANKLE, LEFT_TOES),
    (RIGHT_HIP, RIGHT_KNEE, RIGHT_ANKLE, RIGHT_TOES),
)


def canonical_index(name: str) -> int:
    return CANONICAL.index(name)


def facing_joints() -> tuple[int, int, int, int]:
    """(left hip, right hip, left shoulder, right shoulder) for kinematics.facing_direction."""
    return LEFT_HIP, RIGHT_HIP, LEFT_SHOULDER, RIGHT_SHOULDER


# ----------------------------------------------------------------------------- name maps

# Canonical joints every rig must provide; the others are filled in when missing.
REQUIRED = (
    "Hips", "Head",
    "UpperArm_L", "LowerArm_L", "Hand_L", "UpperArm_R", "LowerArm_R", "Hand_R",
    "UpperLeg_L", "LowerLeg_L", "Foot_L", "UpperLeg_R", "LowerLeg_R", "Foot_R",
)  # fmt: skip
OPTIONAL = ("Spine", "Chest", "Neck", "Shoulder_L", "Shoulder_R", "Toes_L", "Toes_R")

_CMU = {
    "Hips": "Hips", "Spine": "Spine", "Chest": "Spine1", "Neck": "Neck1", "Head": "Head",
    "Shoulder_L": "LeftShoulder", "UpperArm_L": "LeftArm", "LowerArm_L": "LeftForeArm",
    "Hand_L": "LeftHand",
    "Shoulder_R": "RightShoulder", "UpperArm_R": "RightArm", "LowerArm_R": "RightForeArm",
    "Hand_R": "RightHand",
    "UpperLeg_L": "LeftUpLeg", "LowerLeg_L": "LeftLeg", "Foot_L": "LeftFoot",
    "Toes_L": "LeftToeBase",
    "UpperLeg_R": "RightUpLeg", "LowerLeg_R": "RightLeg", "Foot_R": "RightFoot",
    "Toes_R": "RightToeBase",
}  # fmt: skip
# Mixamo has three spine joints; the one carrying the shoulders plays the canonical Chest.
_MIXAMO = {**_CMU, "Chest": "Spine2", "Neck": "Neck"}
_MIXAMO_PREFIX = re.compile(r"^mixamorig\d*:")

NAME_MAPS: dict[str, dict[str, str]] = {
    "bandai": {n: n for n in CANONICAL_NAMES if n != "joint_Root"},
    "cmu": _CMU,
    "mixamo": _MIXAMO,
}


def load_name_map(path) -> dict[str, str]:
    """A user's JSON name map: {canonical joint: rig joint} (the inverse is accepted too)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RigError(f"cannot read name map {path}: {exc}") from exc
    return _orient_name_map(data)


def _orient_name_map(data) -> dict[str, str]:
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise RigError("a name map must be a JSON object of joint name to joint name")
    canon = set(CANONICAL_NAMES)
    if sum(k in canon for k in data) < sum(v in canon for v in data.values()):
        data = {v: k for k, v in data.items()}
    unknown = sorted(k for k in data if k not in canon)
    if unknown:
        raise RigError(f"name map names joints the canonical rig does not have: {unknown}")
    return dict(data)


def _match(skeleton: Skeleton, table: dict[str, str], strip=None) -> dict[str, int]:
    names = {(strip(n) if strip else n): j for j, n in enumerate(skeleton.names)}
    return {c: names[n] for c, n in table.items() if n in names}


def _missing(found: dict[str, int]) -> list[str]:
    return [c for c in REQUIRED if c not in found]


def _candidates(skeleton: Skeleton, name_map):
    """(rig name, canonical -> joint index) for every way of reading the skeleton's names."""
    if name_map is not None:
        yield "custom", _match(skeleton, _orient_name_map(name_map))
        return
    yield "bandai", _match(skeleton, NAME_MAPS["bandai"])
    if any(_MIXAMO_PREFIX.match(n) for n in skeleton.names):
        yield "mixamo", _match(skeleton, _MIXAMO, lambda n: _MIXAMO_PREFIX.sub("", n))
    # CMU-style names: Spine2 marks a Mixamo-like spine (exported without the prefix).
    if "Spine2" in skeleton.names:
        yield "mixamo", _match(skeleton, _MIXAMO)
    cmu = _match(skeleton, _CMU)
    extra = len(skeleton.names) - len(cmu)
    yield ("cmu21" if extra == 0 else "cmu"), cmu


def _resolve(skeleton: Skeleton, name_map=None) -> tuple[str, dict[str, int]]:
    best = None
    for rig, found in _candidates(skeleton, name_map):
        if not _missing(found):
            return rig, found
        if best is None or len(_missing(found)) < len(_missing(best[1])):
            best = (rig, found)
    rig, found = best
    hint = "" if name_map is not None else "; pass a JSON name map {canonical joint: your joint}"
    raise RigError(
        f"cannot map the rig onto the canonical rig (closest: {rig}); missing joints: "
        f"{', '.join(_missing(found))}{hint}"
    )


def recognise(skeleton: Skeleton, name_map=None) -> str:
    """The rig's name: 'bandai', 'cmu' (31-joint CMU/Xia), 'cmu21', 'mixamo' or 'custom'.

    Raises RigError, listing the missing joints, when the rig cannot be mapped.
    """
    return _resolve(skeleton, name_map)[0]


def joint_map(skeleton: Skeleton, name_map=None) -> dict[str, int]:
    """{canonical joint name: joint index in skeleton} for every joint that maps."""
    return _resolve(skeleton, name_map)[1]


def mapped_indices(skeleton: Skeleton, canonical_joints, name_map=None) -> list[int]:
    """Indices in `skeleton` of the given canonical joint indices (e.g. FEET, HANDS)."""
    found = joint_map(skeleton, name_map)
    out = []
    for c in canonical_joints:
        name = CANONICAL_NAMES[c]
        if name not in found:
            raise RigError(f"the rig has no joint for {name}")
        out.append(found[name])
    return out


# ----------------------------------------------------------------------------- reference pose

_X, _Y, _Z = np.eye(3)
_EPS = 1e-9

# Bones pointed along a standard direction, parents first: (joint, child candidates, dir).
_STRAIGHTEN = (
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


class _Rig:
    """A skeleton with its name mapping and reference pose, precomputed once."""

    def __init__(self, skeleton: Skeleton, roles: dict[str, int], base: np.ndarray,
                 clearance: float = 0.0):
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
            for j in feet if j in skeleton.end_sites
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
            side: R.rotate(R.inverse(self.globals[hips]),
                           self.positions[roles[f"Foot_{side}"]] - self.positions[hips])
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
def _canonical_rig() -> _Rig:
    return _Rig(CANONICAL, joint_map(CANONICAL), _CANONICAL_BASE, _canonical_clearance())


def _canonical_clearance() -> float:
    """How high the lowest foot joint of the standing Bandai frame is above its floor (y=0)."""
    local = np.array(np.broadcast_to(CANONICAL.offsets, (CANONICAL.num_joints, 3)))
    local[HIPS] = _DATA["base_hips_translation"]
    pos, _ = forward_kinematics_arrays(CANONICAL.parents, _CANONICAL_BASE, local)
    return float(pos[list(FEET), 1].min())


def _rig(skeleton: Skeleton, name_map=None) -> _Rig:
    if skeleton is CANONICAL:
        return _canonical_rig()
    roles = _roles_for(skeleton, name_map)
    if skeleton.names == CANONICAL_NAMES:
        # The Bandai rest pose (every bone along +-X) is no human pose: use a standing frame.
        rig = _Rig(skeleton, roles, _CANONICAL_BASE, _canonical_clearance())
        # Bandai clips differ in their End Sites; they all stand on the same floor.
        rig.hip_height = _canonical_rig().hip_height
        return rig
    return _Rig(skeleton, roles, R.identity((skeleton.num_joints,)))


def _roles_for(skeleton: Skeleton, name_map) -> dict[str, int]:
    """The user's name map where it names this skeleton's joints, else the built-in maps."""
    if name_map is not None:
        table = _orient_name_map(name_map)
        if any(n in skeleton.names for n in table.values()):
            return _resolve(skeleton, table)[1]
    return _resolve(skeleton)[1]


def leg_length(skeleton: Skeleton, name_map=None) -> float:
    """How far the hips stand above the ankles in the rig's T-pose: the body-size unit for
    thresholds (contacts, velocity) that must work for centimetre and metre rigs alike."""
    return _rig(skeleton, name_map).leg_length


# ----------------------------------------------------------------------------- retargeting


def to_canonical(motion: Motion, name_map=None) -> Motion:
    """The motion retargeted onto the canonical rig (a Bandai motion comes back as it is)."""
    if motion.skeleton.names == CANONICAL_NAMES and name_map is None:
        return motion.copy()
    return retarget(motion, CANONICAL, name_map)


def retarget(motion: Motion, target_skeleton: Skeleton, name_map=None) -> Motion:
    """The motion moved onto another rig of different proportions and rest pose.

    name_map ({canonical joint: rig joint}) is used for whichever of the two rigs it names;
    the other is recognised by its joint names. Mapped joints copy the source's world
    orientation (relative to the reference pose); the hips path is scaled by the ratio of
    leg lengths (hip heights); joints the source does not drive keep their reference-pose
    rotation. Then the chest and the head are aimed where the source has them (seen from the
    hips and the chest) and the ankles are put where the source's are, by leg IK.
    Raises RigError when either rig cannot be mapped.
    """
    src = _rig(motion.skeleton, name_map)
    tgt = _rig(target_skeleton, name_map)
    n_frames, n_joints = motion.num_frames, target_skeleton.num_joints
    pos_s, glob_s = forward_kinematics(motion)

    # World orientation of each shared joint, carried across the reference-pose alignment.
    glob = np.empty((n_frames, n_joints, 4))
    mapped = np.zeros(n_joints, dtype=bool)
    shared = {}
    for name, s in src.roles.items():
        t = tgt.roles.get(name)
        if t is not None:
            shared[name] = (s, t)
            align = R.multiply(R.inverse(src.globals[s]), tgt.globals[t])
            glob[:, t] = R.multiply(glob_s[:, s], align)
            mapped[t] = True
    pose = _Pose(target_skeleton, glob, mapped, tgt.locals)

    # Root motion scaled by leg length, lifted so that both rigs stand on their floors.
    scale = tgt.leg_length / src.leg_length
    hips_s, hips_t = shared["Hips"]
    hips_path = scale * pos_s[:, hips_s]
    hips_path[:, 1] += tgt.hip_height - scale * src.hip_height
    pose.hips, pose.hips_path = hips_t, hips_path

    def source_dir(a: str, b: str) -> np.ndarray:
        d = pos_s[:, shared[b][0]] - pos_s[:, shared[a][0]]
        return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), _EPS)

    # Extra spine and neck joints share the bend of the chain they sit in.
    for name in ("Spine", "Chest", "Neck", "Head"):
        if name in shared:
            pose.distribute(shared[name][1])
    # Where a chain has joints the other rig lacks (extra spine or neck joints, a different
    # spine length), rotations alone put its end elsewhere: aim it back along the source.
    for base, end in (("Hips", "Chest"), ("Chest", "Head"), ("Hips", "Head")):
        if base in shared and end in shared and (end != "Head" or base == "Chest"
                                                 or "Chest" not in shared):
            pose.aim(shared[base][1], shared[end][1], source_dir(base, end))
    # Ankles where the source's are, seen from the hips and scaled, plus the (turning with
    # the body) difference of where the two rigs hold their ankles in the T-pose: feet that
    # stand still stay still, and the map is invertible, so a round trip gets them back.
    body = R.multiply(glob_s[:, hips_s], R.inverse(src.globals[hips_s]))
    left = R.rotate(body, np.broadcast_to(_X, (n_frames, 3)))
    for side in ("L", "R"):
        names = (f"UpperLeg_{side}", f"LowerLeg_{side}", f"Foot_{side}")
        if all(n in shared for n in names):
            hip, knee, ankle = (shared[n][1] for n in names)
            shift = R.rotate(tgt.globals[hips_t], tgt.ankle_offsets[side]) - scale * R.rotate(
                src.globals[hips_s], src.ankle_offsets[side])
            hip_s, knee_s, ankle_s = (shared[n][0] for n in names)
            src_ankle = pos_s[:, ankle_s]
            free_s = motion.skeleton.parents[hip_s] != hips_s
            free_t = target_skeleton.parents[hip] != hips_t
            if free_t and not free_s:
                # From a rigid pelvis to a free one: undo the soft reach (see below).
                src_ankle = _soft_reach(pos_s[:, hip_s], src_ankle,
                                        _leg_reach(motion.skeleton, knee_s, ankle_s), inverse=True)
            goal = hips_path + scale * (src_ankle - pos_s[:, hips_s]) + R.rotate(body, shift)
            if free_s and not free_t:
                # From a free pelvis (CMU's LHipJoint swings the hip joint) to a rigid one:
                # the goal can lie beyond the leg; ease it into reach, invertibly.
                goal = _soft_reach(pose.positions()[:, hip], goal,
                                   _leg_reach(target_skeleton, knee, ankle))
            pose.leg_ik(hip, knee, ankle, goal, left)

    local = pose.locals()
    return _place_hips(target_skeleton, hips_t, R.make_continuous(local), hips_path,
                       motion.frame_time)


# How far a free pelvis (a joint between the hips and the hip joint, as CMU's LHipJoint) may
# put the ankle beyond a rigid pelvis's leg reach, as a fraction of that reach; up to there
# a round trip through the rigid rig gives the ankle back exactly.
_PELVIS_SLACK = 0.02


def _leg_reach(skeleton: Skeleton, knee: int, ankle: int) -> float:
    return float(np.linalg.norm(skeleton.offsets[knee]) + np.linalg.norm(skeleton.offsets[ankle]))


def _soft_reach(hip: np.ndarray, goal: np.ndarray, reach: float, inverse: bool = False):
    """The ankle goal moved along its ray from the hip joint so that a leg of `reach` gets it.

    Soft IK: distances up to reach - w stay; beyond, distance d = reach - w + u becomes
    reach - w + u - u^2 / (4 w), which is smooth, increasing, and full reach at u = 2 w
    (w = _PELVIS_SLACK * reach). So goals up to w beyond the leg land short of full reach,
    each at its own distance; inverse=True maps such an ankle back onto its goal.
    """
    w = _PELVIS_SLACK * reach
    ray = goal - hip
    dist = np.linalg.norm(ray, axis=-1, keepdims=True)
    u = dist - (reach - w)
    if inverse:
        eased = 2 * w * (1 - np.sqrt(1 - np.clip(u / w, 0.0, 1.0)))
    else:
        eased = np.where(u < 2 * w, u - u * u / (4 * w), w)
    new = np.where(u > 0, reach - w + eased, dist)
    return hip + ray * (new / np.maximum(dist, _EPS))


class _Pose:
    """Global rotations of a rig over time: mapped joints hold their own, the others follow
    their parent with their reference-pose local rotation."""

    def __init__(self, skeleton, glob, mapped, ref_locals):
        self.skeleton, self.glob, self.mapped, self.ref = skeleton, glob, mapped, ref_locals
        self.hips, self.hips_path = 0, None
        self._follow()

    def _follow(self):
        parents = self.skeleton.parents
        for j in range(self.skeleton.num_joints):
            if not self.mapped[j]:
                p = parents[j]
                ref = np.broadcast_to(self.ref[j], self.glob[:, j].shape)
                self.glob[:, j] = ref if p < 0 else R.multiply(self.glob[:, p], ref)

    def positions(self) -> np.ndarray:
        """World positions, with the hips on their path (joints above the hips: unused)."""
        parents, offsets = self.skeleton.parents, self.skeleton.offsets
        pos = np.zeros(self.glob.shape[:2] + (3,))
        for j in range(self.skeleton.num_joints):
            p = parents[j]
            if j == self.hips:
                pos[:, j] = self.hips_path
            elif p >= 0:
                pos[:, j] = pos[:, p] + R.rotate(self.glob[:, p], offsets[j])
        return pos

    def turn(self, j: int, world: np.ndarray) -> None:
        """Rotate joint j (and what follows it) by a world rotation about its position."""
        self.glob[:, j] = R.normalize(R.multiply(world, self.glob[:, j]))
        self.mapped[j] = True
        self._follow()

    def aim(self, base: int, end: int, direction: np.ndarray) -> None:
        """Swing end's parent so that `end` lies on the ray from `base` along `direction`."""
        pivot = self.skeleton.parents[end]
        if pivot == base and base == self.hips:
            return  # the chain is one bone hanging off the hips: its rotation is the source's
        pos = self.positions()
        o, c, e = pos[:, base], pos[:, pivot], pos[:, end]
        r2 = np.sum((e - c) ** 2, axis=-1, keepdims=True)
        # The ray point at the chain's current length from the pivot (sphere-ray hit).
        b = np.sum(direction * (o - c), axis=-1, keepdims=True)
        disc = b * b - (np.sum((o - c) ** 2, axis=-1, keepdims=True) - r2)
        t = -b + np.sqrt(np.maximum(disc, 0.0))
        goal = o + t * direction
        self.turn(pivot, R.between(e - c, goal - c))

    def leg_ik(self, hip, knee, ankle, goal, bend_normal) -> None:
        from motion.ik import two_bone_ik  # ik imports nothing from here; keep it lazy anyway

        self._reach(hip, knee, ankle, goal)
        pos = self.positions()
        ankle_rot = self.glob[:, ankle].copy()
        thigh, shin = two_bone_ik(pos[:, hip], pos[:, knee], pos[:, ankle], goal,
                                  self.glob[:, hip], self.glob[:, knee], bend_normal)
        self.glob[:, hip], self.glob[:, knee] = thigh, shin
        self.mapped[[hip, knee]] = True
        self.glob[:, ankle] = ankle_rot  # the foot keeps its orientation
        self._follow()

    def distribute(self, end: int) -> None:
        """Spread the rotation of `end` relative to its nearest mapped ancestor evenly over
        the unmapped joints between them (a CMU LowerBack, a Mixamo Spine1)."""
        parents = self.skeleton.parents
        chain = []
        j = parents[end]
        while j >= 0 and not self.mapped[j]:
            chain.insert(0, j)
            j = parents[j]
        if j < 0 or not chain:
            return
        rest = self.ref[chain[0]]
        for u in chain[1:]:
            rest = R.multiply(rest, self.ref[u])
        bend = R.multiply(R.inverse(R.multiply(self.glob[:, j], rest)), self.glob[:, end])
        share = R.slerp(R.identity(bend.shape[:-1]), bend, 1.0 / (len(chain) + 1))
        for u in chain:
            self.glob[:, u] = R.multiply(self.glob[:, parents[u]], R.multiply(self.ref[u], share))
            self.mapped[u] = True
        self._follow()

    def _reach(self, hip, knee, ankle, goal) -> None:
        """Where the goal is beyond the leg's reach, swing an unmapped joint between the hips
        and the hip joint (CMU's LHipJoint) to bring the hip joint closer."""
        pivot = self.skeleton.parents[hip]
        if pivot == self.hips or self.mapped[pivot] or pivot < 0:
            return
        pos = self.positions()
        offsets = self.skeleton.offsets
        reach = (np.linalg.norm(offsets[knee]) + np.linalg.norm(offsets[ankle])) * (1 - 1e-4)
        c, h = pos[:, pivot], pos[:, hip]
        arm, to_goal = h - c, goal - c
        rho = np.linalg.norm(arm, axis=-1)
        dist = np.linalg.norm(to_goal, axis=-1)
        far = np.linalg.norm(goal - h, axis=-1) > reach
        if not np.any(far) or rho.max() < _EPS:
            return
        cos_now = np.sum(arm * to_goal, -1) / np.maximum(rho * dist, _EPS)
        cos_need = (dist**2 + rho**2 - reach**2) / np.maximum(2 * dist * rho, _EPS)
        angle = np.arccos(np.clip(cos_now, -1, 1)) - np.arccos(np.clip(cos_need, -1, 1))
        angle = np.where(far, np.maximum(angle, 0.0), 0.0)
        axis = np.cross(arm, to_goal)
        axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), _EPS)
        self.turn(pivot, R.from_axis_angle(axis + (np.linalg.norm(axis, axis=-1,
                                                                    keepdims=True) < 0.5) * _Y,
                                           angle))

    def locals(self) -> np.ndarray:
        parents = self.skeleton.parents
        local = np.empty_like(self.glob)
        for j in range(self.skeleton.num_joints):
            p = parents[j]
            local[:, j] = self.glob[:, j] if p < 0 else R.multiply(
                R.inverse(self.glob[:, p]), self.glob[:, j])
        return R.normalize(local)


def _place_hips(skeleton: Skeleton, hips: int, local: np.ndarray, path: np.ndarray,
                frame_time: float) -> Motion:
    """A Motion whose hips joint follows `path`, through whichever channels can carry it."""
    n_frames = len(local)
    animated = any(skeleton.has_position_channels(j) for j in range(1, skeleton.num_joints))
    translations = (
        np.array(np.broadcast_to(skeleton.offsets, (n_frames, skeleton.num_joints, 3)))
        if animated else None
    )
    root = np.array(np.broadcast_to(skeleton.offsets[0], (n_frames, 3)))
    if hips == 0:
        root = path.copy()
    else:
        motion = Motion(skeleton, local, root, frame_time, translations)
        pos, glob = forward_kinematics(motion)
        parent = skeleton.parents[hips]
        if translations is not None and skeleton.has_position_channels(hips):
            translations[:, hips] = R.rotate(R.inverse(glob[:, parent]), path - pos[:, parent])
        else:
            root = root + (path - pos[:, hips])
    if translations is not None:
        translations[:, 0] = root
    return Motion(skeleton, local, root, frame_time, translations)
