"""Prolonging a cyclic motion (motion/cycles.py) on a real held-out walk."""

import numpy as np
import pytest

from motion import cycles
from motion.errors import InputError
from motion.kinematics import forward_kinematics
from motion.rigs import joint_map


def test_a_walk_is_prolonged_without_a_jump(held_out_walk):
    i, j, mismatch = cycles.find_loop(held_out_walk)
    assert j - i >= cycles.MIN_CYCLE_SECONDS * held_out_walk.fps
    long, info = cycles.extend(held_out_walk, 20.0)
    assert long.num_frames == round(20.0 * held_out_walk.fps)
    assert info["loop_frames"] == [i, j] and info["repeats"] >= 1
    np.testing.assert_array_equal(long.rotations[:j], held_out_walk.rotations[:j])
    hips = joint_map(long.skeleton)["Hips"]
    path = forward_kinematics(long)[0][:, hips]
    step = np.linalg.norm(np.diff(path[:, [0, 2]], axis=0), axis=1)
    own = np.linalg.norm(
        np.diff(forward_kinematics(held_out_walk)[0][:, hips][:, [0, 2]], axis=0), axis=1
    )
    # At each seam the hips move on by about one frame's step, not jump back to the loop's
    # start, and their height stays the clip's.
    seams = [j - 1 + k * (j - i) for k in range(info["repeats"])]
    assert step[[s for s in seams if s < len(step)]].max() < 2 * own.max()
    assert path[:, 1].min() > forward_kinematics(held_out_walk)[0][:, hips, 1].min() - 1e-6
    # the walk goes on: it ends far from where the clip ended
    assert np.linalg.norm(path[-1, [0, 2]] - path[held_out_walk.num_frames - 1, [0, 2]]) > 100


def test_extend_refuses_what_it_cannot_do(held_out_walk):
    with pytest.raises(InputError, match="not longer than the content") as e:
        cycles.extend(held_out_walk, 3.0)
    assert e.value.field == "extend"
    short = held_out_walk.copy(
        rotations=held_out_walk.rotations[:20],
        root_translation=held_out_walk.root_translation[:20],
        translations=None
        if held_out_walk.translations is None
        else held_out_walk.translations[:20],
    )
    with pytest.raises(InputError, match="needs a cyclic clip"):
        cycles.extend(short, 10.0)


def test_the_loop_matches_the_body_not_where_it_stands(held_out_walk):
    """The rig's static joint_Root is not part of the pose the loop matches: with it, the
    hips' distance from the room's origin counted as pose, and the best loop of this walk
    was 1.1 s with an 8.6 cm mismatch; on the body alone it is several strides."""
    i, j, mismatch = cycles.find_loop(held_out_walk)
    assert (j - i) / held_out_walk.fps > 2.0
    assert mismatch < 3.0  # cm, pose plus velocity per joint
    poses, _ = cycles.body_poses(held_out_walk)
    assert poses.shape[1] == held_out_walk.skeleton.num_joints - 1  # all but joint_Root


def test_a_walk_strides_and_a_still_pose_does_not(held_out_walk):
    left, right = cycles.landings(held_out_walk)
    assert len(left) >= 5 and len(right) >= 5
    assert 25 <= cycles.stride_frames(held_out_walk) <= 40  # ~1 s at 30 fps
    still = held_out_walk.copy(
        rotations=np.repeat(held_out_walk.rotations[:1], 90, axis=0),
        root_translation=np.repeat(held_out_walk.root_translation[:1], 90, axis=0),
        translations=None,
    )
    assert cycles.stride_frames(still) is None


def test_prolong_plays_the_clip_to_its_end_and_walks_on(held_out_walk):
    n = held_out_walk.num_frames
    long = cycles.prolong(held_out_walk, n + 40)
    assert long.num_frames == n + 40
    i, j, _ = cycles.loop_to_end(held_out_walk)
    assert j == n - 1 and i <= n - 1 - cycles.MIN_CYCLE_SECONDS * held_out_walk.fps
    np.testing.assert_array_equal(long.rotations[: n - 1], held_out_walk.rotations[: n - 1])
    hips = joint_map(long.skeleton)["Hips"]
    path = forward_kinematics(long)[0][:, hips]
    step = np.linalg.norm(np.diff(path[:, [0, 2]], axis=0), axis=1)
    own = np.linalg.norm(
        np.diff(forward_kinematics(held_out_walk)[0][:, hips][:, [0, 2]], axis=0), axis=1
    )
    assert step[n - 2 :].max() < 2 * own.max()  # no jump where the repeat starts
    assert cycles.prolong(held_out_walk, n) is held_out_walk


def test_the_body_is_the_hips_and_every_joint_below_them(held_out_walk):
    names = held_out_walk.skeleton.names
    body = [names[j] for j in cycles.body_joints(held_out_walk.skeleton)]
    assert body[0] == "Hips" and "joint_Root" not in body  # the Bandai rig's room anchor
    assert len(body) == len(names) - 1  # everything else hangs below the hips
