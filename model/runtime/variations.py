"""Variations of one style: style codes sampled around it within its training spread.

A library style's training windows do not share one code: each window's E_S^3D code lies
somewhere around the style's mean, mostly along a few directions (model/training/library.py
build_spread records the first eight principal directions and the standard deviation along
each, model/bundled/style_spread.npz). A draw is the style's code moved along those
directions by a random number of standard deviations (normal, cut at +-2, times `amount`):
a code as far from the mean as a typical training window of the style, so a performance of
the same style that no other draw repeats. A code that is not a library style (a video's,
a mix) takes the spread of its nearest library style.

A variation changes over the clip as a person does: its code is not one draw but a smooth path
through several (variation_knots: one every ~2 s of the clip), which the decoder follows
through a style timeline with crossfades as long as the knots are apart (model/pipeline.py
`variations`; the timeline's output mix keeps every knot's motion its own, see
docs/timeline-variations.md). And it keeps its own time (source_frames): a walk starts at
another point of its stride, and its pace drifts by a few percent over the clip, so
variations do not put their feet down on the same frames.

And it moves a little differently from stride to stride (ContentNoise): a smooth noise added
to the content code E_C gives the decoder, the paper's "injecting noise" of its future work.

Same seed, same variations: variation i draws its codes from numpy's generator seeded with
(seed, i), its timing from (seed, i, 1) and its noise from (seed, i, 2), so the first N
variations of a seed are the same whatever N is, and its first knot is the one code
variation_codes gives it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.runtime.errors import ModelInputError

MAX_VARIATIONS = 32
# Seeds are one 32-bit word: numpy splits a larger one into words, and (2**32 + s, i) would
# then draw what (s, i, ...) draws for another variation.
MAX_SEED = 2**32 - 1
CUT = 2.0  # standard deviations
KNOT_SECONDS = 2.0  # a variation's code moves to a new draw about this often
TEMPO = 0.05  # at timing 1, a variation's pace strays up to this share from the content's
NOISE_SECONDS = 0.5  # the content noise's time scale (Gaussian sigma): slow, so no jitter
# The content noise of variations and extend (ContentNoise.amount): the smallest amount tried
# whose extended walk's repeats differ as much as the captured walk's own cycles
# (docs/timeline-variations.md, "With the content noise").
DEFAULT_NOISE = 0.2


def check_count(count: int) -> None:
    if not 1 <= count <= MAX_VARIATIONS:
        raise ModelInputError(f"variations must be 1-{MAX_VARIATIONS}, got {count}")


def check_amount(amount: float) -> None:
    if not (np.isfinite(amount) and 0.0 <= amount <= 2.0):
        raise ModelInputError(f"the variation amount must be 0-2, got {amount}")


def check_timing(timing: float) -> None:
    if not (np.isfinite(timing) and 0.0 <= timing <= 1.0):
        raise ModelInputError(f"the variation timing must be 0-1, got {timing}")


def check_noise(noise: float) -> None:
    if not (np.isfinite(noise) and 0.0 <= noise <= 1.0):
        raise ModelInputError(f"the variation noise must be 0-1, got {noise}")


@dataclass(frozen=True)
class ContentNoise:
    """A smooth noise for E_C's content code (C, T/2): each channel moves by `amount` times
    its own standard deviation over the clip, along a Gaussian-smoothed random path of time
    scale NOISE_SECONDS and mean 0, drawn from numpy's generator seeded with `key`. The
    decoder then performs each stride a little differently (how much its poses differ, not
    when); a channel that does not move (a still pose) gets none."""

    amount: float
    key: tuple[int, ...]

    def sample(self, content_code: np.ndarray, steps_per_second: float) -> np.ndarray:
        """The noise to add to content_code (1, C, S) of `steps_per_second` steps (E_C's
        code has one per two of the model's frames): same shape, float32."""
        from scipy.ndimage import gaussian_filter1d  # deferred: scipy costs start-up time

        check_noise(self.amount)
        _, channels, steps = content_code.shape
        rng = np.random.default_rng([int(k) for k in self.key])
        path = gaussian_filter1d(
            rng.standard_normal((channels, steps)),
            NOISE_SECONDS * steps_per_second,
            axis=-1,
            mode="reflect",
        )
        # Centred: the clip's mean code (its posture on average) stays the content's.
        path -= path.mean(axis=-1, keepdims=True)
        path /= np.maximum(path.std(axis=-1, keepdims=True), 1e-12)
        spread = content_code[0].std(axis=-1, keepdims=True)
        return (self.amount * spread * path)[None].astype(np.float32)


def variation_codes(
    code: np.ndarray,
    directions: np.ndarray,
    scales: np.ndarray,
    count: int,
    seed: int,
    amount: float = 1.0,
) -> np.ndarray:
    """(count, 144) float32 codes around `code`: directions (K, 144), scales (K,) as
    StyleLibrary.spread gives them (each variation's first knot)."""
    check_count(count)
    return np.stack(
        [variation_knots(code, directions, scales, seed, i, 1, amount)[0] for i in range(count)]
    )


def variation_knots(
    code: np.ndarray,
    directions: np.ndarray,
    scales: np.ndarray,
    seed: int,
    index: int,
    knots: int,
    amount: float = 1.0,
) -> np.ndarray:
    """(knots, 144) float32: the codes variation `index` passes through, each one drawn as
    the module says (the first is variation_codes' code of that variation)."""
    check_amount(amount)
    code = np.asarray(code, dtype=np.float64)
    rng = np.random.default_rng([int(seed), int(index)])
    out = np.empty((knots, code.size), dtype=np.float32)
    for k in range(knots):
        a = np.clip(rng.standard_normal(len(scales)), -CUT, CUT)
        out[k] = code + amount * (a * scales) @ directions
    return out


def knot_count(seconds: float) -> int:
    """How many codes a variation of a clip of `seconds` passes through (one per ~2 s)."""
    return max(1, int(round(seconds / KNOT_SECONDS)))


def source_frames(
    frames: int, seed: int, index: int, timing: float = 1.0, stride: float | None = None
) -> np.ndarray:
    """(frames,) the content frame (fractional) that each frame of variation `index` shows.

    Frame t shows content frame phase + t + w(t). The phase: with a stride (a walk's, in
    frames, motion/cycles.py stride_frames) a uniform draw over `timing` strides, in whole
    frames, so the variation steps at another point of its gait from its first frame;
    without one (a bow, a punch: nothing to shift along) 0. The drift w: two slow sines
    that vanish at both ends, scaled so that the pace (1 + w') strays up to TEMPO * timing
    from the content's.
    A phase reaches past the content's end by as many frames (the pipeline continues the
    walk's cycle there, motion/cycles.py prolong); with w alone every frame stays within
    the content. timing 0: the content's own frames."""
    check_timing(timing)
    t = np.arange(frames, dtype=np.float64)
    if timing == 0 or frames < 3:
        return t
    rng = np.random.default_rng([int(seed), int(index), 1])
    # Whole frames: the content's own poses; between frames, each joint's rotation
    # interpolated on its own lets a planted foot slide (+15 % skating measured at half frames).
    phase = float(np.round(rng.uniform(0.0, 1.0) * timing * stride)) if stride else 0.0
    weights = rng.uniform(-1.0, 1.0, size=2)
    x = t / (frames - 1)
    drift = sum(w * np.sin((k + 1) * np.pi * x) for k, w in enumerate(weights))
    slope = np.abs(np.gradient(drift)).max()
    if slope > 0:
        drift *= TEMPO * timing / slope
    return phase + t + drift
