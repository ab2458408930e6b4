"""Tracks, filters, resampling, the style-joint table, ROI maths and keypoint importers."""

import json
import zipfile

import numpy as np
import pytest

from motion.paths import samples_dir
from pose2d import STYLE_JOINTS, Tracks, read_coco, read_keypoints, read_openpose, style_input
from pose2d.filters import GAP_CONFIDENCE, fill_gaps, gaussian_smooth, one_euro_smooth
from pose2d.joints import BLAZEPOSE_33, COCO_17, OPENPOSE_BODY_25, STYLE_JOINT_SOURCES, recipe_for
from pose2d.roi import Roi, map_points

OPENPOSE = samples_dir() / "openpose" / "27"


def make_tracks(keypoints, fps=24.0, joints=None):
    keypoints = np.asarray(keypoints, np.float32)
    count = len(keypoints)
    found = np.isfinite(keypoints[:, :, 2]).all(axis=1)
    return Tracks(
        fps=fps,
        width=100,
        height=100,
        model="test",
        joints=joints or tuple(f"j{i}" for i in range(keypoints.shape[1])),
        keypoints=keypoints,
        person_found=found,
        interpolated=np.zeros(count, bool),
        times=np.arange(count) / fps,
    )


def moving_point(count, fps=24.0):
    t = np.arange(count) / fps
    return np.stack([10 + 30 * t, 50 - 12 * t, np.full(count, 0.9)], axis=1)[:, None, :]


def test_fill_gaps_interpolates_short_gaps_only():
    keypoints = moving_point(20)
    keypoints[5:8] = np.nan  # short gap
    keypoints[12:19] = np.nan  # long gap
    filled, flagged = fill_gaps(keypoints, max_gap=3)
    np.testing.assert_allclose(filled[5:8, :, :2], moving_point(20)[5:8, :, :2], atol=1e-4)
    assert np.all(filled[5:8, :, 2] <= GAP_CONFIDENCE)
    assert flagged[5:8].all() and flagged.sum() == 3
    assert np.isnan(filled[12:19]).all()


def test_gaps_at_the_ends_stay_missing():
    keypoints = moving_point(10)
    keypoints[:2] = np.nan
    filled, flagged = fill_gaps(keypoints, max_gap=5)
    assert np.isnan(filled[:2]).all() and not flagged.any()


def test_gaussian_keeps_lines_and_segments_apart():
    keypoints = moving_point(40)
    keypoints[30] = np.nan
    smoothed = gaussian_smooth(keypoints, sigma=2.0)
    # A straight line stays put away from segment ends (the kernel reaches 8 frames).
    np.testing.assert_allclose(smoothed[9:21], keypoints[9:21], atol=1e-3)
    assert np.isnan(smoothed[30]).all()
    # Each side of the gap is filtered on its own: the end just before it is not pulled on.
    assert smoothed[29, 0, 0] < keypoints[29, 0, 0]


@pytest.mark.parametrize("smooth", [lambda k, t: gaussian_smooth(k, 2.0), one_euro_smooth])
def test_filters_reduce_jitter(smooth):
    rng = np.random.default_rng(1)
    keypoints = np.zeros((200, 1, 3))
    keypoints[:, 0, :2] = 50 + rng.normal(0, 2.0, (200, 2))
    keypoints[:, 0, 2] = 1.0
    smoothed = smooth(keypoints, np.arange(200) / 30)
    assert smoothed[20:, 0, :2].std() < 0.6 * keypoints[20:, 0, :2].std()


def test_resampling_to_30_fps_follows_linear_motion():
    tracks = make_tracks(moving_point(48, fps=24.0))
    resampled = tracks.resampled(30.0)
    assert len(resampled) == 59  # 47/24 s at 1/30 s steps
    np.testing.assert_allclose(np.diff(resampled.times), 1 / 30)
    x = resampled.keypoints[:, 0, 0]
    np.testing.assert_allclose(x, 10 + 30 * resampled.times, atol=1e-3)


def test_resampling_next_to_a_missing_frame_is_missing():
    keypoints = moving_point(24)
    keypoints[10] = np.nan
    resampled = make_tracks(keypoints).resampled(30.0)
    missing_times = resampled.times[~resampled.has_data]
    assert len(missing_times) > 0
    assert np.all(np.abs(missing_times - 10 / 24) < 1 / 24)


def test_longest_segment():
    keypoints = moving_point(20)
    keypoints[[3, 12]] = np.nan
    segment = make_tracks(keypoints).longest_segment()
    assert len(segment) == 8 and segment.times[0] == pytest.approx(4 / 24)


def test_json_keeps_missing_frames_and_joints():
    keypoints = np.repeat(moving_point(5), 2, axis=1)
    keypoints[1] = np.nan
    keypoints[2, 1, :2] = np.nan
    keypoints[2, 1, 2] = 0.0
    tracks = make_tracks(keypoints)
    data = json.loads(tracks.to_json())
    assert data["frames"][1] is None and data["frames"][2][1] == [0.0, 0.0, 0.0]
    again = Tracks.from_json(tracks.to_json())
    assert np.isnan(again.keypoints[1]).all()
    assert np.isnan(again.keypoints[2, 1, :2]).all() and again.keypoints[2, 1, 2] == 0
    np.testing.assert_allclose(again.keypoints[0], keypoints[0], atol=1e-3)


def test_from_json_rejects_other_documents():
    from pose2d import VideoError

    with pytest.raises(VideoError):
        Tracks.from_json("[1, 2]")
    with pytest.raises(VideoError):
        Tracks.from_json('{"fps": 30}')


def test_every_style_joint_maps_from_each_source():
    for names in (BLAZEPOSE_33, OPENPOSE_BODY_25, COCO_17):
        for joint in STYLE_JOINTS:
            if joint.startswith("Toes") and names is COCO_17:
                continue  # COCO has no toes
            recipe_for(joint, names)
    assert set(STYLE_JOINT_SOURCES) == set(STYLE_JOINTS)
    assert recipe_for("Neck", BLAZEPOSE_33) == (
        BLAZEPOSE_33.index("left_shoulder"),
        BLAZEPOSE_33.index("right_shoulder"),
    )
    assert recipe_for("Neck", OPENPOSE_BODY_25) == (OPENPOSE_BODY_25.index("neck"),)


def test_style_input_from_openpose_masks_missing_joints():
    tracks = read_openpose(OPENPOSE, fps=23.976)
    positions, confidence = style_input(tracks)
    assert positions.shape[1:] == (len(STYLE_JOINTS), 2) and len(positions) == 112
    assert np.isfinite(positions).all()
    assert np.all(positions[confidence == 0] == 0)
    hand = tracks.joint("left_wrist")
    assert (hand[:, 2] == 0).any() == (confidence[:, STYLE_JOINTS.index("Hand_L")] == 0).any()


def test_roi_maps_crop_centre_and_up_direction():
    roi = Roi.from_anchors(np.array([100.0, 200.0]), np.array([160.0, 200.0]))  # head to the right
    assert roi.side == pytest.approx(2 * 60 * 1.25)
    affine = roi.crop_to_source(256)
    centre, up = map_points(np.array([[128.0, 128.0], [128.0, 0.0]]), affine)
    np.testing.assert_allclose(centre, [100, 200], atol=1e-9)
    np.testing.assert_allclose(up - centre, [roi.side / 2, 0], atol=1e-9)


def test_openpose_folder_and_zip_agree(tmp_path):
    folder = read_openpose(OPENPOSE)
    archive = tmp_path / "op.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in sorted(OPENPOSE.glob("*.json")):
            zf.write(path, f"27/{path.name}")
    zipped = read_keypoints(archive)
    assert folder.joints == OPENPOSE_BODY_25 and len(folder) == 90
    np.testing.assert_array_equal(np.isnan(folder.keypoints), np.isnan(zipped.keypoints))
    np.testing.assert_allclose(np.nan_to_num(folder.keypoints), np.nan_to_num(zipped.keypoints))
    first = json.loads((OPENPOSE / "000.json").read_text())["people"][0]["pose_keypoints_2d"]
    assert folder.joint("nose")[0, 0] == pytest.approx(first[0])


def coco_person(dx, scale=1.0):
    points = [[(50 + 10 * i) * scale + dx, (20 + 15 * i) * scale, 2] for i in range(17)]
    return [v for p in points for v in p]


def test_coco_results_follow_one_person(tmp_path):
    # Two people; the large one is followed even when listed second.
    results = []
    for frame in range(4):
        results.append({"image_id": frame, "category_id": 1, "keypoints": coco_person(400, 0.5)})
        results.append({"image_id": frame, "category_id": 1, "keypoints": coco_person(frame)})
    path = tmp_path / "coco.json"
    path.write_text(json.dumps(results))
    tracks = read_coco(path, fps=25)
    assert tracks.joints == COCO_17 and len(tracks) == 4
    np.testing.assert_allclose(tracks.joint("nose")[:, 0], [50, 51, 52, 53])
    assert np.all(tracks.joint("nose")[:, 2] == 1.0)


def test_coco_dataset_document(tmp_path):
    document = {
        "images": [{"id": 7, "width": 640, "height": 480}, {"id": 8, "width": 640, "height": 480}],
        "annotations": [{"image_id": 8, "keypoints": coco_person(0)}],
    }
    path = tmp_path / "coco.json"
    path.write_text(json.dumps(document))
    tracks = read_keypoints(path)
    assert (tracks.width, tracks.height) == (640, 480)
    assert tracks.person_found.tolist() == [False, True]
