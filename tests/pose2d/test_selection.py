"""Frame selection: shot cuts, a jump to another person, frames without the person."""

import numpy as np
import pytest

from pose2d import FrameDifferences, Tracks, select_frames, shot_cuts, track_video
from pose2d.joints import BLAZEPOSE_33
from pose2d.selection import cuts_from_differences
from tests.conftest import SAMPLE_VIDEO, data_path


def _tracks(n=60, jump_at=None, lost=()):
    """A person walking in place: shoulders above hips, small sway; optional jump/loss."""
    t = np.arange(n)
    kp = np.zeros((n, len(BLAZEPOSE_33), 3), np.float32)
    for i, name in enumerate(BLAZEPOSE_33):
        side = -1 if name.startswith("left") else 1
        height = 100 if ("shoulder" in name or "elbow" in name or "ear" in name) else 200
        kp[:, i, 0] = 300 + side * 20 + 3 * np.sin(t / 5)
        kp[:, i, 1] = height + ("knee" in name) * 60 + ("ankle" in name) * 120
        kp[:, i, 2] = 0.9
    if jump_at is not None:
        kp[jump_at:, :, 0] += 200  # another person, elsewhere in the frame
    found = np.ones(n, bool)
    for i in lost:
        kp[i] = np.nan
        found[i] = False
    return Tracks(30.0, 640, 480, "test", BLAZEPOSE_33, kp, found, np.zeros(n, bool), t / 30.0)


def test_everything_is_used_when_nothing_is_wrong():
    s = select_frames(_tracks())
    assert (s.first, s.stop) == (0, 60) and s.left_out == {}


def test_the_longest_run_between_a_cut_a_jump_and_lost_frames():
    s = select_frames(_tracks(jump_at=45), cuts=[5])
    assert (s.first, s.stop) == (5, 45)
    assert s.left_out == {"other shot or person": 20}
    s = select_frames(_tracks(lost=range(10, 14)))
    assert (s.first, s.stop) == (14, 60) and s.left_out["no person"] == 4


def test_low_confidence_frames_are_left_out():
    tracks = _tracks()
    tracks.keypoints[30:, :, 2] = 0.2  # occluded / unsure from frame 30 on
    s = select_frames(tracks)
    assert (s.first, s.stop) == (0, 30) and s.left_out["low confidence"] == 30


def test_cuts_from_frame_differences():
    diffs = np.array([0.0, 2.0, 2.5, 30.0, 2.2, 1.9, 2.4])
    assert cuts_from_differences(diffs) == [3]
    assert cuts_from_differences(np.array([0.0, 2.0, 3.0, 2.5])) == []


@pytest.mark.video
def test_the_sample_clip_opens_with_another_shot():
    # The sample was cut from a compilation: its first 3 frames are the previous clip's.
    assert shot_cuts(data_path(SAMPLE_VIDEO)) == [3]


@pytest.mark.video
def test_the_tracker_s_own_decode_gives_the_same_cuts():
    # The service reads the cuts from the frames pose2d decodes anyway: no second decode.
    differences = FrameDifferences()
    tracks = track_video(data_path(SAMPLE_VIDEO), each_frame=differences.add)
    assert len(differences.diffs) == len(tracks) == 90
    assert differences.cuts() == shot_cuts(data_path(SAMPLE_VIDEO)) == [3]
