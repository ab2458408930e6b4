"""Rigs: the canonical rig, recognising a rig by its joint names, and retargeting.

- canonical.py: the canonical rig (22 Bandai joints) the model works in;
- registry.py: RIGS, one RigSpec per known naming convention, and recognition;
- reference_pose.py: each rig posed in one standard T-pose, and its leg length;
- retargeting.py: moving a motion from one rig onto another.
"""

from motion.errors import RigError
from motion.rigs.canonical import (
    CANONICAL,
    CANONICAL_NAMES,
    FACING_JOINTS,
    FEET,
    FOOT_JOINTS,
    HIPS,
    REQUIRED,
)
from motion.rigs.reference_pose import leg_length
from motion.rigs.registry import RIGS, RigSpec, joint_map, load_name_map, recognise
from motion.rigs.retargeting import retarget, to_canonical

__all__ = [
    "CANONICAL",
    "CANONICAL_NAMES",
    "FACING_JOINTS",
    "FEET",
    "FOOT_JOINTS",
    "HIPS",
    "REQUIRED",
    "RIGS",
    "RigError",
    "RigSpec",
    "joint_map",
    "leg_length",
    "load_name_map",
    "recognise",
    "retarget",
    "to_canonical",
]
