"""Variations (model/runtime/variations.py): paths of codes sampled within a style's training
spread, each variation's own timing and its content noise, on the bundled model and a real
held-out walk."""

import numpy as np
import pytest

from model import pipeline
from model.runtime.errors import ModelInputError
from model.runtime.variations import (
    CUT,
    DEFAULT_NOISE,
    NOISE_SECONDS,
    TEMPO,
    ContentNoise,
    knot_count,
    source_frames,
    variation_codes,
    variation_knots,
)
from motion import cycles
from motion.kinematics import forward_kinematics
from motion.resample import resample


def test_the_bundled_library_has_a_spread_for_every_style(stylizer):
    for name in stylizer.styles:
        directions, scales = stylizer.library.spread(name)
        assert directions.shape == (len(scales), 144) and len(scales) >= 4
        np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-4)
        assert np.all(scales > 0) and np.all(np.diff(scales) <= 1e-6)


def test_codes_stay_within_the_spread_and_repeat_with_the_seed(stylizer):
    code = stylizer.library_code("elderly")
    directions, scales = stylizer.library.spread("elderly")
    codes = variation_codes(code, directions, scales, 8, seed=3)
    steps = (codes - code) @ directions.T / scales  # in standard deviations per direction
    assert np.all(np.abs(steps) <= CUT + 1e-3)
    assert np.linalg.matrix_rank(codes - code) == 8  # all different
    np.testing.assert_array_equal(codes, variation_codes(code, directions, scales, 8, seed=3))
    np.testing.assert_array_equal(codes[:3], variation_codes(code, directions, scales, 3, 3))
    assert not np.allclose(codes, variation_codes(code, directions, scales, 8, seed=4))
    for bad in (0, 33):
        with pytest.raises(ModelInputError, match="variations must be 1-32"):
            variation_codes(code, directions, scales, bad, seed=0)


def test_a_variation_passes_through_knots_that_start_at_its_code(stylizer):
    code = stylizer.library_code("elderly")
    directions, scales = stylizer.library.spread("elderly")
    firsts = variation_codes(code, directions, scales, 4, seed=3)
    for i in range(4):
        knots = variation_knots(code, directions, scales, 3, i, 4)
        np.testing.assert_array_equal(knots[0], firsts[i])
        assert np.linalg.matrix_rank(knots - code) == 4  # four different codes
        steps = (knots - code) @ directions.T / scales
        assert np.all(np.abs(steps) <= CUT + 1e-3)
    assert knot_count(7.1) == 4 and knot_count(1.0) == 1


def test_source_frames_shift_a_walk_and_drift_its_pace():
    frames, stride = 213, 31.0
    for i in range(16):
        t = source_frames(frames, 5, i, 1.0, stride)
        np.testing.assert_array_equal(t, source_frames(frames, 5, i, 1.0, stride))
        assert 0 <= t[0] <= stride and t[0] == round(t[0])  # a whole-frame phase
        pace = np.diff(t)
        assert np.all(np.abs(pace - 1) <= TEMPO + 1e-9) and np.abs(pace - 1).max() > TEMPO / 2
        assert t[-1] - t[0] == pytest.approx(frames - 1, abs=1e-9)  # the drift ends at 0
        still = source_frames(frames, 5, i, 1.0, None)  # no stride: no phase
        assert still[0] == 0 and still[-1] == pytest.approx(frames - 1, abs=1e-9)
    phases = {source_frames(frames, 5, i, 1.0, stride)[0] for i in range(16)}
    assert len(phases) >= 8  # spread over the stride
    np.testing.assert_array_equal(source_frames(frames, 5, 0, 0.0, stride), np.arange(frames))
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ModelInputError, match="variation timing must be 0-1"):
            source_frames(frames, 5, 0, bad, stride)


def landing_lag(motions) -> float:
    """Mean frames from a landing of one motion to the nearest landing of the same foot in
    another (0: in lockstep)."""
    feet = [cycles.landings(m) for m in motions]
    lags = [
        np.abs(mine[:, None] - theirs[None, :]).min(axis=1)
        for a, fa in enumerate(feet)
        for b, fb in enumerate(feet)
        if a != b
        for mine, theirs in zip(fa, fb, strict=True)
    ]
    return float(np.concatenate(lags).mean())


def posture(motion) -> np.ndarray:
    """The body's mean pose over the clip (hips-relative, facing-aligned): the lean, the arms'
    carriage, the stance, whatever the phase of the walk."""
    return cycles.body_poses(motion)[0].mean(axis=0)


def test_variations_are_different_performances_of_the_same_style(stylizer, held_out_walk):
    elderly = pipeline.library_style(stylizer, "elderly")
    outs = pipeline.variations(stylizer, held_out_walk, elderly, count=4, seed=11)
    again = pipeline.variations(stylizer, held_out_walk, elderly, count=4, seed=11)
    assert [pipeline.bvh_bytes(m) for m, _ in outs] == [pipeline.bvh_bytes(m) for m, _ in again]
    assert all(m.num_frames == held_out_walk.num_frames for m, _ in outs)
    fewer = pipeline.variations(stylizer, held_out_walk, elderly, count=2, seed=11)
    assert [pipeline.bvh_bytes(m) for m, _ in fewer] == [pipeline.bvh_bytes(m) for m, _ in outs[:2]]
    assert all(info["spread_of"] == "elderly" and info["knots"] == 4 for _, info in outs)
    # Not in lockstep: the feet come down on other frames (a stride is ~31 frames)...
    in_step = pipeline.variations(stylizer, held_out_walk, elderly, count=4, seed=11, timing=0)
    assert landing_lag([m for m, _ in in_step]) <= 1.0
    assert landing_lag([m for m, _ in outs]) >= 4.0
    # ...and the code path alone changes the motion too.
    positions = [forward_kinematics(m)[0] for m, _ in in_step]
    pairwise = [
        np.linalg.norm(positions[i] - positions[j], axis=-1).mean()
        for i in range(4)
        for j in range(i + 1, 4)
    ]
    assert min(pairwise) > 0.1  # cm
    # The same style: each variation's posture is far nearer the plain transfer's than any
    # other library style's transfer is (2.8 cm and more; the variations: 0.4 cm at most).
    plain = posture(pipeline.transfer(stylizer, held_out_walk, elderly)[0])
    others = [
        np.linalg.norm(
            posture(
                pipeline.transfer(stylizer, held_out_walk, pipeline.library_style(stylizer, n))[0]
            )
            - plain,
            axis=-1,
        ).mean()
        for n in stylizer.styles
        if n != "elderly"
    ]
    mine = [np.linalg.norm(posture(m) - plain, axis=-1).mean() for m, _ in outs]
    assert max(mine) < 0.25 * min(others)


def test_variations_keep_the_trimmed_length_and_refuse_bad_timing(stylizer, held_out_walk):
    from model.options import TransferOptions

    elderly = pipeline.library_style(stylizer, "elderly")
    options = TransferOptions(start=1.0, end=4.0)
    outs = pipeline.variations(stylizer, held_out_walk, elderly, options, count=2, seed=1)
    first, stop = pipeline.frame_range(held_out_walk, 1.0, 4.0)
    assert [m.num_frames for m, _ in outs] == [stop - first] * 2
    assert outs[0][1]["frame_range"] == [first, stop]
    # at another frame rate too (the knots' timeline must fit the clip at the model's 30 fps)
    for fps in (24, 60):
        content = resample(held_out_walk, fps)
        out = pipeline.variations(stylizer, content, elderly, count=1, seed=1)[0][0]
        assert out.num_frames == content.num_frames and out.fps == pytest.approx(fps)
    with pytest.raises(ModelInputError, match="variation timing must be 0-1"):
        pipeline.variations(stylizer, held_out_walk, elderly, count=2, timing=2.0)
    with pytest.raises(ModelInputError, match="variations must be 1-32"):
        pipeline.variations(stylizer, held_out_walk, elderly, count=0)


def test_the_zip_is_the_same_bytes_for_the_same_files():
    files = [("variation_01.bvh", b"one"), ("variation_02.bvh", b"two")]
    assert pipeline.zip_bytes(files) == pipeline.zip_bytes(list(files))


def test_an_extended_walk_chains_variations_without_a_jump(stylizer, held_out_walk):
    from model.runtime.timeline import acceleration

    elderly = pipeline.library_style(stylizer, "elderly")
    drifting, info = pipeline.extended(stylizer, held_out_walk, elderly, seconds=20.0, seed=2)
    again, _ = pipeline.extended(stylizer, held_out_walk, elderly, seconds=20.0, seed=2)
    assert pipeline.bvh_bytes(drifting) == pipeline.bvh_bytes(again)
    assert drifting.num_frames == round(20.0 * held_out_walk.fps)
    assert info["extend"]["variations"] == 7 and len(info["timeline"]["segments"]) == 7
    # its pace drifts by up to 5 %: the repeats of its loop last longer or shorter
    slowest, fastest = info["timing"]["pace_range"]
    assert 0.95 - 1e-6 <= slowest < 0.99 and 1.01 < fastest <= 1.05 + 1e-6
    # at the content's own timing the seams are where the loop repeats: no jump there
    out, info = pipeline.extended(
        stylizer, held_out_walk, elderly, seconds=20.0, seed=2, timing=0.0
    )
    assert info["timing"] is None and out.num_frames == drifting.num_frames
    assert not np.allclose(out.rotations, drifting.rotations, atol=1e-3)
    i, j = info["extend"]["loop_frames"]
    acc = acceleration(forward_kinematics(out)[0], out.fps)
    moving = np.percentile(acc, 99, axis=0) > 1e-6
    ratio = acc[:, moving] / np.percentile(acc[:, moving], 99, axis=0)
    seams = [j + k * (j - i) for k in range(info["extend"]["repeats"])]
    assert max(ratio[s - 2 : s + 3].max() for s in seams if s + 3 < len(ratio)) <= 1.5
    # the repeats are not performed alike: the same content frame, two repeats apart
    q = out.rotations
    assert not np.allclose(q[j + 10], q[j + 10 + 2 * (j - i)], atol=1e-4)


def test_content_noise_is_seeded_slow_and_scaled_to_each_channel():
    rng = np.random.default_rng(0)
    code = rng.standard_normal((1, 6, 400)) * np.array([0.5, 1, 2, 3, 4, 0])[None, :, None]
    code[0, 5] = 7.0  # a channel that does not move over the clip
    noise = ContentNoise(0.2, (3, 1, 2))
    a = noise.sample(code, 15.0)
    assert a.shape == code.shape and a.dtype == np.float32
    assert np.array_equal(a, ContentNoise(0.2, (3, 1, 2)).sample(code, 15.0))
    assert not np.allclose(a, ContentNoise(0.2, (3, 2, 2)).sample(code, 15.0))
    # each channel strays 0.2 of its own standard deviation; the still one not at all
    np.testing.assert_allclose(a[0].std(axis=-1), 0.2 * code[0].std(axis=-1), rtol=1e-4)
    assert not a[0, 5].any()
    np.testing.assert_allclose(a[0].mean(axis=-1), 0.0, atol=1e-6)  # centred
    # slow: from one step to the next it moves a small part of its range (white noise: 1.4)
    steps = np.diff(a[0, :5], axis=-1).std(axis=-1) / a[0, :5].std(axis=-1)
    assert steps.max() < 1.5 / (NOISE_SECONDS * 15.0)
    with pytest.raises(ModelInputError, match="variation noise must be 0-1"):
        ContentNoise(1.5, (0,)).sample(code, 15.0)


def repeat_distance(motion, first: int, period: int, slack: int = 8) -> float:
    """Mean body-pose distance of frames t >= first from the nearest of frames t + period
    +- slack (benchmarks/bench_extend_repeats.py measures the same)."""
    from motion import metrics as M

    local = M.motion_local(motion, rate=motion.fps)
    t = np.arange(first, len(local) - period - slack)
    return float(
        np.min(
            [
                np.linalg.norm(local[t] - local[t + period + k], axis=-1).mean(axis=-1)
                for k in range(-slack, slack + 1)
            ],
            axis=0,
        ).mean()
    )


def test_the_content_noise_makes_the_repeats_of_an_extended_walk_differ(stylizer, held_out_walk):
    sad = pipeline.library_style(stylizer, "sad")
    runs = {
        noise: pipeline.extended(
            stylizer, held_out_walk, sad, seconds=15.0, seed=4, timing=0.0, noise=noise
        )
        for noise in (0.0, DEFAULT_NOISE)
    }
    assert runs[DEFAULT_NOISE][1]["extend"]["noise"] == DEFAULT_NOISE
    i, j = runs[0.0][1]["extend"]["loop_frames"]
    alike, differ = (repeat_distance(out, j, j - i) for out, _ in runs.values())
    assert differ > 2 * alike
    # the variations too: the same seed without the noise is another performance
    plain = pipeline.variations(stylizer, held_out_walk, sad, count=1, seed=4, noise=0.0)
    noisy = pipeline.variations(stylizer, held_out_walk, sad, count=1, seed=4)
    assert noisy[0][1]["noise"] == DEFAULT_NOISE and plain[0][1]["noise"] == 0.0
    assert not np.allclose(plain[0][0].rotations, noisy[0][0].rotations, atol=1e-3)
    with pytest.raises(ModelInputError, match="variation noise must be 0-1"):
        pipeline.variations(stylizer, held_out_walk, sad, count=1, noise=-0.5)


def test_the_content_noise_reaches_the_styled_decoding_only(stylizer, held_out_walk):
    """At strength 0 with the whole residual the transfer gives the content back: the styled
    and the reconstruction decodings are the same. With the noise in the styled one only,
    it no longer does; were the noise in both, it still would."""
    own = stylizer.style_code_from_motion(held_out_walk)
    noise = ContentNoise(DEFAULT_NOISE, (1, 0, 2))
    kept, changed = (
        stylizer.transfer(held_out_walk, own, strength=0.0, residual=1.0, foot_fix=False, noise=n)[
            0
        ]
        for n in (None, noise)
    )
    content = forward_kinematics(held_out_walk)[0]
    assert np.abs(forward_kinematics(kept)[0] - content).max() < 0.05  # cm
    assert np.abs(forward_kinematics(changed)[0] - content).mean() > 0.3  # cm, per axis
