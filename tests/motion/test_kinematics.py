"""Forward kinematics and body measures on a hand-built chain with hand-computed answers."""

import numpy as np

from motion import kinematics as K
from motion import rotations as R
from motion.skeleton import Motion, Skeleton

RY90 = R.from_axis_angle([0, 1, 0], np.pi / 2)  # +Z -> +X, +X -> -Z
RX90 = R.from_axis_angle([1, 0, 0], np.pi / 2)  # +Y -> +Z, +Z -> -Y


def chain() -> Skeleton:
    return Skeleton(
        names=("root", "mid", "tip"),
        parents=np.array([-1, 0, 1]),
        offsets=np.array([[0, 0, 0], [0, 0, 2], [0, 3, 0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
        end_sites={2: np.array([1.0, 0, 0])},
    )


def chain_motion(translations=None) -> Motion:
    rotations = np.stack([RY90, RX90, R.identity()])[None]
    return Motion(chain(), rotations, np.array([[1.0, 2, 3]]), 1 / 30, translations)


def test_forward_kinematics_by_hand():
    positions, globals_ = K.forward_kinematics(chain_motion())
    # root at its translation; mid = root + Ry90 (0,0,2); tip = mid + Ry90 Rx90 (0,3,0)
    np.testing.assert_allclose(positions[0], [[1, 2, 3], [3, 2, 3], [6, 2, 3]], atol=1e-12)
    np.testing.assert_allclose(globals_[0, 0], RY90, atol=1e-12)
    expected_tip = R.multiply(RY90, RX90)
    np.testing.assert_allclose(globals_[0, 2], expected_tip, atol=1e-12)
    # The End Site (1,0,0) under Ry90 Rx90 points along -Z.
    ends = K.end_site_positions(chain_motion())
    np.testing.assert_allclose(ends[2], [[6, 2, 2]], atol=1e-12)


def test_animated_translations_replace_offsets():
    translations = np.array([[[0, 0, 0], [0, 0, 2], [0, 5, 0]]], dtype=float)
    positions, _ = K.forward_kinematics(chain_motion(translations))
    np.testing.assert_allclose(positions[0, 2], [8, 2, 3], atol=1e-12)


def test_arrays_version_broadcasts_over_batches():
    m = chain_motion()
    batch_rot = np.broadcast_to(m.rotations, (4, 1, 3, 4))
    batch_trans = np.broadcast_to(m.local_translations(), (4, 1, 3, 3))
    positions, _ = K.forward_kinematics_arrays(m.skeleton.parents, batch_rot, batch_trans)
    assert positions.shape == (4, 1, 3, 3)
    np.testing.assert_allclose(positions[2, 0, 2], [6, 2, 3], atol=1e-12)


def test_rest_positions_and_body_height():
    upright = Skeleton(
        names=("hips", "knee", "head"),
        parents=np.array([-1, 0, 0]),
        offsets=np.array([[0, 0, 0], [0, -4, 0], [0, 6, 0]]),
        channels=((), (), ()),
        end_sites={1: np.array([0, -5.0, 1]), 2: np.array([0, 1.0, 0])},
    )
    np.testing.assert_allclose(K.rest_positions(upright), [[0, 0, 0], [0, -4, 0], [0, 6, 0]])
    assert K.body_height(upright) == 16  # from the knee's End Site (-9) to the head's (7)


def test_facing_direction_and_yaw():
    # Left is +X for a Y-up character facing +Z.
    positions = np.array([[1.0, 1, 0], [-1, 1, 0], [1, 2, 0], [-1, 2, 0]])
    np.testing.assert_allclose(K.facing_direction(positions, 0, 1, 2, 3), [0, 0, 1], atol=1e-12)
    turned = R.rotate(RY90, positions)
    forward = K.facing_direction(turned, 0, 1, 2, 3)
    np.testing.assert_allclose(forward, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R.rotate(K.yaw_rotation(forward), [0, 0, 1.0]), forward, atol=1e-12)


def test_fk_of_one_limb_gives_the_same_numbers_and_nan_elsewhere():
    from motion import rigs
    from tests.motion.motion_data import XIA, xia

    motion = xia(XIA[1])
    foot = rigs.joint_map(motion.skeleton)["Foot_L"]
    chain, j = [], foot
    while j >= 0:
        chain.append(j)
        j = motion.skeleton.parents[j]
    full_p, full_g = K.forward_kinematics(motion)
    part_p, part_g = K.forward_kinematics(motion, only=[foot])
    np.testing.assert_array_equal(part_p[:, chain], full_p[:, chain])
    np.testing.assert_array_equal(part_g[:, chain], full_g[:, chain])
    others = [k for k in range(motion.skeleton.num_joints) if k not in chain]
    assert np.isnan(part_p[:, others]).all() and np.isnan(part_g[:, others]).all()
