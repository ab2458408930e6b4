"""Style codes from 2D and from 3D of the same clip land near each other.

The sample video has no 3D version, so "the same clip" is taken two honest ways:

1. A held-out Bandai clip: E_S^3D of its 3D motion against E_S^2D of its own
   weak-perspective projection, rendered as a video's keypoint tracks would be (pixels,
   y down, BlazePose keypoint names, 25 fps so pose2d resamples it, the hips and head built
   from hip and ear keypoints as a detector gives them) and run through the whole tracks
   path (pose2d.style_input, gap filling, pixel scale). Its 2D code must be nearer its own
   3D code than 3D codes of other clips are to each other.
2. The sample video: E_S^2D of BlazePose tracks from pose2d.track_video against E_S^2D of
   the OpenPose keypoints its authors computed for the same clip: two detectors, one clip.
"""

import json

import numpy as np
import pytest

from model import pipeline
from model.training.data import iter_archive
from motion import bvh
from motion.kinematics import facing_direction, forward_kinematics
from motion.paths import REPO_ROOT, bandai_subset_dir
from motion.resample import resample
from motion.rigs import joint_map

pytestmark = pytest.mark.video

# Held-out (model/training/split.json) walks of five styles.
CLIPS = (
    "dataset-1_walk_angry_002",
    "dataset-1_walk_old_001",
    "dataset-1_walk_proud_002",
    "dataset-1_walk_childish_002",
    "dataset-1_walk_giant_001",
)


@pytest.fixture(scope="module")
def clips():
    test = set(json.loads((REPO_ROOT / "model" / "training" / "split.json").read_text())["test"])
    assert set(CLIPS) <= test, "the clips must be held out from training"
    archive = bandai_subset_dir() / "dataset-1.tar.xz"
    found = {
        stem: bvh.loads(data)
        for stem, data, _ in iter_archive(archive)
        if data is not None and stem in CLIPS
    }
    return [found[name] for name in CLIPS]


def render_tracks(motion, yaw_deg: float, fps: float = 25.0, px_per_cm: float = 2.0):
    """pose2d Tracks of a weak-perspective camera `yaw_deg` off the clip's mean facing."""
    from pose2d.joints import BLAZEPOSE_33
    from pose2d.tracks import Tracks

    motion = resample(motion, fps)
    pos, _ = forward_kinematics(motion)
    j = joint_map(motion.skeleton)
    forward = facing_direction(
        pos, j["UpperLeg_L"], j["UpperLeg_R"], j["UpperArm_L"], j["UpperArm_R"]
    )
    mean = forward.mean(0)
    f = mean / np.linalg.norm(mean)
    left = np.cross([0.0, 1.0, 0.0], f)  # the character's left, seen on the image's right
    yaw = np.radians(yaw_deg)
    right_axis = np.cos(yaw) * left + np.sin(yaw) * f
    head, across = pos[:, j["Head"]], 8.0 * np.cross([0.0, 1.0, 0.0], forward)
    points = {
        "nose": head + 10 * forward,
        "left_ear": head + across,
        "right_ear": head - across,
        "left_eye": head + 8 * forward + 0.4 * across,
        "right_eye": head + 8 * forward - 0.4 * across,
    }
    for side, s in (("left", "L"), ("right", "R")):
        for name, joint in (
            ("shoulder", "UpperArm"),
            ("elbow", "LowerArm"),
            ("wrist", "Hand"),
            ("hip", "UpperLeg"),
            ("knee", "LowerLeg"),
            ("ankle", "Foot"),
            ("foot_index", "Toes"),
            ("heel", "Foot"),
        ):
            points[f"{side}_{name}"] = pos[:, j[f"{joint}_{s}"]]
    keypoints = np.full((motion.num_frames, len(BLAZEPOSE_33), 3), np.nan, np.float32)
    for k, name in enumerate(BLAZEPOSE_33):
        if name in points:
            p = points[name]
            keypoints[:, k, 0] = 640 + px_per_cm * (p @ right_axis)
            keypoints[:, k, 1] = 700 - px_per_cm * p[:, 1]
            keypoints[:, k, 2] = 0.9
        else:  # face and hand details the style joints do not use: not detected
            keypoints[:, k, 2] = 0.0
            keypoints[:, k, :2] = keypoints[:, 0, :2] if k else 0.0
    n = motion.num_frames
    return Tracks(
        fps=fps,
        width=1280,
        height=720,
        model="synthetic-projection",
        joints=BLAZEPOSE_33,
        keypoints=keypoints,
        person_found=np.ones(n, bool),
        interpolated=np.zeros(n, bool),
        times=np.arange(n) / fps,
    )


@pytest.mark.parametrize("yaw", [0.0, 40.0, -70.0])
def test_2d_and_3d_codes_of_the_same_clip_land_near_each_other(stylizer, clips, yaw):
    codes3d = np.stack([stylizer.style_code_from_motion(c) for c in clips])
    codes2d = np.stack(
        [pipeline.style_from_tracks(stylizer, render_tracks(c, yaw)).code for c in clips]
    )
    own = np.linalg.norm(codes2d - codes3d, axis=1)
    between = np.linalg.norm(codes3d[:, None] - codes3d[None], axis=-1)
    others = between[~np.eye(len(clips), dtype=bool)]
    assert own.mean() < np.median(others), (own, np.median(others))
    # Retrieval among these clips: most 2D codes are nearest their own clip's 3D code.
    cross = np.linalg.norm(codes2d[:, None] - codes3d[None], axis=-1)
    assert np.mean(cross.argmin(axis=1) == np.arange(len(clips))) >= 0.6, cross.round(2)


def test_the_sample_video_and_its_openpose_keypoints_give_near_codes(
    stylizer, sample_tracks, openpose_tracks
):
    a, b = (pipeline.style_from_tracks(stylizer, t).code for t in (sample_tracks, openpose_tracks))
    library = np.stack([stylizer.library_code(s) for s in stylizer.styles])
    spread = np.median(
        np.linalg.norm(library[:, None] - library[None], axis=-1)[~np.eye(len(library), dtype=bool)]
    )
    # Two detectors on one clip agree better than two different training styles' means do.
    assert np.linalg.norm(a - b) < spread, (np.linalg.norm(a - b), spread)


def test_the_code_is_read_after_the_opening_shot(stylizer, sample_tracks):
    from tests.conftest import SAMPLE_VIDEO

    cuts = pipeline.video_cuts(SAMPLE_VIDEO)
    style = pipeline.style_from_tracks(stylizer, sample_tracks, cuts)
    assert style.frame_range == (3, 90)  # frames 0-2 are the previous clip of the source
    assert 0.3 < style.confidence <= 1.0
    whole = pipeline.style_from_tracks(stylizer, sample_tracks)
    assert whole.frame_range == (0, 90)
    assert not np.allclose(whole.code, style.code)


def test_too_little_usable_motion_is_refused(stylizer, sample_tracks):
    from model.runtime.errors import ModelInputError

    with pytest.raises(ModelInputError, match="too little usable motion"):
        pipeline.style_from_tracks(stylizer, sample_tracks.select(slice(0, 10)))
    from dataclasses import replace

    unsure = sample_tracks.keypoints.copy()
    unsure[:, :, 2] = 0.1  # nobody confidently seen
    hidden = replace(sample_tracks, keypoints=unsure)
    with pytest.raises(ModelInputError, match="too little usable motion"):
        pipeline.style_from_tracks(stylizer, hidden)


def test_the_bundled_encoder_reads_tracks_as_a_detector_gives_them(stylizer, sample_tracks):
    # Trained on detector-format views (stylize train-2d): no re-rooting, no clipping.
    assert stylizer.description["style2d_format"] == "detector-v1"
    assert stylizer.detector_format
    xy = np.random.default_rng(0).normal(size=(40, 17, 2)).astype(np.float32)
    assert np.array_equal(stylizer.model_2d(xy), xy)
