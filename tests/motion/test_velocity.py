"""The eq. 2 velocity factor and the time warp, on real clips."""

import numpy as np
import pytest

from motion import velocity
from motion.kinematics import body_height, forward_kinematics
from tests.motion.motion_data import XIA, bandai, xia
from tests.motion.test_contacts import scaled


def warp_error(motion, factor):
    back = velocity.time_warp(velocity.time_warp(motion, factor), 1.0 / factor)
    n = min(back.num_frames, motion.num_frames)
    assert abs(back.num_frames - motion.num_frames) <= 2
    diff = forward_kinematics(back)[0][:n] - forward_kinematics(motion)[0][:n]
    return np.linalg.norm(diff, axis=-1).max() / body_height(motion.skeleton)


@pytest.mark.parametrize("name", XIA)
@pytest.mark.parametrize("factor", [1.3, 0.7, 1.85])
def test_warp_with_swapped_factors_recovers_the_original(name, factor):
    assert warp_error(xia(name), factor) <= 1e-3


def test_slowing_a_30_fps_clip_down_and_up_again_recovers_it():
    # Speeding a 30 fps clip up first drops frames, whose detail cannot come back; the
    # other order keeps every frame.
    assert warp_error(bandai("walk_normal_001"), 0.7) <= 1e-3


def test_warp_changes_the_velocity_factor_by_the_factor():
    motion = xia(XIA[2])
    v = velocity.velocity_factor(motion)
    for factor in (0.6, 1.4):
        warped = velocity.time_warp(motion, factor)
        assert warped.frame_time == motion.frame_time
        assert abs(warped.num_frames - (motion.num_frames - 1) / factor - 1) < 1
        assert velocity.velocity_factor(warped) == pytest.approx(factor * v, rel=0.03)


def test_warp_keeps_the_root_trajectory():
    motion = bandai("walk_normal_001")
    warped = velocity.time_warp(motion, 1.5)
    hips_before = forward_kinematics(motion)[0][:, 1]
    hips_after = forward_kinematics(warped)[0][:, 1]
    np.testing.assert_allclose(hips_after[0], hips_before[0], atol=1e-9)
    np.testing.assert_allclose(hips_after[::2], hips_before[::3][: len(hips_after[::2])], atol=1e-9)


def test_velocity_factor_ignores_units_and_frame_rate():
    motion = xia(XIA[1])
    v = velocity.velocity_factor(motion)
    assert 0.5 < v < 20  # leg lengths per second
    assert velocity.velocity_factor(scaled(motion, 0.01)) == pytest.approx(v, rel=1e-9)
    quarter = motion.copy(
        rotations=motion.rotations[::4],
        root_translation=motion.root_translation[::4],
        frame_time=motion.frame_time * 4,
    )
    assert velocity.velocity_factor(quarter) == pytest.approx(v, rel=0.1)
    # Faster styles have larger factors: a walk vs the same walk played 1.5x as fast.
    assert velocity.velocity_factor(velocity.time_warp(motion, 1.5)) > 1.4 * v


def test_velocity_factor_of_2d_tracks():
    motion = bandai("walk_normal_001")
    pos = forward_kinematics(motion)[0]
    v3 = velocity.velocity_factor_positions(pos, motion.frame_time, root=1)
    side = pos[..., [2, 1]]  # seen from the side, as a video would
    v2 = velocity.velocity_factor_positions(side, motion.frame_time, root=1)
    assert 0.5 * v3 < v2 <= v3 + 1e-9
    gaps = side.copy()
    gaps[::7, 5] = np.nan  # undetected joints are ignored, not propagated
    assert np.isfinite(velocity.velocity_factor_positions(gaps, motion.frame_time, root=None))
    assert velocity.velocity_factor_positions(side * 3, motion.frame_time, 1, scale=3.0) == (
        pytest.approx(v2)
    )


def test_retime_keeps_a_planted_foot_planted(held_out_walk):
    """Retimed at a pace that drifts by 5 % (whole frames at both ends), the walk's feet
    slide about as much as the clip's own do over their contact frames (9 % more measured:
    between frames each joint's rotation is interpolated on its own, so a planted foot
    moves a little)."""
    from motion import rigs
    from motion.contacts import foot_contacts, skating

    def skate(m):
        found = rigs.joint_map(m.skeleton)
        feet = forward_kinematics(m)[0][:, [found["Foot_L"], found["Foot_R"]]]
        return skating(feet, foot_contacts(m)[:, [0, 2]], m.frame_time)

    n = held_out_walk.num_frames
    t = np.arange(n, dtype=np.float64)
    drift = 0.05 * (n - 1) / np.pi * np.sin(np.pi * t / (n - 1))  # pace 1 +- 0.05
    retimed = velocity.retime(held_out_walk, t + drift)
    assert retimed.num_frames == n
    own = forward_kinematics(held_out_walk)[0]
    np.testing.assert_allclose(forward_kinematics(retimed)[0][[0, -1]], own[[0, -1]], atol=1e-3)
    assert skate(retimed) < 1.1 * skate(held_out_walk)
    same = forward_kinematics(velocity.retime(held_out_walk, t))[0]
    np.testing.assert_allclose(same, own, atol=1e-3)
