"""Which rig a skeleton is, and which of its joints plays each canonical joint.

RIGS is the registry: one RigSpec per known rig naming convention. Recognition tries every
entry that applies to a skeleton, in order, and takes the first that maps all REQUIRED
joints (else it reports the closest). Adding a rig is adding one entry.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from motion.errors import RigError
from motion.rigs.canonical import CANONICAL_NAMES, REQUIRED
from motion.skeleton import Skeleton


@dataclass(frozen=True)
class RigSpec:
    """A rig naming convention: {canonical joint: rig joint}, and when to try it."""

    name: str
    name_map: dict[str, str]
    # A prefix stripped from the rig's joint names first ("mixamorig:"); the reading is
    # only tried when some joint carries it.
    prefix: re.Pattern | None = None
    # A joint whose presence marks the convention (a Mixamo spine exported without prefix).
    marker: str | None = None
    # Only for a skeleton that has no joints beyond the mapped ones (None: either way).
    exact: bool | None = None

    def applies(self, skeleton: Skeleton) -> bool:
        names = skeleton.names
        if self.prefix is not None and not any(self.prefix.match(n) for n in names):
            return False
        if self.marker is not None and self.marker not in names:
            return False
        if self.exact is not None:
            return self.exact == (len(names) == len(self.match(skeleton)))
        return True

    def match(self, skeleton: Skeleton) -> dict[str, int]:
        """{canonical joint: index in skeleton} for the joints this convention finds."""
        prefix = self.prefix
        strip = (lambda n: prefix.sub("", n)) if prefix is not None else None
        return _match(skeleton, self.name_map, strip)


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


def _sided(table: dict[str, str], left: str, right: str) -> dict[str, str]:
    """A table written for the left side ({"UpperArm": "upperarm{}"}) for both sides."""
    out = {}
    for canon, rig in table.items():
        if "{}" in rig:
            out[f"{canon}_L"], out[f"{canon}_R"] = rig.format(left), rig.format(right)
        else:
            out[canon] = rig
    return out


_LIMBS = ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes")
# Unreal Engine mannequin (UE4; UE5's Manny has spine_01..05 and neck_01..02).
_UNREAL = _sided(
    {"Hips": "pelvis", "Spine": "spine_01", "Chest": "spine_03", "Neck": "neck_01",
     "Head": "head", **dict(zip(_LIMBS, ("clavicle_{}", "upperarm_{}", "lowerarm_{}",
     "hand_{}", "thigh_{}", "calf_{}", "foot_{}", "ball_{}"), strict=True))},
    "l", "r",
)  # fmt: skip
_UNREAL5 = {**_UNREAL, "Chest": "spine_05"}
# Blender Rigify: the metarig's names, which its DEF-/ORG- bones carry behind a prefix.
_RIGIFY = _sided(
    {"Hips": "spine", "Spine": "spine.001", "Chest": "spine.003", "Neck": "spine.004",
     "Head": "spine.006", **dict(zip(_LIMBS, ("shoulder.{}", "upper_arm.{}", "forearm.{}",
     "hand.{}", "thigh.{}", "shin.{}", "foot.{}", "toe.{}"), strict=True))},
    "L", "R",
)  # fmt: skip
# Biovision BVH (Hips, Chest, LeftCollar, LeftUpArm ...) and the MocapBank / MotionBuilder
# naming (LeftHip, LeftKnee, LeftShoulder for the upper arm, LeftElbow, LeftWrist ...).
_BIOVISION = _sided(
    {"Hips": "Hips", "Chest": "Chest", "Neck": "Neck", "Head": "Head",
     **dict(zip(_LIMBS, ("{}Collar", "{}UpArm", "{}LowArm", "{}Hand", "{}UpLeg", "{}LowLeg",
     "{}Foot", "{}Toe"), strict=True))},
    "Left", "Right",
)  # fmt: skip
_MOCAPBANK = _sided(
    {"Hips": "Hips", "Spine": "Chest", "Chest": "Chest2", "Neck": "Neck", "Head": "Head",
     **dict(zip(_LIMBS, ("{}Collar", "{}Shoulder", "{}Elbow", "{}Wrist", "{}Hip", "{}Knee",
     "{}Ankle", "{}Toe"), strict=True))},
    "Left", "Right",
)  # fmt: skip
_MOCAPBANK_ONE_CHEST = {**{k: v for k, v in _MOCAPBANK.items() if k != "Spine"}, "Chest": "Chest"}

RIGS: tuple[RigSpec, ...] = (
    RigSpec("bandai", {n: n for n in CANONICAL_NAMES if n != "joint_Root"}),
    RigSpec("mixamo", _MIXAMO, prefix=re.compile(r"^mixamorig\d*:")),
    RigSpec("mixamo", _MIXAMO, marker="Spine2"),
    # CMU names: the 21-joint reduction, then the 31-joint CMU/Xia rig.
    RigSpec("cmu21", _CMU, exact=True),
    RigSpec("cmu", _CMU, exact=False),
    RigSpec("unreal", _UNREAL5, marker="spine_05"),
    RigSpec("unreal", _UNREAL),
    RigSpec("rigify", _RIGIFY, prefix=re.compile(r"^(DEF|ORG)-")),
    RigSpec("rigify", _RIGIFY),
    RigSpec("biovision", _BIOVISION),
    RigSpec("mocapbank", _MOCAPBANK, marker="Chest2"),
    RigSpec("mocapbank", _MOCAPBANK_ONE_CHEST),
)


def load_name_map(path) -> dict[str, str]:
    """A user's JSON name map: {canonical joint: rig joint} (the inverse is accepted too)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RigError(f"cannot read name map {path}: {exc}") from exc
    return orient_name_map(data)


def orient_name_map(data) -> dict[str, str]:
    """A name map checked and turned canonical -> rig, whichever way round it was given."""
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
        yield "custom", _match(skeleton, orient_name_map(name_map))
        return
    for spec in RIGS:
        if spec.applies(skeleton):
            yield spec.name, spec.match(skeleton)


def resolve(skeleton: Skeleton, name_map=None) -> tuple[str, dict[str, int]]:
    """(rig name, {canonical joint: joint index}); RigError lists what is missing."""
    best = None
    for rig, found in _candidates(skeleton, name_map):
        if not _missing(found):
            return rig, found
        if best is None or len(_missing(found)) < len(_missing(best[1])):
            best = (rig, found)
    assert best is not None  # RIGS' first entry (bandai) applies to every skeleton
    rig, found = best
    hint = "" if name_map is not None else "; pass a JSON name map {canonical joint: your joint}"
    raise RigError(
        f"cannot map the rig onto the canonical rig (closest: {rig}); missing joints: "
        f"{', '.join(_missing(found))}{hint}"
    )


def recognise(skeleton: Skeleton, name_map=None) -> str:
    """The rig's name: 'bandai', 'cmu' (31-joint CMU/Xia), 'cmu21', 'mixamo', 'unreal',
    'rigify', 'biovision', 'mocapbank' or 'custom' (a user's name map).

    Raises RigError, listing the missing joints, when the rig cannot be mapped.
    """
    return resolve(skeleton, name_map)[0]


def joint_map(skeleton: Skeleton, name_map=None) -> dict[str, int]:
    """{canonical joint name: joint index in skeleton} for every joint that maps."""
    return resolve(skeleton, name_map)[1]
