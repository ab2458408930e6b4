"""The robust, confidence-weighted style code of a clip's windows."""

import numpy as np
import pytest

from model.runtime import aggregate as agg


def test_windows_cover_the_clip():
    assert agg.window_starts(20, 32, 8) == [0]
    assert agg.window_starts(32, 32, 8) == [0]
    starts = agg.window_starts(70, 32, 8)
    assert starts[0] == 0 and starts[-1] == 70 - 32 and np.all(np.diff(starts) <= 8)


def test_an_outlier_window_barely_moves_the_code():
    rng = np.random.default_rng(0)
    codes = rng.normal(0, 0.3, (12, 144)) + 5.0
    codes[3] = -20.0  # a misdetection
    result = agg.aggregate(codes, np.full(12, 0.9))
    inliers = np.delete(codes, 3, axis=0).mean(0)
    assert np.linalg.norm(result.code - inliers) < 0.1 * np.linalg.norm(codes.mean(0) - inliers)
    assert result.weights[3] < 0.01 and result.weights.sum() == pytest.approx(1.0)
    clean = agg.aggregate(np.delete(codes, 3, axis=0), np.full(11, 0.9))
    assert clean.confidence > result.confidence  # the outlier shows in the confidence
    assert clean.confidence == pytest.approx(0.9, abs=0.05)


def test_confidence_weights_and_unusable_windows():
    codes = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 10.0]])
    result = agg.aggregate(codes, np.array([0.9, 0.9, 0.1]))  # the last is unusable
    assert result.windows == 2 and result.weights[2] == 0.0
    assert np.allclose(result.code, [0.5, 0.0], atol=1e-6)
    assert agg.aggregate(codes, np.array([0.1, 0.2, 0.0])) is None
