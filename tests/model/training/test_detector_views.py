"""Detector-format views of training windows: keypoint definitions, the camera, and the
preparation being exactly what inference does to tracks of those keypoints."""

import numpy as np
import pytest

from model.runtime import representation as rep
from model.training import detector_views as dv
from pose2d import STYLE_JOINTS, Tracks, style_input

pytestmark = pytest.mark.torch  # the training package (and its data cache)


@pytest.fixture(scope="module")
def windows(prepared_data):
    prepared = prepared_data
    rows = np.random.default_rng(0).choice(np.flatnonzero(~prepared.window_is_test), 6)
    frames = prepared.windows[rows, 1][:, None] + np.arange(32)
    joints = tuple(prepared.meta["joints"])
    up = dv.head_up(prepared.features[frames], prepared.parents, joints)
    return prepared.positions[frames], up, joints


def test_keypoints_sit_where_a_detector_puts_them(windows):
    positions, up, joints = windows
    kp = dv.keypoints_from_rig(positions, up, joints)
    at = lambda name: kp[..., dv.KEYPOINTS.index(name), :]  # noqa: E731
    joint = lambda name: positions[..., joints.index(name), :]  # noqa: E731
    assert np.allclose(at("left_hip"), joint("UpperLeg_L"))  # the thigh head, not Hips
    assert np.allclose(at("right_shoulder"), joint("UpperArm_R"))
    ears = 0.5 * (at("left_ear") + at("right_ear"))
    assert np.allclose(ears, joint("Head") + dv.EAR_UP_CM * up, atol=1e-4)
    assert np.allclose(np.linalg.norm(up, axis=-1), 1.0, atol=1e-5)
    assert np.median(up[..., 1]) > 0.8  # the head's up axis points up in most frames


def test_a_far_frontal_camera_is_the_orthographic_view(windows):
    positions, up, joints = windows
    far = dv.Cameras(
        yaw_deg=0.0,
        distance=(1e6, 1e6),
        height=(94.0, 94.0),
        focal_px=(1e6, 1e6),
        pitch_jitter_deg=0.0,
        roll_deg=0.0,
    )
    pixels, seen = dv.detector_pixels(positions, up, joints, np.random.default_rng(0), None, far)
    kp = dv.keypoints_from_rig(positions, up, joints)
    # image x = the character's left (+X), image y down = -Y, one pixel per cm here
    assert seen.all()
    assert np.allclose(pixels[..., 0] - 640.0, kp[..., 0], atol=0.05)
    assert np.allclose(360.0 - pixels[..., 1], kp[..., 1], atol=0.05)


def test_views_are_prepared_as_inference_prepares_tracks(windows):
    positions, up, joints = windows
    views = dv.detector_views(positions, up, joints, np.random.default_rng(3), None, 120.0)
    pixels, _ = dv.detector_pixels(positions, up, joints, np.random.default_rng(3), None)
    for i, p in enumerate(pixels):
        keypoints = np.concatenate([p, np.ones(p.shape[:2] + (1,))], axis=-1)
        tracks = Tracks(
            fps=30.0,
            width=1280,
            height=720,
            model="rendered",
            joints=dv.KEYPOINTS,
            keypoints=keypoints.astype(np.float32),
            person_found=np.ones(len(p), bool),
            interpolated=np.zeros(len(p), bool),
            times=np.arange(len(p)) / 30.0,
        )
        xy, confidence = style_input(tracks, fps=30.0)
        expected = rep.style_positions_from_pixels(xy, confidence > 0, STYLE_JOINTS, 120.0)
        assert np.allclose(views[i], expected, atol=1e-3)
    hips = STYLE_JOINTS.index("Hips")
    assert np.allclose(views[:, :, hips], 0.0)  # root-relative at the thigh midpoint


def test_noise_and_dropouts_follow_the_model(windows):
    positions, up, joints = windows
    noise = dv.Noise(sigma={k: 0.05 for k in dv.KEYPOINTS}, occlusions=0.0)
    rng = np.random.default_rng(1)
    clean, _ = dv.detector_pixels(positions, up, joints, np.random.default_rng(1), None)
    noisy, seen = dv.detector_pixels(positions, up, joints, rng, noise)
    assert 0.02 < 1 - seen.mean() < 0.15  # 2 % dropouts, 3 % missing frames, resampling
    assert not np.allclose(clean, noisy)
    measured = dv.Noise.load()
    assert set(measured.sigma) >= {"left_wrist", "right_knee", "left_hip"}
    assert all(0.005 < s < 0.3 for s in measured.sigma.values())


def test_a_mirrored_window_is_the_mirror_image_of_its_view(windows):
    positions, up, joints = windows
    m_pos, m_up = dv.mirrored(positions, up, joints)
    again = dv.mirrored(m_pos, m_up, joints)
    assert np.array_equal(again[0], positions) and np.array_equal(again[1], up)
    left, right = joints.index("Hand_L"), joints.index("Hand_R")
    assert np.allclose(m_pos[..., left, 0], -positions[..., right, 0])
    assert np.allclose(m_pos[..., left, 1:], positions[..., right, 1:])
    far = dv.Cameras(
        yaw_deg=0.0, distance=(1e6, 1e6), height=(94.0, 94.0), focal_px=(1e6, 1e6),
        pitch_jitter_deg=0.0, roll_deg=0.0,
    )  # fmt: skip
    px, _ = dv.detector_pixels(positions, up, joints, np.random.default_rng(0), None, far)
    m_px, _ = dv.detector_pixels(m_pos, m_up, joints, np.random.default_rng(0), None, far)
    # in the image: x mirrored about the centre, each left keypoint where its right one was
    swap = [
        dv.KEYPOINTS.index(k.replace("left", "@").replace("right", "left").replace("@", "right"))
        for k in dv.KEYPOINTS
    ]
    assert np.allclose(m_px[..., 0], 1280.0 - px[..., swap, 0], atol=1e-3)
    assert np.allclose(m_px[..., 1], px[..., swap, 1], atol=1e-3)


def test_views_of_mirrored_windows_render_the_mirror_images(prepared_data):
    from model.runtime.inference import Stylizer
    from model.training.train2d import Views

    views = Views(prepared_data, Stylizer.load(), dv.Noise.load(), dv.Cameras())
    rows = np.flatnonzero(~prepared_data.window_is_test)[:3]
    flip = np.array([True, False, True])
    got = views.render(rows, np.random.default_rng(0), noisy=False, mirror=flip)
    f = views.frames(rows)
    m_pos, m_up = dv.mirrored(views.p.positions[f], views.up[f], views.joints)
    args = (views.scale_reference, views.cams, views.hips_height)
    want = dv.detector_views(
        np.where(flip[:, None, None, None], m_pos, views.p.positions[f]),
        np.where(flip[:, None, None], m_up, views.up[f]),
        views.joints, np.random.default_rng(0), None, *args,
    )  # fmt: skip
    plain = views.render(rows, np.random.default_rng(0), noisy=False)
    assert np.allclose(got, want)
    assert np.allclose(got[1], plain[1]) and not np.allclose(got[0], plain[0])


def test_mirroring_needs_left_and_right_joints():
    with pytest.raises(ValueError, match="no _L / _R joint pairs"):
        dv.mirrored(np.zeros((2, 3, 3)), np.zeros((2, 3)), ("Hips", "Spine", "Head"))
