"""End to end: the bundled BlazePose ONNX model on the real sample video."""

import struct

import cv2
import numpy as np
import pytest

from motion.paths import samples_dir
from pose2d import STYLE_JOINTS, Tracks, style_input, track_video
from pose2d.blazepose import DEFAULT_VARIANT, int8_is_exact
from pose2d.compare import agreement
from pose2d.joints import COCO_17
from service.cli import main

pytestmark = pytest.mark.video

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"


@pytest.fixture(scope="module")
def tracks(sample_tracks) -> Tracks:
    return sample_tracks


@pytest.fixture(scope="module")
def openpose(openpose_tracks) -> Tracks:
    return openpose_tracks


def torso_length(tracks: Tracks) -> float:
    shoulders = (tracks.joint("left_shoulder")[:, :2] + tracks.joint("right_shoulder")[:, :2]) / 2
    hips = (tracks.joint("left_hip")[:, :2] + tracks.joint("right_hip")[:, :2]) / 2
    return float(np.median(np.linalg.norm(shoulders - hips, axis=1)))


def test_person_found_in_every_frame(tracks):
    # He is on screen in all 90 frames of the clip.
    assert len(tracks) == 90
    assert tracks.person_found.all()
    assert (tracks.width, tracks.height) == (720, 720)
    assert tracks.fps == pytest.approx(23.976, abs=1e-3)
    assert np.all(np.diff(tracks.times) > 0)


def test_keypoints_inside_the_frame_and_on_the_person(tracks):
    confident = tracks.keypoints[:, :, 2] > 0.5
    x, y = tracks.keypoints[:, :, 0][confident], tracks.keypoints[:, :, 1][confident]
    assert confident.mean() > 0.8
    assert x.min() >= 0 and x.max() < 720 and y.min() >= 0 and y.max() < 720
    # Head above hips above ankles (he stands upright).
    nose, hip, ankle = (tracks.joint(n)[:, 1] for n in ("nose", "left_hip", "left_ankle"))
    assert np.all(nose < hip) and np.all(hip < ankle)


def test_track_is_temporally_smooth(tracks):
    torso = torso_length(tracks)
    step = np.linalg.norm(np.diff(tracks.keypoints[:, :, :2], axis=0), axis=2)
    core = [
        tracks.joints.index(n) for n in ("left_hip", "right_hip", "left_shoulder", "right_shoulder")
    ]
    assert step[:, core].max() < 0.15 * torso
    assert np.median(step) < 0.05 * torso


@pytest.fixture(scope="module")
def full_precision() -> Tracks:
    return track_video(SAMPLE, variant="full")


@pytest.mark.parametrize("variant, min_pck", [("full_int8", 0.95), ("full", 0.95), ("lite", 0.90)])
def test_agrees_with_openpose(variant, min_pck, openpose, tracks, full_precision):
    assert tracks.model == f"blazepose_{DEFAULT_VARIANT}"  # the default on this CPU
    ours = {"full": full_precision, DEFAULT_VARIANT: tracks}.get(variant)  # reuse, not rerun
    result = agreement(ours or track_video(SAMPLE, variant=variant), openpose)
    assert result.pck >= min_pck
    assert abs(result.offset) <= 6  # the reference is "offset by a few frames"
    assert result.mean_error < 0.15 * result.median_torso


def test_the_8_bit_default_keeps_full_precision_accuracy(openpose, tracks, full_precision):
    # The 8-bit model is the default only where the CPU computes it exactly (VNNI), and
    # there only as long as it stays within 0.01 PCK@0.2 of FP32 (and sees nobody in the
    # empty rooms of tests/pose2d/test_errors.py). Elsewhere FP32 is the default, and the
    # 8-bit model is measured as it runs there (test_agrees_with_openpose).
    assert full_precision.model == "blazepose_full"
    int8 = tracks if tracks.model == "blazepose_full_int8" else None
    assert (int8 is not None) == int8_is_exact()
    if int8 is None:
        return  # FP32 is the default on this CPU: the claim above does not arise
    default, full = agreement(int8, openpose), agreement(full_precision, openpose)
    assert default.pck >= full.pck - 0.01
    assert default.mean_error < 1.5 * full.mean_error


def test_keyframes_keep_the_accuracy_of_every_frame(openpose, tracks):
    # By default the model runs on every 2nd frame of this 23.976 fps clip while tracking
    # holds; the frames between are interpolated, and agree with OpenPose about as well.
    every = track_video(SAMPLE, keyframe_every=1)
    keyframes, all_frames = agreement(tracks, openpose), agreement(every, openpose)
    assert keyframes.pck >= all_frames.pck - 0.01
    assert keyframes.mean_error < 1.1 * all_frames.mean_error
    assert every.person_found.all() and not np.array_equal(every.keypoints, tracks.keypoints)
    # before smoothing: each frame between two keyframes is their mean, the last one held
    raw = track_video(SAMPLE, smoothing="none").keypoints
    middle = (raw[:-2:2] + raw[2::2]) / 2
    np.testing.assert_allclose(raw[1:-1:2], middle, atol=1e-3)
    assert len(raw) == 90 and np.array_equal(raw[89], raw[88])
    for bad in (0, 6):
        with pytest.raises(ValueError, match="keyframe_every"):
            track_video(SAMPLE, keyframe_every=bad)


def test_json_round_trip_has_coco_names(tracks):
    data = tracks.to_dict()
    assert set(COCO_17) <= set(data["joints"])
    assert len(data["frames"]) == len(data["person_found"]) == 90
    assert len(data["frames"][0]) == len(data["joints"]) and len(data["frames"][0][0]) == 3
    again = Tracks.from_json(tracks.to_json())
    np.testing.assert_allclose(again.keypoints, tracks.keypoints, atol=1e-3)
    assert again.joints == tracks.joints and again.fps == tracks.fps


def test_style_input_is_30_fps(tracks):
    positions, confidence = style_input(tracks)
    expected = int(np.floor((tracks.times[-1] - tracks.times[0]) * 30)) + 1
    assert positions.shape == (expected, len(STYLE_JOINTS), 2)
    assert confidence.shape == (expected, len(STYLE_JOINTS))
    assert (confidence > 0).all()
    neck = positions[:, STYLE_JOINTS.index("Neck")]
    hips = positions[:, STYLE_JOINTS.index("Hips")]
    assert np.all(neck[:, 1] < hips[:, 1])


def rotated_copy(tmp_path):
    """The sample with its video track's display matrix set to a 90 degree rotation."""
    data = bytearray(SAMPLE.read_bytes())
    box = data.find(b"tkhd")  # the first track is the video track
    matrix = box + 8 + (32 if data[box + 4] == 1 else 20) + 16
    data[matrix : matrix + 36] = struct.pack(">9i", 0, 1 << 16, 0, -(1 << 16), 0, 0, 0, 0, 1 << 30)
    path = tmp_path / "rotated.mp4"
    path.write_bytes(data)
    return path


def test_rotation_metadata_is_honoured(tmp_path, tracks):
    rotated = track_video(rotated_copy(tmp_path))
    assert rotated.person_found.all()
    # A 90 degree clockwise turn takes (x, y) to (H - 1 - y, x).
    expected = np.stack([719 - tracks.keypoints[:, :, 1], tracks.keypoints[:, :, 0]], axis=2)
    error = np.linalg.norm(rotated.keypoints[:, :, :2] - expected, axis=2)
    assert np.median(error) < 0.05 * torso_length(tracks)


def test_cli_writes_tracks_and_preview(tmp_path):
    out, preview = tmp_path / "tracks.json", tmp_path / "preview.mp4"
    assert main(["pose2d", str(SAMPLE), "-o", str(out), "--preview", str(preview)]) == 0
    written = Tracks.load(out)
    assert len(written) == 90 and written.person_found.all()
    capture = cv2.VideoCapture(str(preview))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 90
    ok, frame = capture.read()
    assert ok and frame.shape == (720, 720, 3)
    original = cv2.VideoCapture(str(SAMPLE)).read()[1]
    # The skeleton changed pixels on the person, not the whole picture.
    changed = np.abs(frame.astype(int) - original.astype(int)).max(axis=2) > 60
    assert 0.002 < changed.mean() < 0.1


@pytest.mark.parametrize(
    "suffix, codec", [("avi", "MJPG"), ("mov", "mp4v"), ("mkv", "MJPG"), ("webm", "VP80")]
)
def test_other_containers(tmp_path, tracks, suffix, codec):
    capture = cv2.VideoCapture(str(SAMPLE))
    path = tmp_path / f"clip.{suffix}"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), 25.0, (720, 720))
    for _ in range(20):
        writer.write(capture.read()[1])
    writer.release()
    copy = track_video(path)
    assert len(copy) == 20 and copy.person_found.all()
    assert copy.fps == pytest.approx(25.0)
    error = np.linalg.norm(copy.keypoints[:, :, :2] - tracks.keypoints[:20, :, :2], axis=2)
    # Re-encoding and a shorter smoothing window move points a little, not off the person.
    assert np.median(error) < 0.05 * torso_length(tracks)
