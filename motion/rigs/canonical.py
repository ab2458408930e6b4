"""The canonical rig: the 22-joint Bandai Namco rig of the training data.

`joint_Root` is a static world anchor, then come the 21 body joints; the body's translation
lives in the position channels of `Hips`. Every other rig is mapped onto these joint names
(motion/rigs/registry.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from motion import rotations as R
from motion.skeleton import Skeleton

_DATA = json.loads(Path(__file__).with_name("canonical_rig.json").read_text())

CANONICAL = Skeleton(
    names=tuple(_DATA["names"]),
    parents=np.array(_DATA["parents"]),
    offsets=np.array(_DATA["offsets"]),
    channels=tuple(tuple(c) for c in _DATA["channels"]),
    end_sites={int(k): np.array(v) for k, v in _DATA["end_sites"].items()},
)
CANONICAL_NAMES = CANONICAL.names
# A standing frame of the Bandai data: the Bandai rest pose (every bone along +-X) is no
# human pose, so the canonical reference pose is built from this (see canonical_rig.json).
BASE_ROTATIONS = R.normalize(np.array(_DATA["base_rotations"]))
BASE_HIPS_TRANSLATION = np.array(_DATA["base_hips_translation"])

# Joints every rig must provide; the others are filled in when missing.
REQUIRED = (
    "Hips", "Head",
    "UpperArm_L", "LowerArm_L", "Hand_L", "UpperArm_R", "LowerArm_R", "Hand_R",
    "UpperLeg_L", "LowerLeg_L", "Foot_L", "UpperLeg_R", "LowerLeg_R", "Foot_R",
)  # fmt: skip
# Joints that define the facing direction (hips and shoulders, the shoulder joint proper
# rather than the clavicle), as kinematics.facing_direction takes them.
FACING_JOINTS = ("UpperLeg_L", "UpperLeg_R", "UpperArm_L", "UpperArm_R")
# Foot contact joints, in the column order of contacts.foot_contacts.
FOOT_JOINTS = ("Foot_L", "Toes_L", "Foot_R", "Toes_R")

HIPS = CANONICAL.index("Hips")
FEET = tuple(CANONICAL.index(n) for n in FOOT_JOINTS)
