"""Torch-free inference with the bundled model: transfer in the content's own rig, strength,
switches, the velocity warp, the style library, and bad inputs."""

import numpy as np
import pytest

from model import pipeline
from model.runtime.inference import ModelInputError, UnknownStyleError
from motion import bvh
from motion.errors import InputError
from motion.paths import samples_dir

XIA = sorted((samples_dir() / "bvh").glob("xia_*.bvh"))


@pytest.fixture(scope="module")
def neutral():
    return bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")


@pytest.mark.parametrize("path", XIA, ids=lambda p: p.stem)
def test_transfer_sample_bvh_in_its_own_rig(stylizer, path):
    content = bvh.load(path)
    style = stylizer.styles[0]
    out, info = stylizer.transfer(
        content,
        stylizer.library_code(style),
        style_velocity=stylizer.library_velocity(style),
        velocity_warp=True,
    )
    again = bvh.loads(bvh.dumps(out))  # the output is a BVH file that parses
    assert again.skeleton.names == content.skeleton.names
    assert again.skeleton.channels == content.skeleton.channels
    assert again.frame_time == pytest.approx(content.frame_time, rel=1e-6)
    assert np.isfinite(again.rotations).all() and np.isfinite(again.root_translation).all()
    # Warped by V_sty / V_con: the frame count follows the factor.
    expected = content.num_frames / info["warp_factor"]
    assert abs(out.num_frames - expected) <= 0.02 * expected + 8
    assert set(info["timings_ms"]) >= {
        "to_canonical",
        "encode",
        "decode",
        "foot_fix",
        "velocity_warp",
        "to_content_rig",
        "total",
    }


def test_without_warp_the_root_path_and_length_are_the_contents(stylizer, neutral):
    out, info = stylizer.transfer(
        neutral, stylizer.library_code(stylizer.styles[-1]), velocity_warp=False, foot_fix=False
    )
    assert info["warp_factor"] == 1.0 and info["foot_fix"] == "off"
    assert out.num_frames == neutral.num_frames
    size = np.ptp(neutral.root_translation, axis=0).max() + 1.0
    # The root path is the content's, through canonical and back (retargeting round trip).
    err = np.abs(out.root_translation - neutral.root_translation).max()
    assert err < 0.05 * size, err


def test_strength_zero_keeps_the_contents_own_code(stylizer, neutral):
    a, b = (stylizer.library_code(s) for s in stylizer.styles[:2])
    kw = dict(foot_fix=False, velocity_warp=False)
    out_a, _ = stylizer.transfer(neutral, a, strength=0.0, **kw)
    out_b, _ = stylizer.transfer(neutral, b, strength=0.0, **kw)
    np.testing.assert_allclose(out_a.rotations, out_b.rotations, atol=1e-6)
    full_a, _ = stylizer.transfer(neutral, a, strength=1.0, **kw)
    full_b, _ = stylizer.transfer(neutral, b, strength=1.0, **kw)
    assert np.abs(full_a.rotations - full_b.rotations).max() > 1e-3


def test_strength_zero_gives_the_content_back_through_the_residual(stylizer, neutral):
    """With the content residual (the default) strength 0 returns the content's own motion
    (same posture, no added jitter); the decoder alone (residual 0) does not: it loses the
    Xia clip's lean (model/README.md, "Motion quality")."""
    from motion import metrics

    code = stylizer.library_code("sad")
    kw = dict(foot_fix=False, velocity_warp=False, strength=0.0)
    kept, info = stylizer.transfer(neutral, code, **kw)
    alone, _ = stylizer.transfer(neutral, code, residual=0.0, **kw)
    assert info["content_residual"] == 1.0
    assert metrics.mpjpe(neutral, kept) < 0.01
    lean = metrics.figures(neutral).lean_deg
    assert abs(metrics.figures(kept).lean_deg - lean) < 1.0
    assert metrics.figures(kept).hf < metrics.figures(neutral).hf + 0.01
    assert metrics.mpjpe(neutral, alone) > 3 * metrics.mpjpe(neutral, kept)


def test_the_output_low_pass_takes_out_jitter_and_nothing_at_strength_zero(stylizer, neutral):
    """The decoder's output is low-passed (OUTPUT_SMOOTHING frames): its share of velocity
    energy above 5 Hz drops, the posture stays, and strength 0 still gives the content back
    (both of the decoder's outputs are smoothed alike, so the residual cancels them)."""
    from model.runtime.transfer import OUTPUT_SMOOTHING
    from motion import metrics

    code = stylizer.library_code("sad")
    kw = dict(foot_fix=False, velocity_warp=False)
    smooth, info = stylizer.transfer(neutral, code, **kw)
    raw, _ = stylizer.transfer(neutral, code, smoothing=0.0, **kw)
    assert info["smoothing"] == OUTPUT_SMOOTHING > 0
    assert metrics.figures(smooth).hf < 0.7 * metrics.figures(raw).hf
    assert metrics.mpjpe(raw, smooth) < 0.02
    kept, _ = stylizer.transfer(neutral, code, strength=0.0, **kw)
    assert metrics.mpjpe(neutral, kept) < 0.01
    for bad in (-1.0, float("nan"), 100.0):
        with pytest.raises(InputError, match="smoothing"):
            stylizer.transfer(neutral, code, smoothing=bad)


def test_residual_weight_follows_strength():
    from model.runtime.transfer import residual_weight

    assert residual_weight(0.0, 0.5) == 1.0
    assert residual_weight(1.0, 0.5) == 0.5
    assert residual_weight(0.5, 0.5) == 0.75
    assert residual_weight(0.0, 0.0) == residual_weight(1.0, 0.0) == 0.0  # off: the paper


def test_velocity_warp_factor_and_clamp(stylizer, neutral):
    code = stylizer.library_code(stylizer.styles[0])
    v = stylizer.style_velocity_from_motion(neutral)
    _, info = stylizer.transfer(
        neutral, code, style_velocity=1.5 * v, foot_fix=False, velocity_warp=True
    )
    assert info["warp_factor"] == pytest.approx(1.5, rel=1e-3)
    assert info["velocity_content"] == pytest.approx(v, rel=1e-6)
    _, info = stylizer.transfer(
        neutral, code, style_velocity=1.5 * v, strength=0.5, foot_fix=False, velocity_warp=True
    )
    assert info["warp_factor"] == pytest.approx(1.25, rel=1e-3)  # V moves with the strength
    out, info = stylizer.transfer(
        neutral, code, style_velocity=100 * v, foot_fix=False, velocity_warp=True
    )
    assert info["warp_factor"] == 2.0 and info["warp_factor_unclamped"] > 50
    assert abs(out.num_frames - neutral.num_frames / 2) <= 3
    _, info = stylizer.transfer(neutral, code, foot_fix=False, velocity_warp=True)
    assert info["warp_factor"] == 1.0 and "skipped" in info["velocity_warp"]
    out, info = stylizer.transfer(neutral, code, style_velocity=1.5 * v, foot_fix=False)
    assert info["velocity_warp"] == "off" and out.num_frames == neutral.num_frames  # opt-in


def test_style_codes_from_any_rig_are_fixed_size(stylizer):
    for path in XIA:
        code = stylizer.style_code_from_motion(bvh.load(path))
        assert code.shape == (144,) and code.dtype == np.float32 and np.isfinite(code).all()
        assert stylizer.style_velocity_from_motion(bvh.load(path)) > 0


def test_style_code_from_openpose_tracks(stylizer):
    import pose2d

    tracks = pose2d.read_openpose(samples_dir() / "openpose" / "27")
    style = pipeline.style_from_tracks(stylizer, tracks)
    assert style.code.shape == (144,) and np.isfinite(style.code).all()
    assert 0 < style.velocity < 20


def test_library(stylizer):
    assert len(stylizer.styles) >= 2 and stylizer.styles == sorted(stylizer.styles)
    for name in stylizer.styles:
        code = stylizer.library_code(name)
        assert code.shape == (144,) and code.dtype == np.float32
        nearest = stylizer.nearest_styles(code, k=3)
        assert nearest[0] == (name, pytest.approx(0.0, abs=1e-5))
        assert len(nearest) == 3 and nearest[1][1] >= nearest[0][1]
        assert stylizer.library_velocity(name) > 0
    with pytest.raises(UnknownStyleError) as caught:
        stylizer.library_code("no-such-style")
    assert isinstance(caught.value, InputError) and isinstance(caught.value, KeyError)
    assert "no-such-style" in str(caught.value) and stylizer.styles[0] in str(caught.value)


def test_mix_interpolates_codes(stylizer):
    a, b = (stylizer.library_code(s) for s in stylizer.styles[:2])
    np.testing.assert_allclose(stylizer.mix([a, b], [1, 1]), (a + b) / 2, atol=1e-6)
    np.testing.assert_allclose(stylizer.mix([a, b], [3, 1]), 0.75 * a + 0.25 * b, atol=1e-6)
    np.testing.assert_allclose(stylizer.mix([a, b], [1, 0]), a, atol=1e-6)
    for codes, weights in (([a, b], [1, -1]), ([a], [1, 2]), ([], []), ([a], [np.nan])):
        with pytest.raises(ModelInputError):
            stylizer.mix(codes, weights)


def test_bad_inputs_raise_input_errors(stylizer, neutral):
    code = stylizer.library_code(stylizer.styles[0])
    short = neutral.copy(
        rotations=neutral.rotations[:40],  # 1/3 s at 120 fps
        root_translation=neutral.root_translation[:40],
        translations=None,
    )
    with pytest.raises(InputError, match="too short"):
        stylizer.transfer(short, code)
    with pytest.raises(InputError, match="too short"):
        stylizer.style_code_from_motion(short)
    with pytest.raises(InputError, match="144"):
        stylizer.transfer(neutral, code[:10])
    with pytest.raises(InputError, match="non-finite"):
        stylizer.transfer(neutral, np.full(144, np.nan, np.float32))
    with pytest.raises(InputError):
        stylizer.transfer(neutral, code, strength=float("inf"))
    with pytest.raises(InputError):
        stylizer.transfer(neutral, code, style_velocity=-1.0, velocity_warp=True)
