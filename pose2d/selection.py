"""Which frames of a clip show the style: shot cuts, another person, the person gone.

A style clip cut from a compilation often opens or ends with frames of another shot; a
tracker can jump to a second person; the person can leave the frame or be hidden. The
frames that belong to the style are the longest run of frames that

- lie within one shot (`shot_cuts`: a frame whose downscaled picture differs from the
  previous one far more than frames usually do),
- show the tracked person with confident keypoints (mean confidence of the body keypoints
  at least `min_confidence`), and
- follow on from the previous frame without a jump of the body (its centre moving more
  than `max_jump` torso lengths, or its torso length changing by more than `max_resize`),
  which is what a switch to another person or a cut the picture test missed looks like.

`select_frames` returns that run as a [first, stop) range of the tracks' frames and why
the other frames were left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pose2d.tracks import Tracks

CUT_RATIO = 3.0  # a frame difference this many times the clip's median is a cut
CUT_MIN = 8.0  # and at least this (mean absolute difference of 0-255 values)
BODY = ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_knee",
        "right_knee", "left_ankle", "right_ankle", "left_elbow", "right_elbow")  # fmt: skip


@dataclass(frozen=True)
class Selection:
    first: int
    stop: int  # exclusive
    left_out: dict[str, int] = field(default_factory=dict)  # reason -> frames

    @property
    def frames(self) -> int:
        return self.stop - self.first


class FrameDifferences:
    """Fed the frames of a video one by one (`add`), its shot cuts (`cuts`): the mean
    absolute difference of each 64x64 grey frame from the previous one."""

    def __init__(self) -> None:
        self.diffs: list[float] = []
        self._previous: np.ndarray | None = None

    def add(self, bgr: np.ndarray) -> None:
        import cv2

        # Every step-th pixel first (at least 128 a side): the 64x64 area average hides the
        # difference (the sample's median difference 2.47 either way), at a fifth of the
        # cost (0.18 against 0.85 ms a 720p frame; more on larger frames).
        step = max(1, min(bgr.shape[:2]) // 128)
        grey = cv2.resize(cv2.cvtColor(bgr[::step, ::step], cv2.COLOR_BGR2GRAY), (64, 64),
                          interpolation=cv2.INTER_AREA).astype(np.float32)  # fmt: skip
        previous, self._previous = self._previous, grey
        self.diffs.append(0.0 if previous is None else float(np.abs(grey - previous).mean()))

    def cuts(self) -> list[int]:
        return cuts_from_differences(np.asarray(self.diffs))


def shot_cuts(video: Path, max_seconds: float | None = None) -> list[int]:
    """Frames that start a new shot (FrameDifferences), from one more decode of the video;
    `track_video(each_frame=FrameDifferences().add)` gets them from its own decode."""
    from pose2d.video import DEFAULT_MAX_SECONDS, frames, probe

    differences = FrameDifferences()
    limit = DEFAULT_MAX_SECONDS if max_seconds is None else max_seconds
    for _, bgr in frames(probe(Path(video), max_seconds=limit), max_seconds=limit):
        differences.add(bgr)
    return differences.cuts()


def cuts_from_differences(diffs: np.ndarray) -> list[int]:
    """Frames i whose difference to frame i-1 (diffs[i]; diffs[0] unused) marks a cut."""
    if len(diffs) < 3:
        return []
    typical = float(np.median(diffs[1:]))
    threshold = max(CUT_MIN, CUT_RATIO * typical)
    return [int(i) for i in np.flatnonzero(diffs > threshold) if i > 0]


def _body(tracks: Tracks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame: body centre (T, 2), torso length (T,), mean body keypoint confidence (T,)."""
    names = [n for n in BODY if n in tracks.joints]
    kp = np.stack([tracks.joint(n) for n in names], axis=1).astype(np.float64)
    conf = np.nan_to_num(kp[..., 2], nan=0.0).mean(axis=1)
    pick = lambda n: kp[:, names.index(n), :2]  # noqa: E731
    shoulders = 0.5 * (pick("left_shoulder") + pick("right_shoulder"))
    hips = 0.5 * (pick("left_hip") + pick("right_hip"))
    return 0.5 * (shoulders + hips), np.linalg.norm(shoulders - hips, axis=1), conf


def select_frames(
    tracks: Tracks,
    cuts: list[int] | tuple[int, ...] = (),
    min_confidence: float = 0.5,
    max_jump: float = 0.5,
    max_resize: float = 1.3,
) -> Selection:
    """The longest run of frames of one shot, one person, confidently seen (module doc)."""
    n = len(tracks)
    if n == 0:
        return Selection(0, 0)
    centre, torso, conf = _body(tracks)
    found = tracks.person_found & tracks.has_data
    good = found & (conf >= min_confidence)
    reasons = {
        "no person": int(np.count_nonzero(~found)),
        "low confidence": int(np.count_nonzero(found & ~good)),
    }
    breaks = np.zeros(n, bool)  # a run cannot continue from frame i-1 into frame i
    for c in cuts:
        if 0 < c < n:
            breaks[c] = True
    scale = float(np.nanmedian(torso[good])) if good.any() else 1.0
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1) / max(scale, 1e-6)
    ratio = torso[1:] / np.maximum(torso[:-1], 1e-6)
    jump = (step > max_jump) | (ratio > max_resize) | (ratio < 1 / max_resize)
    breaks[1:] |= np.nan_to_num(jump, nan=False).astype(bool)
    best, start = (0, 0), None
    for i in range(n + 1):
        if i < n and good[i] and start is not None and not breaks[i]:
            continue
        if start is not None and i - start > best[1] - best[0]:
            best = (start, i)
        start = i if i < n and good[i] else None
    first, stop = best
    outside = np.ones(n, bool)
    outside[first:stop] = False
    reasons["other shot or person"] = int(np.count_nonzero(outside & good))
    return Selection(first, stop, {k: v for k, v in reasons.items() if v})
