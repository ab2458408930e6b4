"""Variants of the real Xia clips, made the way other tools write them: turned Z-up or X-up
(Blender's BVH exporter writes Z-up), joints renamed to another convention, Mixamo fingers
added. Built with scipy's rotations, independently of motion/up_axis.py."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from motion.kinematics import forward_kinematics
from motion.skeleton import Motion, Skeleton

# Y-up onto the other axes: Z-up is +90 degrees about X, X-up -90 degrees about Z.
TURNS = {
    "Z": Rotation.from_euler("x", 90, degrees=True),
    "X": Rotation.from_euler("z", -90, degrees=True),
}


def _quats(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]])


def turned(motion: Motion, turn: Rotation) -> Motion:
    """The whole clip turned in world space: every joint's position p becomes turn(p)."""
    sk = motion.skeleton
    m = turn.as_matrix()
    skeleton = Skeleton(
        sk.names, sk.parents, sk.offsets @ m.T, sk.channels,
        {j: m @ e for j, e in sk.end_sites.items()},
    )  # fmt: skip
    q = (turn * _quats(motion.rotations) * turn.inv()).as_quat()[:, [3, 0, 1, 2]]
    tr = None if motion.translations is None else motion.translations @ m.T
    return Motion(
        skeleton, q.reshape(motion.rotations.shape), motion.root_translation @ m.T,
        motion.frame_time, tr,
    )  # fmt: skip


def positions(motion: Motion) -> np.ndarray:
    return forward_kinematics(motion)[0]


def renamed(motion: Motion, names: dict[str, str]) -> Motion:
    sk = motion.skeleton
    skeleton = Skeleton(
        tuple(names.get(n, n) for n in sk.names), sk.parents, sk.offsets, sk.channels, sk.end_sites
    )
    return motion.copy(skeleton=skeleton)


# The Xia (CMU 31-joint) names in other conventions; joints a convention lacks keep theirs.
UNREAL = {
    "Hips": "pelvis", "LowerBack": "spine_01", "Spine": "spine_02", "Spine1": "spine_03",
    "Neck": "neck_01", "Neck1": "neck_02", "Head": "head",
    "LeftShoulder": "clavicle_l", "LeftArm": "upperarm_l", "LeftForeArm": "lowerarm_l",
    "LeftHand": "hand_l", "RightShoulder": "clavicle_r", "RightArm": "upperarm_r",
    "RightForeArm": "lowerarm_r", "RightHand": "hand_r", "LeftUpLeg": "thigh_l",
    "LeftLeg": "calf_l", "LeftFoot": "foot_l", "LeftToeBase": "ball_l", "RightUpLeg": "thigh_r",
    "RightLeg": "calf_r", "RightFoot": "foot_r", "RightToeBase": "ball_r",
}  # fmt: skip
RIGIFY = {
    "Hips": "DEF-spine", "LowerBack": "DEF-spine.001", "Spine": "DEF-spine.002",
    "Spine1": "DEF-spine.003", "Neck": "DEF-spine.004", "Neck1": "DEF-spine.005",
    "Head": "DEF-spine.006", "LeftShoulder": "DEF-shoulder.L", "LeftArm": "DEF-upper_arm.L",
    "LeftForeArm": "DEF-forearm.L", "LeftHand": "DEF-hand.L", "RightShoulder": "DEF-shoulder.R",
    "RightArm": "DEF-upper_arm.R", "RightForeArm": "DEF-forearm.R", "RightHand": "DEF-hand.R",
    "LeftUpLeg": "DEF-thigh.L", "LeftLeg": "DEF-shin.L", "LeftFoot": "DEF-foot.L",
    "LeftToeBase": "DEF-toe.L", "RightUpLeg": "DEF-thigh.R", "RightLeg": "DEF-shin.R",
    "RightFoot": "DEF-foot.R", "RightToeBase": "DEF-toe.R",
}  # fmt: skip
MOCAPBANK = {
    "LowerBack": "Chest", "Spine": "Chest2", "Spine1": "Chest3",
    "LeftShoulder": "LeftCollar", "LeftArm": "LeftShoulder", "LeftForeArm": "LeftElbow",
    "LeftHand": "LeftWrist", "RightShoulder": "RightCollar", "RightArm": "RightShoulder",
    "RightForeArm": "RightElbow", "RightHand": "RightWrist", "LeftUpLeg": "LeftHip",
    "LeftLeg": "LeftKnee", "LeftFoot": "LeftAnkle", "LeftToeBase": "LeftToe",
    "RightUpLeg": "RightHip", "RightLeg": "RightKnee", "RightFoot": "RightAnkle",
    "RightToeBase": "RightToe", "Neck1": "Neck2",
}  # fmt: skip
BIOVISION = {
    "LowerBack": "Spine0", "Spine1": "Chest", "LeftShoulder": "LeftCollar",
    "LeftArm": "LeftUpArm", "LeftForeArm": "LeftLowArm", "RightShoulder": "RightCollar",
    "RightArm": "RightUpArm", "RightForeArm": "RightLowArm", "LeftUpLeg": "LeftUpLeg",
    "LeftLeg": "LeftLowLeg", "RightLeg": "RightLowLeg", "LeftToeBase": "LeftToe",
    "RightToeBase": "RightToe", "Neck1": "Neck2",
}  # fmt: skip


def with_fingers(motion: Motion, prefix: str = "mixamorig:") -> Motion:
    """Mixamo-named (prefixed) clip with three-joint middle-finger and thumb chains on each hand,
    curling and uncurling over the clip (the way a Mixamo clip's fingers are posed)."""
    sk = motion.skeleton
    spine = {"LowerBack": "Spine", "Spine": "Spine1", "Spine1": "Spine2"}  # Mixamo's three
    names = [prefix + spine.get(n, n) for n in sk.names]
    parents, offsets, channels = list(sk.parents), list(sk.offsets), list(sk.channels)
    n = motion.num_frames
    t = np.linspace(0, 2 * np.pi, n)
    extra = []
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        hand = sk.index(f"{side}Hand")
        for finger, axis in (("Middle", "z"), ("Thumb", "y")):
            parent = hand
            for k in (1, 2, 3):
                names.append(f"{prefix}{side}Hand{finger}{k}")
                parents.append(parent)
                offsets.append(np.array([sign * 0.6, 0.0, 0.1 * k]))
                channels.append(("Zrotation", "Xrotation", "Yrotation"))
                angle = (20 + 10 * k) * (1 + 0.5 * np.sin(t + k))
                extra.append(
                    Rotation.from_euler(axis, sign * angle[:, None], degrees=True).as_quat()[
                        :, [3, 0, 1, 2]
                    ]
                )
                parent = len(names) - 1
    skeleton = Skeleton(
        tuple(names), np.array(parents), np.array(offsets), tuple(channels), sk.end_sites
    )
    rotations = np.concatenate([motion.rotations, np.stack(extra, axis=1)], axis=1)
    tr = motion.translations
    if tr is not None:
        tr = np.concatenate(
            [tr, np.broadcast_to(np.array(offsets[sk.num_joints :]), (n, len(extra), 3))], axis=1
        )
    return Motion(skeleton, rotations, motion.root_translation, motion.frame_time, tr)
