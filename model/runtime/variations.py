"""Variations of one style: style codes sampled around it within its training spread.

A library style's training windows do not share one code: each window's E_S^3D code lies
somewhere around the style's mean, mostly along a few directions (model/training/library.py
build_spread records the first eight principal directions and the standard deviation along
each, model/bundled/style_spread.npz). A variation is the style's code moved along those
directions by a random number of standard deviations (normal, cut at +-2, times `amount`):
a code as far from the mean as a typical training window of the style, so a performance of
the same style that no other variation repeats. A code that is not a library style (a video's,
a mix) takes the spread of its nearest library style.

Same seed, same codes: variation i draws from numpy's generator seeded with (seed, i), so the
first N variations of a seed are the same whatever N is.
"""

from __future__ import annotations

import numpy as np

from model.runtime.errors import ModelInputError

MAX_VARIATIONS = 32
CUT = 2.0  # standard deviations


def variation_codes(
    code: np.ndarray,
    directions: np.ndarray,
    scales: np.ndarray,
    count: int,
    seed: int,
    amount: float = 1.0,
) -> np.ndarray:
    """(count, 144) float32 codes around `code`: directions (K, 144), scales (K,) as
    StyleLibrary.spread gives them."""
    if not 1 <= count <= MAX_VARIATIONS:
        raise ModelInputError(f"variations must be 1-{MAX_VARIATIONS}, got {count}")
    if not (np.isfinite(amount) and 0.0 <= amount <= 2.0):
        raise ModelInputError(f"the variation amount must be 0-2, got {amount}")
    code = np.asarray(code, dtype=np.float64)
    out = np.empty((count, code.size), dtype=np.float32)
    for i in range(count):
        rng = np.random.default_rng([int(seed), i])
        a = np.clip(rng.standard_normal(len(scales)), -CUT, CUT)
        out[i] = code + amount * (a * scales) @ directions
    return out
