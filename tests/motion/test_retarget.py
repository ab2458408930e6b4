"""Retargeting between rigs, on the Xia samples (CMU rig) and Bandai clips (canonical rig)."""

import numpy as np
import pytest

from motion import contacts, rigs
from motion.errors import RigError
from motion.kinematics import body_height, forward_kinematics
from motion.rigs import retargeting
from tests.motion.motion_data import XIA, bandai, xia
from tests.motion.test_rigs import CMU_EXTRAS, renamed, subset

EFFECTORS = {
    "head": ("Head",),
    "hands": ("Hand_L", "Hand_R"),
    "feet": ("Foot_L", "Toes_L", "Foot_R", "Toes_R"),
}


def round_trip_error(motion, group):
    """Largest end-effector error of user rig -> canonical -> user rig, in body heights."""
    back = rigs.retarget(rigs.to_canonical(motion), motion.skeleton)
    assert back.skeleton is motion.skeleton and back.num_frames == motion.num_frames
    found = rigs.joint_map(motion.skeleton)
    joints = [found[n] for n in EFFECTORS[group]]
    before, after = forward_kinematics(motion)[0], forward_kinematics(back)[0]
    error = np.linalg.norm(before[:, joints] - after[:, joints], axis=-1).max()
    return error / body_height(motion.skeleton)


CASES = [(name, group) for name in XIA for group in EFFECTORS]


@pytest.mark.parametrize("name, group", CASES)
def test_round_trip_keeps_end_effectors(name, group):
    assert round_trip_error(xia(name), group) <= 0.006


def test_bandai_clip_to_canonical_is_itself():
    clip = bandai("walk_old_001")
    for out in (rigs.to_canonical(clip), rigs.retarget(clip, rigs.CANONICAL)):
        assert out.skeleton.names == rigs.CANONICAL_NAMES
        error = np.abs(forward_kinematics(out)[0] - forward_kinematics(clip)[0]).max()
        assert error < 1e-6 * body_height(clip.skeleton)


def test_xia_in_the_canonical_rig_stands_like_a_bandai_clip():
    walk = bandai("walk_normal_001")
    ref = forward_kinematics(walk)[0]
    for name in XIA:
        source = xia(name)
        canon = rigs.to_canonical(source)
        assert canon.skeleton is rigs.CANONICAL and canon.frame_time == source.frame_time
        pos = forward_kinematics(canon)[0]
        # Feet on the floor and hips at standing height, as in the training data (cm).
        feet = list(rigs.FEET)
        assert np.all(np.abs(pos[:, feet, 1].min(0) - ref[:, feet, 1].min(0)) < 4.0)
        assert 0.9 < np.median(pos[:, rigs.HIPS, 1]) / np.median(ref[:, rigs.HIPS, 1]) < 1.1
        # Feet that stand still in the source stand still in the canonical rig too.
        planted = contacts.foot_contacts(source)
        found = rigs.joint_map(source.skeleton)
        src_feet = [found[rigs.CANONICAL_NAMES[j]] for j in feet]
        src_pos = forward_kinematics(source)[0]
        unit_s = rigs.leg_length(source.skeleton)
        unit_c = rigs.leg_length(rigs.CANONICAL)
        ankles = [0, 2]
        skate_s = (
            contacts.skating(
                src_pos[:, [src_feet[a] for a in ankles]], planted[:, ankles], source.frame_time
            )
            / unit_s
        )
        skate_c = (
            contacts.skating(
                pos[:, [feet[a] for a in ankles]], planted[:, ankles], canon.frame_time
            )
            / unit_c
        )
        assert skate_c < 1.25 * skate_s + 0.01


def test_retarget_onto_other_rigs_and_back():
    source = xia(XIA[1])
    cmu21 = subset(source.skeleton, CMU_EXTRAS)
    mixamo = renamed(source.skeleton, lambda n: "mixamorig:" + {"Spine1": "Spine2"}.get(n, n))
    canon = rigs.to_canonical(source)
    for target in (cmu21, mixamo):
        out = rigs.retarget(canon, target)
        assert out.skeleton is target
        pos = forward_kinematics(out)[0]
        found = rigs.joint_map(target)
        height = body_height(target)
        # Same proportions as the source: the feet land where the source's do.
        src = forward_kinematics(source)[0]
        src_found = rigs.joint_map(source.skeleton)
        for name in ("Foot_L", "Foot_R"):
            error = np.linalg.norm(pos[:, found[name]] - src[:, src_found[name]], axis=-1)
            assert error.max() < 0.01 * height


def test_unmappable_target_is_a_rig_error():
    skeleton = renamed(xia(XIA[0]).skeleton, lambda n: n.replace("Left", "Port"))
    with pytest.raises(RigError, match="UpperLeg_L"):
        rigs.retarget(rigs.to_canonical(xia(XIA[0])), skeleton)


def test_soft_reach_keeps_goals_in_reach_and_is_invertible():
    hip = np.zeros((1, 3))
    reach = 80.0
    dist = np.linspace(0.0, 1.1 * reach, 2001)
    goals = dist[:, None] * np.array([[0.6, -0.8, 0.0]])
    eased = retargeting._soft_reach(hip, goals, reach)
    eased_dist = np.linalg.norm(eased, axis=-1)
    assert np.all(eased_dist <= reach + 1e-9) and np.all(np.diff(eased_dist) >= -1e-12)
    near = dist <= (1 - retargeting._PELVIS_SLACK) * reach
    assert np.allclose(eased[near], goals[near])
    back = retargeting._soft_reach(hip, eased, reach, inverse=True)
    kept = dist <= (1 + retargeting._PELVIS_SLACK) * reach
    assert np.allclose(back[kept], goals[kept], atol=1e-6 * reach)


def test_each_rig_is_posed_once_and_shared_read_only():
    from motion.rigs.reference_pose import rig_pose

    first, again = xia(XIA[0]), xia(XIA[0])  # parsed twice: two Skeleton objects
    assert first.skeleton is not again.skeleton
    pose = rig_pose(first.skeleton)
    assert rig_pose(again.skeleton) is pose
    assert not pose.locals.flags.writeable and not pose.globals.flags.writeable
    # A rig of other proportions is posed on its own.
    bigger = first.skeleton.__class__(
        first.skeleton.names,
        first.skeleton.parents,
        first.skeleton.offsets * 2.0,
        first.skeleton.channels,
        first.skeleton.end_sites,
    )
    assert rig_pose(bigger) is not pose
    assert rig_pose(bigger).leg_length == pytest.approx(2.0 * pose.leg_length)
