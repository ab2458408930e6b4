"""Style timelines (model/runtime/timeline.py) on the bundled model and a real held-out walk.

A timeline's output is each segment's constant-style transfer away from the blends and
meets the smoothness criterion in them (no joint's acceleration over 1.5x its own 99th
percentile), which a hard cut between the two styles' transfers does not. The decoder
split at its modulation (Stylizer.decode_frames) computes exactly the bundled decoder when
the AdaIN parameters are the same at every frame.
"""

import re

import numpy as np
import pytest

from model import pipeline
from model.runtime import transfer as steps
from model.runtime.errors import ModelInputError
from model.runtime.timeline import (
    Segment,
    Timeline,
    acceleration,
    blend_acceleration_ratio,
)
from motion.kinematics import forward_kinematics

BOUNDARY = 3.5  # seconds into the 7.1 s walk


@pytest.mark.torch  # the train extra: the graph split needs the onnx package
def test_modulated_decoder_is_the_decoder_with_constant_parameters(stylizer, held_out_walk):
    canon = stylizer.canonical(held_out_walk)
    encoded = steps.encode_content(stylizer, canon)
    content_code = stylizer.run("content_encoder", content=steps.even_frames(encoded.x)[None])
    code = stylizer.library_code("proud")
    whole = stylizer.run("decoder", content_code=content_code, style_code=code[None])[0]
    frames = np.repeat(code[None], canon.num_frames, axis=0)
    np.testing.assert_allclose(stylizer.decode_frames(content_code, frames), whole, atol=2e-5)
    # and it follows a code that changes: another code on the second half changes that
    # half most (not only it: AdaIN normalises over the whole clip)
    other = frames.copy()
    other[canon.num_frames // 2 :] = stylizer.library_code("elderly")
    changed = np.abs(stylizer.decode_frames(content_code, other) - whole).max(axis=0)
    half = whole.shape[1] // 2
    assert changed[half + 20 :].mean() > 2 * changed[: half - 20].mean()


def test_weights_blend_smoothly_and_hold_between_blends():
    a, b, c = (np.full(144, v, np.float32) for v in (0.0, 1.0, 3.0))
    timeline = Timeline((Segment(0, a), Segment(2.0, b, 0.5), Segment(4.0, c, 1.0)))
    w = timeline.weights(180, 30.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    codes = timeline.codes(180, 30.0)[:, 0]
    t = np.arange(180) / 30.0
    assert np.all(codes[t < 1.75] == 0) and np.all(codes[(t > 2.25) & (t < 3.5)] == 1)
    assert np.all(codes[t > 4.5] == 3) and np.all(np.diff(codes) >= 0)
    assert timeline.blend_mask(180, 30.0).sum() == np.count_nonzero(
        ((t >= 1.75) & (t <= 2.25)) | ((t >= 3.5) & (t <= 4.5))
    )


@pytest.mark.parametrize(
    ("segments", "words"),
    [
        ([(0.0, 0.5), (0.6, 0.5)], "segment 0 (from 0 s) lasts 0.600 s"),
        ([(0.0, 0.5), (2.5, 0.5)], "segment 1 (from 2.5 s) lasts 0.500 s"),
        ([(0.5, 0.5)], "first segment must start at 0"),
        ([(0.0, 0.5), (1.5, 1.6)], "blend 1.6 s is longer than a segment it joins"),
        ([(0.0, 0.5), (1.5, -1.0)], "blend must be >= 0"),
    ],
)
def test_timelines_the_clip_cannot_carry_are_refused(segments, words):
    code = np.zeros(144, np.float32)
    timeline = Timeline(tuple(Segment(s, code, b) for s, b in segments))
    with pytest.raises(ModelInputError, match=re.escape(words)) as e:
        timeline.check(3.0, 32 / 30)
    assert e.value.field == "timeline"


@pytest.fixture(scope="module")
def outputs(stylizer, held_out_walk):
    proud = pipeline.library_style(stylizer, "proud")
    elderly = pipeline.library_style(stylizer, "elderly")
    timeline = [pipeline.TimedStyle(0.0, proud), pipeline.TimedStyle(BOUNDARY, elderly, 0.5)]
    out, info = pipeline.transfer(stylizer, held_out_walk, timeline)
    constant = {
        name: pipeline.transfer(stylizer, held_out_walk, style)[0]
        for name, style in (("proud", proud), ("elderly", elderly))
    }
    return out, info, constant


def test_a_timeline_follows_its_segments_and_blends_smoothly(outputs):
    out, info, constant = outputs
    assert info["timeline"]["blend_frames"] == 15
    positions = forward_kinematics(out)[0]
    proud, elderly = (forward_kinematics(constant[k])[0] for k in ("proud", "elderly"))
    fps, cut = out.fps, int(BOUNDARY * out.fps)
    before, after = slice(0, cut - 30), slice(cut + 30, None)

    def distance(a, b, frames):
        return np.linalg.norm(a[frames] - b[frames], axis=-1).mean()

    # Away from the blend, each part is the transfer of its own style (the foot cleanup,
    # which sees the whole clip, may move the feet a little).
    assert distance(positions, proud, before) < 0.05 * distance(positions, elderly, before)
    assert distance(positions, elderly, after) < 0.05 * distance(positions, proud, after)

    mask = Timeline(
        (Segment(0.0, np.zeros(144)), Segment(BOUNDARY, np.zeros(144), 0.5))
    ).blend_mask(out.num_frames, fps)
    assert blend_acceleration_ratio(positions, mask, fps) <= 1.5
    # The criterion can fail: the two transfers spliced at the boundary jump there.
    spliced = np.concatenate([proud[:cut], elderly[cut:]])
    assert blend_acceleration_ratio(spliced, mask, fps) > 1.5


def test_a_one_segment_timeline_is_the_constant_transfer(stylizer, held_out_walk, outputs):
    _, _, constant = outputs
    proud = pipeline.library_style(stylizer, "proud")
    out, _ = pipeline.transfer(stylizer, held_out_walk, [pipeline.TimedStyle(0.0, proud)])
    np.testing.assert_allclose(out.rotations, constant["proud"].rotations, atol=1e-3)


def test_the_pipeline_refuses_a_timeline_with_velocity_warp(stylizer, held_out_walk):
    from model.options import build
    from motion.errors import InputError

    proud = pipeline.library_style(stylizer, "proud")
    with pytest.raises(InputError, match="velocity_warp") as e:
        pipeline.transfer(
            stylizer, held_out_walk, [pipeline.TimedStyle(0.0, proud)], build(velocity_warp=True)
        )
    assert e.value.field == "velocity_warp"


def test_acceleration_of_a_known_motion():
    t = np.arange(30) / 30.0
    positions = np.zeros((30, 1, 3))
    positions[:, 0, 1] = 0.5 * 9.0 * t**2  # constant acceleration 9 units/s^2
    np.testing.assert_allclose(acceleration(positions, 30.0), 9.0, rtol=1e-6)


def test_a_timeline_decodes_one_code_at_a_time_as_one_batch_did(stylizer):
    """transfer.mixed_output runs F for one code after the other into one buffer (memory of
    one decoding, whatever the number of knots); it computes what the batch of every code
    mixed by einsum computed, on a real walk with 6 knots."""
    from model.runtime.variations import variation_knots
    from motion import cycles
    from motion.paths import samples_dir

    walk = pipeline.load_motion(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    canon = stylizer.canonical(cycles.prolong(walk, 1500))
    encoded = steps.encode_content(stylizer, canon)
    t = encoded.x.shape[1]
    content_code = stylizer.run("content_encoder", content=steps.even_frames(encoded.x)[None])
    code = stylizer.library_code("elderly")
    directions, scales = stylizer.library.spread("elderly")
    codes = variation_knots(code, directions, scales, 5, 0, 6)
    timeline = pipeline.knot_timeline(codes, (canon.num_frames - 1) / stylizer.fps)
    weights = timeline.weights(canon.num_frames, stylizer.fps)
    assert weights.shape == (t, 6) and (weights == 0).any()  # codes that skip frames

    batch = np.repeat(content_code, len(codes), axis=0)  # how it was computed before
    ys = stylizer.run("decoder", content_code=batch, style_code=codes)[:, :, :t]
    before = np.einsum("tk,kct->ct", weights, ys)
    after = steps.mixed_output(stylizer, content_code, codes, weights, t)
    assert after.shape == before.shape and after.dtype == before.dtype
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-5)
    assert np.abs(after - before).max() < 1e-4 * np.abs(before).max()
    # One code: the constant-style decoding itself.
    one = steps.mixed_output(stylizer, content_code, codes[:1], np.ones((t, 1)), t)
    alone = stylizer.run("decoder", content_code=content_code, style_code=codes[:1])[0, :, :t]
    np.testing.assert_allclose(one, alone, rtol=0, atol=1e-6)
