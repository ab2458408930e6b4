"""Canonical rig, rig recognition and name maps, on real rigs (Bandai clips, Xia samples)."""

import json

import numpy as np
import pytest

from motion import rigs
from motion.errors import RigError
from motion.kinematics import forward_kinematics
from motion.skeleton import Skeleton
from tests.motion.motion_data import XIA, bandai, xia

BANDAI_ORDER = (
    "joint_Root", "Hips", "Spine", "Chest", "Neck", "Head",
    "Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L",
    "Shoulder_R", "UpperArm_R", "LowerArm_R", "Hand_R",
    "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L",
    "UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R",
)  # fmt: skip
CMU_EXTRAS = (
    "LHipJoint",
    "RHipJoint",
    "LowerBack",
    "Neck",
    "LeftFingerBase",
    "LeftHandIndex1",
    "LThumb",
    "RightFingerBase",
    "RightHandIndex1",
    "RThumb",
)


def subset(skeleton: Skeleton, drop) -> Skeleton:
    """The skeleton without joints that are zero-length links or leaves (as CMU's are)."""
    keep = [j for j, n in enumerate(skeleton.names) if n not in drop]
    new_index = {j: i for i, j in enumerate(keep)}
    parents, offsets = [], []
    for j in keep:
        p, off = skeleton.parents[j], skeleton.offsets[j].copy()
        while p >= 0 and p not in new_index:
            off = off + skeleton.offsets[p]  # dropped links have zero rotation at rest
            p = skeleton.parents[p]
        parents.append(new_index.get(p, -1))
        offsets.append(off)
    return Skeleton(
        tuple(skeleton.names[j] for j in keep),
        np.array(parents),
        np.array(offsets),
        tuple(skeleton.channels[j] for j in keep),
        {new_index[j]: v for j, v in skeleton.end_sites.items() if j in new_index},
    )


def renamed(skeleton: Skeleton, rename) -> Skeleton:
    return Skeleton(
        tuple(rename(n) for n in skeleton.names),
        skeleton.parents,
        skeleton.offsets,
        skeleton.channels,
        skeleton.end_sites,
    )


def test_canonical_rig_is_the_bandai_rig():
    source = bandai("bye_normal_001").skeleton  # the clip canonical_rig.json was taken from
    np.testing.assert_allclose(rigs.CANONICAL.offsets, source.offsets, atol=1e-5)
    for clip in ("walk_normal_001", "run_normal_001", "walk_old_001"):
        skeleton = bandai(clip).skeleton
        assert rigs.CANONICAL_NAMES == BANDAI_ORDER == skeleton.names
        np.testing.assert_array_equal(rigs.CANONICAL.parents, skeleton.parents)
        assert rigs.CANONICAL.channels == skeleton.channels
        assert sorted(rigs.CANONICAL.end_sites) == sorted(skeleton.end_sites)
        # Clips differ in the Hips offset (the Hips are animated anyway) and by hundredths
        # of a millimetre elsewhere.
        body = [j for j in range(len(BANDAI_ORDER)) if j != rigs.HIPS]
        np.testing.assert_allclose(rigs.CANONICAL.offsets[body], skeleton.offsets[body], atol=0.1)


def test_canonical_base_pose_is_the_standing_bandai_frame():
    clip = bandai("bye_normal_001")
    base = rigs.canonical.BASE_ROTATIONS
    np.testing.assert_allclose(np.abs(np.sum(base * clip.rotations[0], -1)), 1, atol=1e-6)


def test_index_helpers_name_the_right_joints():
    names = rigs.CANONICAL_NAMES
    assert [names[j] for j in rigs.FEET] == ["Foot_L", "Toes_L", "Foot_R", "Toes_R"]
    assert names[rigs.HIPS] == "Hips"


def test_recognition_iterates_the_registry(monkeypatch):
    """A rig is one registry entry: recognition needs nothing else."""
    from motion.rigs import registry

    skeleton = renamed(xia(XIA[0]).skeleton, lambda n: "my_" + n)
    with pytest.raises(RigError):
        rigs.recognise(skeleton)
    cmu = next(spec for spec in rigs.RIGS if spec.name == "cmu")
    mine = rigs.RigSpec("mine", {c: "my_" + n for c, n in cmu.name_map.items()})
    monkeypatch.setattr(registry, "RIGS", (*rigs.RIGS, mine))
    assert rigs.recognise(skeleton) == "mine"


def test_recognises_bandai_and_xia():
    assert rigs.recognise(bandai("run_normal_001").skeleton) == "bandai"
    assert rigs.recognise(rigs.CANONICAL) == "bandai"
    for name in XIA:
        skeleton = xia(name).skeleton
        assert skeleton.num_joints == 31
        assert rigs.recognise(skeleton) == "cmu"
        assert rigs.joint_map(skeleton)["Chest"] == skeleton.index("Spine1")


def test_recognises_a_21_joint_cmu_subset():
    skeleton = subset(xia(XIA[1]).skeleton, CMU_EXTRAS)
    assert skeleton.num_joints == 21
    assert rigs.recognise(skeleton) == "cmu21"
    assert len(rigs.joint_map(skeleton)) == 21


def test_recognises_mixamo_names():
    mixamo = {"Spine1": "Spine2", "Neck": "NeckBase", "Neck1": "Neck"}
    skeleton = renamed(xia(XIA[0]).skeleton, lambda n: "mixamorig:" + mixamo.get(n, n))
    assert rigs.recognise(skeleton) == "mixamo"
    found = rigs.joint_map(skeleton)
    assert skeleton.names[found["Chest"]] == "mixamorig:Spine2"
    assert skeleton.names[found["Neck"]] == "mixamorig:Neck"


def test_json_name_map_for_any_rig(tmp_path):
    motion = xia(XIA[2])
    skeleton = renamed(motion.skeleton, lambda n: "bone_" + n.lower())
    cmu = next(spec for spec in rigs.RIGS if spec.name == "cmu")
    table = {c: "bone_" + n.lower() for c, n in cmu.name_map.items()}
    path = tmp_path / "map.json"
    path.write_text(json.dumps({v: k for k, v in table.items()}))  # either direction
    name_map = rigs.load_name_map(path)
    assert name_map == table
    assert rigs.recognise(skeleton, name_map) == "custom"
    with pytest.raises(RigError):
        rigs.recognise(skeleton)
    mine = rigs.to_canonical(motion.copy(skeleton=skeleton), name_map)
    theirs = rigs.to_canonical(motion)
    np.testing.assert_allclose(
        forward_kinematics(mine)[0], forward_kinematics(theirs)[0], atol=1e-9
    )


def test_unmappable_rig_lists_missing_joints():
    gone = {"LeftHand": "Paw", "RightFoot": "Hoof"}
    skeleton = renamed(xia(XIA[0]).skeleton, lambda n: gone.get(n, n))
    with pytest.raises(RigError) as err:
        rigs.recognise(skeleton)
    assert "Hand_L" in str(err.value) and "Foot_R" in str(err.value)
    assert "Hand_R" not in str(err.value)
    with pytest.raises(RigError, match="Hand_L"):
        rigs.to_canonical(xia(XIA[0]).copy(skeleton=skeleton))


def test_bad_name_maps_are_rig_errors(tmp_path):
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(RigError):
        rigs.load_name_map(tmp_path / "bad.json")
    with pytest.raises(RigError, match="Tail"):
        rigs.recognise(rigs.CANONICAL, {"Tail": "Wing"})
