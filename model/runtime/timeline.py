"""A style timeline: styles that change over a clip, with crossfades (numpy only).

A timeline is a list of segments, each a start time (seconds from the clip's first frame),
a style code and a blend time: the segment holds from its start until the next one starts,
and the change into it is a crossfade of `blend` seconds centred on its start. The decoder
then follows the timeline frame by frame: transfer.decode runs F with each segment's code
and mixes its outputs with the per-frame weights (Timeline.weights), so the motion changes
style without a cut. The crossfade's weight is a quintic smoothstep (zero slope and
curvature at both ends), so the motion's velocity and acceleration have no jump where a
blend starts or ends. (Stylizer.decode_frames, the other way, gives F's AdaIN layers a code per
frame, Timeline.codes; benchmarks/bench_timeline_variations.py compares the two.)

Rules, checked against the clip (ModelInputError naming the field `timeline`): the first
segment starts at 0, starts increase, every segment lasts at least one network window
(model.json `window` frames at the model's fps), and a blend is no longer than either
segment it joins (so two blends never overlap).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.runtime.errors import ModelInputError

DEFAULT_BLEND = 0.5  # seconds


@dataclass(frozen=True)
class Segment:
    start: float  # seconds from the clip's first frame
    code: np.ndarray  # (144,) style code
    blend: float = DEFAULT_BLEND  # seconds of crossfade into this segment, centred on start


@dataclass(frozen=True)
class Timeline:
    segments: tuple[Segment, ...]

    def check(self, duration: float, min_seconds: float) -> None:
        """Refuse a timeline the clip of `duration` seconds cannot carry (see the module)."""
        segments = self.segments
        if not segments:
            raise _error("the timeline has no segments")
        if abs(segments[0].start) > 1e-6:
            raise _error(f"the first segment must start at 0, not {segments[0].start:g} s")
        for k, segment in enumerate(segments):
            if not (np.isfinite(segment.start) and np.isfinite(segment.blend)):
                raise _error(f"segment {k}: start and blend must be finite numbers")
            if segment.blend < 0:
                raise _error(f"segment {k}: blend must be >= 0, got {segment.blend:g}")
        lengths = self.lengths(duration)
        latest = max(duration - min_seconds, 0.0)  # the last segment's latest start
        for k, length in enumerate(lengths):
            if segments[k].start >= duration - 1e-6:  # (its "length" would be negative)
                raise _error(
                    f"segment {k} starts at {segments[k].start:g} s, past the clip's end: the "
                    f"clip is {duration:.3f} s long and a segment must last at least one "
                    f"network window ({min_seconds:.3f} s), so the last may start at "
                    f"{latest:.3f} s at most (fit the starts to the clip, or drop segments)"
                )
            if length < min_seconds - 1e-6:
                raise _error(
                    f"segment {k} (from {segments[k].start:g} s) lasts {length:.3f} s; a "
                    f"segment must last at least one network window ({min_seconds:.3f} s)"
                    + (f" and the clip is {duration:.3f} s long" if k == len(lengths) - 1 else "")
                )
        for k in range(1, len(segments)):
            shorter = min(lengths[k - 1], lengths[k])
            if segments[k].blend > shorter + 1e-6:
                raise _error(
                    f"segment {k}: blend {segments[k].blend:g} s is longer than a segment it "
                    f"joins ({shorter:.3f} s)"
                )

    def lengths(self, duration: float) -> list[float]:
        """Seconds each segment holds, the last one until `duration`."""
        starts = [s.start for s in self.segments] + [duration]
        return [b - a for a, b in zip(starts[:-1], starts[1:], strict=True)]

    def weights(self, frames: int, fps: float) -> np.ndarray:
        """(frames, K) the share of each segment's code at each frame (rows sum to 1)."""
        t = np.arange(frames) / float(fps)
        out = np.zeros((frames, len(self.segments)))
        out[:, 0] = 1.0
        for k in range(1, len(self.segments)):
            w = _ramp(t, self.segments[k].start, self.segments[k].blend)[:, None]
            out[:, : k + 1] *= 1.0 - w
            out[:, k] += w[:, 0]
        return out

    def codes(self, frames: int, fps: float) -> np.ndarray:
        """(frames, 144) float32: the style code at each frame."""
        stacked = np.stack([np.asarray(s.code, dtype=np.float64) for s in self.segments])
        return (self.weights(frames, fps) @ stacked).astype(np.float32)

    def blend_mask(self, frames: int, fps: float) -> np.ndarray:
        """(frames,) True inside a crossfade."""
        t = np.arange(frames) / float(fps)
        mask = np.zeros(frames, dtype=bool)
        for segment in self.segments[1:]:
            half = segment.blend / 2
            mask |= (t >= segment.start - half) & (t <= segment.start + half)
        return mask


def _ramp(t: np.ndarray, centre: float, width: float) -> np.ndarray:
    """0 before centre - width/2, 1 after centre + width/2, between them the quintic
    smoothstep 6x^5 - 15x^4 + 10x^3: its first and second derivatives are 0 at both ends,
    so the mix adds no jump in velocity or acceleration where a blend starts or ends."""
    if width <= 0:
        return (t >= centre).astype(np.float64)
    x = np.clip((t - (centre - width / 2)) / width, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def _error(message: str) -> ModelInputError:
    error = ModelInputError(message)
    error.field = "timeline"
    return error


def acceleration(positions: np.ndarray, fps: float) -> np.ndarray:
    """(T, J) magnitude of each joint's acceleration (second difference of positions (T, J,
    3), units per second squared; the first and last frame repeat their neighbours')."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 3:
        return np.zeros(p.shape[:2])
    a = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1) * fps * fps
    return np.concatenate([a[:1], a, a[-1:]])


def blend_acceleration_ratio(
    positions: np.ndarray, mask: np.ndarray, fps: float, reference: np.ndarray | None = None
) -> float:
    """The largest ratio, over joints, of a joint's peak acceleration inside the blends
    (mask) to the 99th percentile of that joint's acceleration over the whole reference clip
    (default: the same clip). The timeline's smoothness criterion: at most 1.5."""
    acc = acceleration(positions, fps)
    ref = acc if reference is None else acceleration(reference, fps)
    if not mask.any():
        return 0.0
    p99 = np.percentile(ref, 99, axis=0)
    peak = acc[mask].max(axis=0)
    return float(np.max(peak / np.maximum(p99, 1e-9)))
