"""Timelines from a style clip whose style changes (model/runtime/segments.py, pipeline).

The test clips: two held-out Bandai walks of different styles spliced end to end and seen
as a video's keypoint tracks would be (tests/model/test_inference_video.render_tracks), and
each walk alone.
"""

import numpy as np
import pytest

from model import pipeline
from model.runtime import segments
from model.training.data import iter_archive
from tests.conftest import BANDAI_1, data_path
from tests.model.test_inference_video import render_tracks

FIRST, SECOND = "dataset-1_walk_happy_001", "dataset-1_walk_old_001"  # both held out


def splice(a, b):
    """b after a, its path continuing from where a ends."""
    root = b.root_translation - b.root_translation[:1] + a.root_translation[-1:]
    return a.copy(
        rotations=np.concatenate([a.rotations, b.rotations]),
        root_translation=np.concatenate([a.root_translation, root]),
        translations=None,
    )


@pytest.fixture(scope="module")
def walks():
    archive = data_path(BANDAI_1)
    found = {
        stem: pipeline.read_motion(data)
        for stem, data, _ in iter_archive(archive)
        if data is not None and stem in (FIRST, SECOND)
    }
    return found[FIRST], found[SECOND]


def test_change_points_of_a_step_in_noisy_codes():
    rng = np.random.default_rng(0)
    codes = rng.normal(0, 0.5, (40, 144)) / np.sqrt(144)
    codes[25:, 0] += 6.0
    assert segments.change_points(codes, 6) == [25]
    assert segments.change_points(codes[:25], 6) == []
    assert segments.change_points(codes, 6, threshold=7.0) == []  # the step is 6 apart
    frames = segments.stretches(400, np.arange(40) * 8 + 24, [25])
    assert frames == [(0, 220), (220, 400)]


def test_a_spliced_clip_gives_its_two_stretches(stylizer, walks):
    first, second = walks
    stretches = pipeline.style_segments_from_tracks(
        stylizer, render_tracks(splice(first, second), 20.0)
    )
    assert len(stretches) >= 2
    starts = [s.start for s in stretches[1:]]
    assert min(abs(t - first.duration) for t in starts) < 0.5  # the splice, within 0.5 s
    assert stretches[0].start == 0 and stretches[-1].end == pytest.approx(
        first.duration + second.duration, abs=0.1
    )
    for a, b in zip(stretches[:-1], stretches[1:], strict=True):
        assert a.end == b.start
    # each stretch has its own code, as far apart as the threshold at least
    gap = np.linalg.norm(stretches[0].style.code - stretches[-1].style.code)
    assert gap > segments.THRESHOLD


@pytest.mark.parametrize("which", [0, 1])
def test_a_steady_clip_is_one_stretch(stylizer, walks, which):
    tracks = render_tracks(walks[which], 20.0)
    (only,) = pipeline.style_segments_from_tracks(stylizer, tracks)
    whole = pipeline.style_from_tracks(stylizer, tracks)
    assert only.start == 0
    np.testing.assert_allclose(only.style.code, whole.code, atol=1e-5)


def test_a_timeline_follows_the_stretches_in_proportion():
    style = [pipeline.Style(np.full(144, v, np.float32), None) for v in range(3)]
    stretches = [
        pipeline.StyleStretch(0.0, 4.0, style[0]),
        pipeline.StyleStretch(4.0, 4.5, style[1]),  # too short on the content: left out
        pipeline.StyleStretch(4.5, 8.0, style[2]),
    ]
    timeline = pipeline.timeline_from_stretches(stretches, 4.0, 32 / 30)
    assert [
        (t.start, t.style is s) for t, s in zip(timeline, (style[0], style[2]), strict=True)
    ] == [
        (0.0, True),
        (2.25, True),
    ]
    assert all(t.blend == 0.5 for t in timeline)
    # a short content: the blend shrinks to the segments it joins
    short = pipeline.timeline_from_stretches(stretches[::2], 1.0, 0.3)
    assert [t.start for t in short] == [0.0, 0.562]  # seconds, to the millisecond
    assert short[1].blend == pytest.approx(0.438)
