"""Joint-name tables: BlazePose, COCO-17, OpenPose BODY_25, and the style encoder's 2D joints.

This module is the one place that says which detected keypoint feeds which joint of the
canonical (Bandai Namco) rig. :func:`style_input` turns any :class:`~pose2d.tracks.Tracks`
into the array the 2D style encoder E_S^2D reads.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pose2d.tracks import Tracks

# BlazePose's 33 landmarks, in model output order (the 17 COCO names are among them).
BLAZEPOSE_33 = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)

COCO_17 = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)

# OpenPose BODY_25 in file order, renamed to the COCO / BlazePose vocabulary where one exists
# (the big toe plays BlazePose's foot_index).
OPENPOSE_BODY_25 = (
    "nose",
    "neck",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "mid_hip",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_eye",
    "left_eye",
    "right_ear",
    "left_ear",
    "left_foot_index",
    "left_small_toe",
    "left_heel",
    "right_foot_index",
    "right_small_toe",
    "right_heel",
)

# Each style joint: alternative recipes, tried in order; a recipe is the names whose mean
# position gives the joint. The first recipe whose names all exist in the tracks is used.
# Bandai Namco rig joints sit at the start of their bone: UpperArm_L is the shoulder, etc.
# Spine and Chest are left out: 2D keypoints do not observe them (they would only be
# interpolations between Hips and Neck).
STYLE_JOINT_SOURCES: dict[str, tuple[tuple[str, ...], ...]] = {
    "Hips": (("mid_hip",), ("left_hip", "right_hip")),
    "Neck": (("neck",), ("left_shoulder", "right_shoulder")),
    "Head": (("left_ear", "right_ear"), ("nose",)),
    "UpperArm_L": (("left_shoulder",),),
    "LowerArm_L": (("left_elbow",),),
    "Hand_L": (("left_wrist",),),
    "UpperArm_R": (("right_shoulder",),),
    "LowerArm_R": (("right_elbow",),),
    "Hand_R": (("right_wrist",),),
    "UpperLeg_L": (("left_hip",),),
    "LowerLeg_L": (("left_knee",),),
    "Foot_L": (("left_ankle",),),
    "Toes_L": (("left_foot_index",),),
    "UpperLeg_R": (("right_hip",),),
    "LowerLeg_R": (("right_knee",),),
    "Foot_R": (("right_ankle",),),
    "Toes_R": (("right_foot_index",),),
}
STYLE_JOINTS: tuple[str, ...] = tuple(STYLE_JOINT_SOURCES)
STYLE_FPS = 30.0

# Bones drawn by the preview, by keypoint name (pairs missing from a tracks object are skipped).
SKELETON_EDGES = (
    ("left_shoulder", "right_shoulder"),
    ("left_hip", "right_hip"),
    ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"),
    ("left_shoulder", "left_elbow"),
    ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"),
    ("right_elbow", "right_wrist"),
    ("left_hip", "left_knee"),
    ("left_knee", "left_ankle"),
    ("left_ankle", "left_foot_index"),
    ("right_hip", "right_knee"),
    ("right_knee", "right_ankle"),
    ("right_ankle", "right_foot_index"),
    ("nose", "left_ear"),
    ("nose", "right_ear"),
    ("neck", "nose"),
    ("neck", "mid_hip"),
)


def recipe_for(style_joint: str, names: tuple[str, ...]) -> tuple[int, ...]:
    """Indices into `names` whose mean is `style_joint`; raises KeyError if none fits."""
    for recipe in STYLE_JOINT_SOURCES[style_joint]:
        if all(name in names for name in recipe):
            return tuple(names.index(name) for name in recipe)
    raise KeyError(f"no keypoints for style joint {style_joint} among {names}")


def style_input(
    tracks: Tracks, fps: float = STYLE_FPS, longest_segment: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The 2D style encoder's input: joint positions and confidences at `fps` (default 30).

    Args:
        tracks: keypoint tracks from any source (video, OpenPose, COCO JSON).
        fps: the output frame rate; tracks are linearly resampled by timestamp.
        longest_segment: keep only the longest run of frames with data (a long gap ends a
            track); with False the whole clip is returned, missing frames at confidence 0.

    Returns:
        positions: float32 (T, len(STYLE_JOINTS), 2), source pixels (x right, y down), joint
            order STYLE_JOINTS; 0 where there is no data.
        confidence: float32 (T, len(STYLE_JOINTS)) in [0, 1]; 0 marks no data, low values mark
            interpolated gaps. A style joint made from several keypoints takes their minimum.
    """
    resampled = tracks.resampled(fps)
    if longest_segment:
        resampled = resampled.longest_segment()
    keypoints = resampled.keypoints  # (T, K, 3), NaN where missing
    positions = np.zeros((len(keypoints), len(STYLE_JOINTS), 2), np.float32)
    confidence = np.zeros((len(keypoints), len(STYLE_JOINTS)), np.float32)
    for j, joint in enumerate(STYLE_JOINTS):
        sources = keypoints[:, list(recipe_for(joint, resampled.joints))]
        positions[:, j] = sources[..., :2].mean(axis=1)
        confidence[:, j] = sources[..., 2].min(axis=1)
    missing = ~np.isfinite(confidence) | ~np.isfinite(positions).all(axis=2)
    positions[missing] = 0.0
    confidence[missing] = 0.0
    return positions, confidence
