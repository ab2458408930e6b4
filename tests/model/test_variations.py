"""Variations (model/runtime/variations.py): codes sampled within a style's training spread,
on the bundled model and a real held-out walk."""

import numpy as np
import pytest

from model import pipeline
from model.runtime.errors import ModelInputError
from model.runtime.variations import CUT, variation_codes
from motion.kinematics import forward_kinematics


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


def test_variations_are_different_performances_of_the_same_style(stylizer, held_out_walk):
    elderly = pipeline.library_style(stylizer, "elderly")
    outs = pipeline.variations(stylizer, held_out_walk, elderly, count=4, seed=11)
    again = pipeline.variations(stylizer, held_out_walk, elderly, count=4, seed=11)
    assert [pipeline.bvh_bytes(m) for m, _ in outs] == [pipeline.bvh_bytes(m) for m, _ in again]
    positions = [forward_kinematics(m)[0] for m, _ in outs]
    pairwise = [
        np.linalg.norm(positions[i] - positions[j], axis=-1).mean()
        for i in range(4)
        for j in range(i + 1, 4)
    ]
    plain = forward_kinematics(pipeline.transfer(stylizer, held_out_walk, elderly)[0])[0]
    proud = pipeline.transfer(stylizer, held_out_walk, pipeline.library_style(stylizer, "proud"))
    other = np.linalg.norm(plain - forward_kinematics(proud[0])[0], axis=-1).mean()
    assert min(pairwise) > 0.1  # cm: they differ...
    assert max(pairwise) < 0.5 * other  # ...by less than another style does
    assert all(info["spread_of"] == "elderly" for _, info in outs)


def test_the_zip_is_the_same_bytes_for_the_same_files():
    files = [("variation_01.bvh", b"one"), ("variation_02.bvh", b"two")]
    assert pipeline.zip_bytes(files) == pipeline.zip_bytes(list(files))


def test_an_extended_walk_chains_variations_without_a_jump(stylizer, held_out_walk):
    from model.runtime.timeline import acceleration

    elderly = pipeline.library_style(stylizer, "elderly")
    out, info = pipeline.extended(stylizer, held_out_walk, elderly, seconds=20.0, seed=2)
    again, _ = pipeline.extended(stylizer, held_out_walk, elderly, seconds=20.0, seed=2)
    assert pipeline.bvh_bytes(out) == pipeline.bvh_bytes(again)
    assert out.num_frames == round(20.0 * held_out_walk.fps)
    assert info["extend"]["variations"] == 7 and len(info["timeline"]["segments"]) == 7
    i, j = info["extend"]["loop_frames"]
    acc = acceleration(forward_kinematics(out)[0], out.fps)
    moving = np.percentile(acc, 99, axis=0) > 1e-6
    ratio = acc[:, moving] / np.percentile(acc[:, moving], 99, axis=0)
    seams = [j + k * (j - i) for k in range(info["extend"]["repeats"])]
    assert max(ratio[s - 2 : s + 3].max() for s in seams if s + 3 < len(ratio)) <= 1.5
    # the repeats are not performed alike: the same content frame, two repeats apart
    q = out.rotations
    assert not np.allclose(q[j + 10], q[j + 10 + 2 * (j - i)], atol=1e-4)
