"""Retargeting: a motion moved onto another rig of different proportions and rest pose.

Both rigs are posed in their reference pose (motion/rigs/reference_pose.py). A mapped joint
gets the source's global rotation, carried across that alignment; unmapped joints keep their
reference-pose local rotation; root motion is scaled by the ratio of hip heights. Finally
the positions that global rotations alone cannot carry between rigs of different structure
(where the spine chain ends, where the head and the ankles are) are matched by swinging the
chain above them (spine, neck) and by two-bone leg IK. A rig whose hip joints hang off a
pelvis joint of their own (CMU's LHipJoint) can put its ankles beyond the reach of a rigid
pelvis (the canonical rig's); such goals are eased into reach by an invertible soft-IK curve
(`_soft_reach`), undone on the way back, so a round trip still gets the ankles back.
"""

from __future__ import annotations

import numpy as np

from motion import rotations as R
from motion.ik import two_bone_ik
from motion.kinematics import forward_kinematics
from motion.rigs.canonical import CANONICAL, CANONICAL_NAMES
from motion.rigs.reference_pose import rig_pose
from motion.skeleton import Motion, Skeleton

_X, _Y = np.eye(3)[:2]
_EPS = 1e-9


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
    src = rig_pose(motion.skeleton, name_map)
    tgt = rig_pose(target_skeleton, name_map)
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
        if (
            base in shared
            and end in shared
            and (end != "Head" or base == "Chest" or "Chest" not in shared)
        ):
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
                src.globals[hips_s], src.ankle_offsets[side]
            )
            hip_s, knee_s, ankle_s = (shared[n][0] for n in names)
            src_ankle = pos_s[:, ankle_s]
            free_s = motion.skeleton.parents[hip_s] != hips_s
            free_t = target_skeleton.parents[hip] != hips_t
            if free_t and not free_s:
                # From a rigid pelvis to a free one: undo the soft reach (see below).
                src_ankle = _soft_reach(
                    pos_s[:, hip_s],
                    src_ankle,
                    _leg_reach(motion.skeleton, knee_s, ankle_s),
                    inverse=True,
                )
            goal = hips_path + scale * (src_ankle - pos_s[:, hips_s]) + R.rotate(body, shift)
            if free_s and not free_t:
                # From a free pelvis (CMU's LHipJoint swings the hip joint) to a rigid one:
                # the goal can lie beyond the leg; ease it into reach, invertibly.
                goal = _soft_reach(
                    pose.positions()[:, hip], goal, _leg_reach(target_skeleton, knee, ankle)
                )
            pose.leg_ik(hip, knee, ankle, goal, left)

    local = pose.locals()
    return _place_hips(
        target_skeleton, hips_t, R.make_continuous(local), hips_path, motion.frame_time
    )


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
        self._reach(hip, knee, ankle, goal)
        pos = self.positions()
        ankle_rot = self.glob[:, ankle].copy()
        thigh, shin = two_bone_ik(
            pos[:, hip],
            pos[:, knee],
            pos[:, ankle],
            goal,
            self.glob[:, hip],
            self.glob[:, knee],
            bend_normal,
        )
        self.glob[:, hip], self.glob[:, knee] = thigh, shin
        self.mapped[[hip, knee]] = True
        self.glob[:, ankle] = ankle_rot  # the foot keeps its orientation
        self._follow()

    def distribute(self, end: int) -> None:
        """Spread the rotation of `end` relative to its nearest mapped ancestor evenly over
        the unmapped joints between them (a CMU LowerBack, a Mixamo Spine1)."""
        parents = self.skeleton.parents
        chain: list[int] = []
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
        self.turn(
            pivot,
            R.from_axis_angle(
                axis + (np.linalg.norm(axis, axis=-1, keepdims=True) < 0.5) * _Y, angle
            ),
        )

    def locals(self) -> np.ndarray:
        parents = self.skeleton.parents
        local = np.empty_like(self.glob)
        for j in range(self.skeleton.num_joints):
            p = parents[j]
            local[:, j] = (
                self.glob[:, j]
                if p < 0
                else R.multiply(R.inverse(self.glob[:, p]), self.glob[:, j])
            )
        return R.normalize(local)


def _place_hips(
    skeleton: Skeleton, hips: int, local: np.ndarray, path: np.ndarray, frame_time: float
) -> Motion:
    """A Motion whose hips joint follows `path`, through whichever channels can carry it."""
    n_frames = len(local)
    animated = any(skeleton.has_position_channels(j) for j in range(1, skeleton.num_joints))
    translations = (
        np.array(np.broadcast_to(skeleton.offsets, (n_frames, skeleton.num_joints, 3)))
        if animated
        else None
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
