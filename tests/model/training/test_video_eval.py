"""`stylize evaluate --videos` and the detector-format figures, on real inputs."""

import numpy as np
import pytest

from model.training.video_eval import detector_format_report, held_out_clip_codes, video_report

pytestmark = [pytest.mark.torch, pytest.mark.video]


@pytest.fixture(scope="module")
def prepared(prepared_data):
    return prepared_data


def test_video_report_per_clip(tmp_path, stylizer, prepared, sample_tracks):
    videos = tmp_path / "videos"
    videos.mkdir()
    sample_tracks.save(videos / "sample.json")
    (videos / "broken.json").write_text('{"not": "keypoints"}')
    report = video_report(stylizer, prepared, videos, tmp_path / "out")
    clip = report["clips"]["sample.json"]
    first, stop = clip["frames_used"]
    assert 0 <= first < stop <= 90 and 0 < clip["confidence"] <= 1
    assert len(clip["nearest_styles"]) == 3
    assert clip["code_norm"] == pytest.approx(
        clip["norm_over_median_3d_whole_clip"] * report["median_norm_3d_whole_clip"], rel=1e-2
    )
    # against the held-out 3D clips of the style the clip reads as, not of every style
    ref = held_out_clip_codes(stylizer, prepared)
    nearest = list(prepared.styles).index(clip["nearest_styles"][0]["style"])
    own = np.linalg.norm(ref["whole"][ref["labels"] == nearest], axis=1)
    against_own = clip["norm_over_median_3d_of_nearest_style"]
    assert against_own["ratio"] == pytest.approx(clip["code_norm"] / np.median(own), rel=1e-2)
    assert against_own["held_out_3d_clips"] == len(own)
    assert report["median_norm_video_over_3d_of_nearest_style"] == against_own["ratio"]
    assert "distance_between" in clip["halves"]
    assert "error" in report["clips"]["broken.json"]
    assert (tmp_path / "out" / "video_codes_pca.png").stat().st_size > 10_000


def test_detector_format_figures(stylizer, prepared):
    report = detector_format_report(stylizer, prepared, per_style=8, pairs=0)
    assert 0.0 <= report["retrieval_2d_detector"]["accuracy"] <= 1.0
    # the mirror images of held-out windows read as their own style far above chance (1/16)
    assert report["retrieval_2d_detector_mirrored"]["accuracy"] > 3 / 16
    # The 2D codes of detector views land near their windows' own 3D codes, nearer than
    # 3D codes of random other windows are to each other (chance would be the other way).
    assert report["mean_distance_2d_to_3d_same_window"] < report["mean_distance_3d_to_other_window"]
    assert 0.5 < report["median_norm_2d"] / report["median_norm_3d"] < 2.0
    assert np.isfinite(report["median_norm_2d"])


def test_norm_against_a_style_without_held_out_clips_is_none():
    from model.training.video_eval import _norm_over_style

    norms, labels = np.full(3, 2.0), np.array([0, 0, 1])  # style a's clips have norm 2
    code = np.full(4, 4.0)  # norm 8
    assert _norm_over_style(code, "a", norms, labels, ["a", "b", "c"]) == {
        "ratio": 4.0,
        "held_out_3d_clips": 2,
    }
    assert _norm_over_style(code, "c", norms, labels, ["a", "b", "c"]) is None  # no clip of c
    assert _norm_over_style(code, "d", norms, labels, ["a", "b", "c"]) is None  # not in the data
