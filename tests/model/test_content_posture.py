"""The content residual's slow part, the take's own posture (model/runtime/transfer.py):
split from what moves, weighted on its own, and what that does to a real transfer."""

import numpy as np
import pytest

from model.runtime.transfer import posture_part, with_residual
from motion import bvh, metrics
from motion import rotations as R
from motion.errors import InputError
from motion.paths import samples_dir

T, J = 240, 3


def _sway(amplitude_deg: float, period: float) -> np.ndarray:
    """(T, J, 4) rotations about X swinging by +-amplitude around the identity."""
    angle = np.radians(amplitude_deg) * np.sin(2 * np.pi * np.arange(T) / period)
    axis = np.broadcast_to([1.0, 0.0, 0.0], (T, J, 3))
    return R.from_axis_angle(axis, np.repeat(angle[:, None], J, axis=1))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(R.angle_between(a, b))


@pytest.fixture(scope="module")
def offset() -> np.ndarray:
    """A constant lean of 20 degrees about X at every joint and frame."""
    return R.from_axis_angle(
        np.broadcast_to([1.0, 0.0, 0.0], (T, J, 3)), np.full((T, J), np.radians(20.0))
    )


def test_equal_weights_turn_by_the_whole_error_as_before(offset):
    rng = np.random.default_rng(0)
    q = R.normalize(rng.normal(size=(T, J, 4)))
    content = R.multiply(offset, _sway(30.0, 12.0))
    recon = R.identity((T, J))
    whole = R.normalize(R.multiply(q, R.slerp(recon, content, np.float64(0.5))))
    np.testing.assert_allclose(with_residual(q, recon, content, 0.5, 0.5, 30.0), whole)
    np.testing.assert_allclose(with_residual(q, recon, content, 0.5), whole)
    # both parts in full: the content itself, whatever q was
    kept = with_residual(R.identity((T, J)), recon, content, 1.0, 1.0, 30.0)
    assert _angle_deg(kept, content).max() < 1e-6


def test_posture_part_is_the_constant_offset_not_the_sway(offset):
    error = R.multiply(offset, _sway(30.0, 12.0))
    # -q is the same rotation: the signs are made continuous before averaging
    error[::7] *= -1
    slow = posture_part(error, 30.0)
    assert _angle_deg(slow, offset).max() < 1.5  # the 30-degree sway averages out
    q = R.identity((T, J))
    only_posture = with_residual(q, q, error, 0.0, 1.0, 30.0)
    assert _angle_deg(only_posture, offset).max() < 1.5
    only_motion = with_residual(q, q, error, 1.0, 0.0, 30.0)
    assert _angle_deg(only_motion, _sway(30.0, 12.0)).max() < 1.5


@pytest.fixture(scope="module")
def neutral():
    return bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")


def test_posture_keeps_the_takes_lean_and_the_styles_change(stylizer, neutral):
    """The Xia walk leans 28 degrees, which F (posture is style) gives back as a few: with the
    posture weight the output keeps that lean through a new style, and the style still
    moves the lean by what it moves the network's own output."""
    kw = dict(foot_fix=False, velocity_warp=False, residual=0.0)
    lean = lambda m: metrics.figures(m).lean_deg  # noqa: E731
    sad = stylizer.library_code("sad")
    alone_own, _ = stylizer.transfer(neutral, sad, strength=0.0, posture=0.0, **kw)  # own code
    alone_sad, _ = stylizer.transfer(neutral, sad, posture=0.0, **kw)
    kept_sad, info = stylizer.transfer(neutral, sad, posture=1.0, **kw)
    assert info["content_posture"] == 1.0 and info["content_residual"] == 0.0
    lost = lean(neutral) - lean(alone_own)
    assert lost > 15.0  # what the network alone loses of the take's posture
    # kept: the take's lean plus the style's change of it, within a few degrees
    expected = lean(neutral) + lean(alone_sad) - lean(alone_own)
    assert lean(kept_sad) == pytest.approx(expected, abs=4.0)
    # and the motion stays F's: the sway about the posture is not the content's
    assert metrics.mpjpe(kept_sad, neutral) > 0.02


def test_posture_follows_the_residual_unless_given(stylizer, neutral):
    """posture=None (Stylizer.transfer's default) is the residual's weight: residual 0 alone
    is still the decoder alone, and the options' default (0.5) is the single turn of before."""
    from model.options import TransferOptions

    code = stylizer.library_code("sad")
    kw = dict(foot_fix=False, velocity_warp=False)
    for residual in (0.0, 0.5):
        implied, info = stylizer.transfer(neutral, code, residual=residual, **kw)
        given, _ = stylizer.transfer(neutral, code, residual=residual, posture=residual, **kw)
        np.testing.assert_array_equal(implied.rotations, given.rotations)
        assert info["content_posture"] == info["content_residual"] == residual
    assert TransferOptions().keep_posture == 0.5


def test_strength_zero_gives_the_content_back_at_any_posture_weight(stylizer, neutral):
    from model.runtime.transfer import posture_share

    assert posture_share(0.0, 0.0, 0.5) == 1.0 and posture_share(1.0, 0.0, 0.5) == 0.0
    assert posture_share(0.5, 0.5, 0.5) == 0.75 and posture_share(1.0, 1.0, 0.0) == 1.0
    assert posture_share(0.0, 0.0, 0.0) == 0.0  # both off: the paper's decoder alone
    code = stylizer.library_code("sad")
    for keep in (0.0, 1.0):
        out, info = stylizer.transfer(
            neutral, code, strength=0.0, posture=keep, foot_fix=False, velocity_warp=False
        )
        assert info["content_posture"] == 1.0
        assert metrics.mpjpe(neutral, out) < 0.01


def test_bad_posture_weights_are_refused(stylizer, neutral):
    code = stylizer.library_code("sad")
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(InputError, match="posture"):
            stylizer.transfer(neutral, code, posture=bad)
