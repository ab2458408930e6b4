"""Main-person choice and re-location, on two-person videos built from the real sample."""

import cv2
import numpy as np
import pytest

from motion.paths import samples_dir
from pose2d import VideoError, track_video
from pose2d.people import (
    Box,
    HogPeopleDetector,
    NoPeopleDetector,
    main_person_order,
    nearest_order,
)

pytestmark = pytest.mark.video

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"
SIDE = 720  # the sample's frame size


class CountingHog(HogPeopleDetector):
    def __init__(self):
        super().__init__()
        self.calls = 0

    def detect(self, bgr):
        self.calls += 1
        return super().detect(bgr)


def two_person_video(path, width, main_x, copy_scale, copy_at, blank=(), count=None):
    """Each frame: a grey canvas with the full-size sample frame at main_x (the main person)
    and a smaller, horizontally flipped copy of it at copy_at; `blank` frames leave the
    main person out (an occlusion), `count` limits the frames written."""
    capture = cv2.VideoCapture(str(SAMPLE))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 23.976, (width, SIDE))
    index = 0
    while count is None or index < count:
        ok, frame = capture.read()
        if not ok:
            break
        canvas = np.full((SIDE, width, 3), 128, np.uint8)
        copy = cv2.resize(frame, None, fx=copy_scale, fy=copy_scale, interpolation=cv2.INTER_AREA)[
            :, ::-1
        ]
        x, y = copy_at
        canvas[y : y + copy.shape[0], x : x + copy.shape[1]] = copy
        if index not in blank:
            canvas[:, main_x : main_x + SIDE] = frame
        writer.write(canvas)
        index += 1
    writer.release()
    return path


def inside(tracks, x0, x1):
    """Every found keypoint lies within columns [x0, x1)."""
    x = tracks.keypoints[:, :, 0]
    x = x[np.isfinite(x)]
    return x.size > 0 and x.min() >= x0 and x.max() < x1


def test_main_person_is_largest_and_most_central():
    width, height = 1600, 720
    central = Box(650, 100, 300, 600)
    tall_at_edge = Box(0, 0, 350, 700)
    small_centre = Box(750, 400, 100, 200)
    order = main_person_order([small_centre, tall_at_edge, central], width, height)
    assert order == [central, tall_at_edge, small_centre]
    # Re-location ignores size: nearest to the last position first.
    assert (
        nearest_order([central, small_centre, tall_at_edge], np.array([100, 300]))[0]
        == tall_at_edge
    )


def test_follows_the_central_person_through_an_occlusion(tmp_path):
    # The copy is 0.85 size at the left edge; the main person is blanked for 8 frames.
    blank = range(40, 48)
    path = two_person_video(tmp_path / "two.mp4", 1600, 440, 0.85, (0, 108), blank)
    capture = cv2.VideoCapture(str(path))
    hog = HogPeopleDetector()
    # Both are detected at the start, the copy with the higher SVM weight: the choice is
    # the scoring's, not the detector's ...
    main, copy = sorted(hog.detect(capture.read()[1]), key=lambda box: -box.x)
    assert copy.score > main.score
    # ... and the copy is detected while he is hidden, so it is there to be (wrongly) taken.
    capture.set(cv2.CAP_PROP_POS_FRAMES, blank[0])
    assert len(hog.detect(capture.read()[1])) == 1
    detector = CountingHog()
    tracks = track_video(path, people=detector)
    assert len(tracks) == 90
    # On the main person in every frame, never on the copy (which ends at x = 612).
    assert inside(tracks, 440, 440 + SIDE)
    # While he is hidden nobody is taken instead (the gap is then interpolated).
    assert not tracks.person_found[list(blank)].any()
    # Frame 39 lies between keyframes 38 and 40 (the model on every 2nd frame of this 24
    # fps clip): keyframe 40 loses him, so frame 39 gets the model after all and is found.
    assert tracks.person_found.sum() == 90 - len(blank)
    # ... by the model itself (not frame 38's points held), within a few pixels of where
    # the model on every frame puts him (its regions come from other frames' points)
    raw, raw_every = (
        track_video(path, people=CountingHog(), smoothing="none", keyframe_every=k).keypoints
        for k in (None, 1)
    )
    assert not np.allclose(raw[39, :, :2], raw[38, :, :2], atol=0.5)
    np.testing.assert_allclose(raw[39, :, :2], raw_every[39, :, :2], atol=10.0)
    # while frame 37, between two keyframes that found him, is their mean
    np.testing.assert_allclose(raw[37], (raw[36] + raw[38]) / 2, atol=1e-3)
    assert tracks.interpolated[list(blank)].all()
    # The detector ran at the start and on re-location only, not per frame.
    assert 2 <= detector.calls <= 3


def test_detector_box_seeds_an_off_centre_person(tmp_path):
    # The main person at the right edge of a wide frame: the landmark model on the whole
    # letterboxed frame finds no one there, the HOG box's crop does.
    path = two_person_video(tmp_path / "edge.mp4", 1280, 560, 0.75, (0, 180), count=24)
    tracks = track_video(path)
    assert tracks.person_found.all()
    assert inside(tracks, 560, 1280)
    with pytest.raises(VideoError, match="no person"):
        track_video(path, people=NoPeopleDetector())
