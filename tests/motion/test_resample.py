"""Frame-rate conversion."""

import numpy as np
import pytest

from motion import bvh
from motion import rotations as R
from motion.errors import InputError
from motion.kinematics import body_height, forward_kinematics
from motion.paths import samples_dir
from motion.resample import resample
from motion.skeleton import Motion
from tests.motion.test_bvh import TWO_JOINTS

XIA = sorted((samples_dir() / "bvh").glob("xia_*.bvh"))


@pytest.mark.parametrize("path", XIA, ids=lambda p: p.name)
def test_xia_120_to_30_and_back(path):
    m = bvh.load(path)
    assert m.fps == pytest.approx(120, rel=1e-3)
    low = resample(m, 30)
    assert low.frame_time == 1 / 30
    # Same time span, to within half a new frame.
    span, low_span = (m.num_frames - 1) * m.frame_time, (low.num_frames - 1) * low.frame_time
    assert abs(low_span - span) <= 0.5 / 30 + 1e-9
    back = resample(low, m.fps)
    assert abs(back.num_frames - m.num_frames) <= 2
    n = min(back.num_frames, m.num_frames)
    original, _ = forward_kinematics(m)
    again, _ = forward_kinematics(back)
    error = np.linalg.norm(again[:n] - original[:n], axis=-1) / body_height(m.skeleton)
    # 30 fps loses some fast detail, but the motion stays close.
    assert error.mean() < 0.002
    assert error.max() < 0.03


def test_same_fps_is_identity():
    m = bvh.load(XIA[0])
    same = resample(m, m.fps)
    assert same is not m and same.frame_time == m.frame_time
    np.testing.assert_array_equal(same.rotations, m.rotations)
    np.testing.assert_array_equal(same.root_translation, m.root_translation)


def test_upsample_then_downsample_recovers_the_frames():
    m = bvh.loads(TWO_JOINTS)  # 30 fps, 2 frames
    m = resample(m, 30)
    up = resample(m, 120)
    assert up.num_frames == 5
    down = resample(up, 30)
    np.testing.assert_allclose(down.rotations, m.rotations, atol=1e-12)
    np.testing.assert_allclose(down.root_translation, m.root_translation, atol=1e-12)


def test_midpoints_are_slerp_and_lerp():
    m = bvh.loads(TWO_JOINTS)  # frame 0: root at (1,2,3); frame 1: root turned 90 deg about Z
    m = Motion(m.skeleton, m.rotations, m.root_translation, 0.1, translations=None)
    mid = resample(m, 20)  # 3 frames: 0, the midpoint, 1
    assert mid.num_frames == 3
    np.testing.assert_allclose(mid.root_translation[1], [0.5, 1, 1.5], atol=1e-12)
    expected = R.from_axis_angle([0, 0, 1], np.pi / 4)
    np.testing.assert_allclose(mid.rotations[1, 0], expected, atol=1e-12)
    np.testing.assert_allclose(mid.rotations[2], m.rotations[1], atol=1e-12)


def test_animated_translations_are_interpolated():
    m = bvh.loads(TWO_JOINTS)
    translations = m.local_translations()
    translations[1, 1] = [0, 20, 0]
    m = Motion(m.skeleton, m.rotations, m.root_translation, 0.1, translations=translations)
    mid = resample(m, 20)
    np.testing.assert_allclose(mid.translations[1, 1], [0, 15, 0], atol=1e-12)


@pytest.mark.parametrize("fps", [0, -30, float("nan"), float("inf")])
def test_bad_fps(fps):
    with pytest.raises(InputError):
        resample(bvh.loads(TWO_JOINTS), fps)


def test_upsampling_puts_no_kink_at_the_keys():
    """30 fps keys of a smooth swing, upsampled to 120 fps: the angular acceleration at the
    keys is no larger than between them (straight segments would put a spike at every key)."""
    m = bvh.loads(TWO_JOINTS)
    t = np.arange(31) / 30
    angle = 0.8 * np.sin(2 * np.pi * 1.3 * t)
    rotations = np.repeat(m.rotations[:1], len(t), axis=0)
    rotations[:, 1] = R.from_axis_angle([0, 0, 1], angle)
    keys = Motion(m.skeleton, rotations, np.repeat(m.root_translation[:1], len(t), 0), 1 / 30)
    up = resample(keys, 120)
    w, z = up.rotations[:, 1, 0], up.rotations[:, 1, 3]
    theta = 2 * np.arctan2(z, w)
    accel = np.abs(np.diff(theta, 2)) * 120**2
    true = 0.8 * (2 * np.pi * 1.3) ** 2
    # The spline's acceleration stays near the true curve's everywhere, keys included.
    assert accel[8:-8].max() < 1.2 * true
    # And it follows the curve itself closely.
    expected = 0.8 * np.sin(2 * np.pi * 1.3 * np.arange(up.num_frames) / 120)
    np.testing.assert_allclose(theta, expected, atol=2e-3)
