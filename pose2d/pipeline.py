"""Video -> Tracks: decode, locate the person, track a rotated region, run the keypoint model.

Per frame the region comes from the previous frame's anchor points; when the pose score
drops below `min_score` the person is located again, first near where they were last
seen (so one of several people is followed consistently), then on the whole letterboxed
frame, refining that guess with a second pass on the region it gives.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from pose2d.detector import DEFAULT_VARIANT, BlazePose, KeypointModel, Prediction
from pose2d.errors import VideoError
from pose2d.filters import fill_gaps, gaussian_smooth, one_euro_smooth
from pose2d.roi import Roi, map_points
from pose2d.tracks import Tracks
from pose2d.video import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SIDE, frames, probe

MIN_SCORE = 0.5
SEARCH_GROWTH = 1.6  # how much the last region grows when searching near it
SMOOTHING = ("gaussian", "one_euro", "none")


class RoiTracker:
    """Follows one person from frame to frame; `step` returns (K, 3) source keypoints or None."""

    def __init__(self, model: KeypointModel, width: int, height: int, min_score: float = MIN_SCORE):
        self.model = model
        self.min_score = min_score
        self.whole_frame = Roi.whole_frame(width, height)
        self.roi: Roi | None = None  # region for the next frame
        self.last_seen: Roi | None = None

    def _run(self, bgr: np.ndarray, roi: Roi) -> tuple[Prediction, np.ndarray]:
        crop, to_source = roi.crop(bgr, self.model.input_size)
        return self.model.predict(cv2.cvtColor(crop, cv2.COLOR_BGR2RGB)), to_source

    def _next_roi(self, prediction: Prediction, to_source: np.ndarray) -> Roi:
        anchors = map_points(np.stack([prediction.centre, prediction.top]), to_source)
        return Roi.from_anchors(anchors[0], anchors[1])

    def _locate(self, bgr: np.ndarray) -> tuple[Prediction, np.ndarray] | None:
        candidates = [self.whole_frame]
        if self.last_seen is not None:
            near = replace(self.last_seen, side=self.last_seen.side * SEARCH_GROWTH)
            candidates.insert(0, near)
        for roi in candidates:
            prediction, to_source = self._run(bgr, roi)
            if prediction.score >= self.min_score:
                # A coarse region gives a coarse pose: run again on the region it implies.
                refined = self._run(bgr, self._next_roi(prediction, to_source))
                return refined if refined[0].score >= self.min_score else (prediction, to_source)
        return None

    def step(self, bgr: np.ndarray) -> np.ndarray | None:
        """Track one BGR frame; only the small crop is converted to RGB for the model."""
        result = None
        if self.roi is not None:
            result = self._run(bgr, self.roi)
            if result[0].score < self.min_score:
                result = None
        if result is None:
            result = self._locate(bgr)
        if result is None:
            self.roi = None
            return None
        prediction, to_source = result
        self.roi = self.last_seen = self._next_roi(prediction, to_source)
        points = map_points(prediction.keypoints[:, :2].astype(np.float64), to_source)
        return np.column_stack([points, prediction.keypoints[:, 2]]).astype(np.float32)


def track_video(
    path: str | Path,
    *,
    variant: str = DEFAULT_VARIANT,
    model: KeypointModel | None = None,
    max_seconds: float = DEFAULT_MAX_SECONDS,
    max_side: int = DEFAULT_MAX_SIDE,
    smoothing: str = "gaussian",
    sigma: float = 2.0,
    max_gap_seconds: float = 0.5,
    min_score: float = MIN_SCORE,
    threads: int | None = None,
) -> Tracks:
    """2D keypoints of the main person in a video, one row per decoded frame.

    Args:
        path: an mp4, mov, avi, webm or mkv file (rotation metadata is applied).
        variant: bundled BlazePose variant, "full" (default) or "lite"; ignored with `model`.
        model: any KeypointModel adapter, instead of the bundled BlazePose.
        max_seconds, max_side: limits on duration and on the longer frame side.
        smoothing: "gaussian" (sigma in frames, as the paper's authors did), "one_euro" or "none".
        max_gap_seconds: gaps without a person up to this long are interpolated (flagged, low
            confidence); longer gaps stay empty and end the track.
        min_score: pose score under which a frame counts as "no person".
        threads: onnxruntime threads (default: the CPU count, at most 4).

    Returns:
        Tracks in source pixels at the source frame rate.

    Raises:
        VideoError: not a video, unreadable or truncated, no frames, over a limit, or no
            person in any frame.
    """
    if smoothing not in SMOOTHING:
        raise ValueError(f"smoothing must be one of {SMOOTHING}")
    info = probe(path, max_seconds=max_seconds, max_side=max_side)
    model = model or BlazePose(variant, threads=threads)
    tracker = None
    times, rows = [], []
    for timestamp, frame in frames(info, max_seconds=max_seconds):
        if tracker is None:  # the decoded (rotated) size, not the header's
            height, width = frame.shape[:2]
            tracker = RoiTracker(model, width, height, min_score)
        times.append(timestamp)
        rows.append(tracker.step(frame))
    found = np.array([row is not None for row in rows])
    if not found.any():
        raise VideoError(f"no person found in any frame of {Path(path).name}")
    missing = np.full((len(model.joints), 3), np.nan, np.float32)
    keypoints = np.stack([missing if row is None else row for row in rows])
    times = np.asarray(times)
    keypoints, interpolated = fill_gaps(keypoints, int(round(max_gap_seconds * info.fps)))
    if smoothing == "gaussian":
        keypoints = gaussian_smooth(keypoints, sigma)
    elif smoothing == "one_euro":
        keypoints = one_euro_smooth(keypoints, times)
    return Tracks(
        fps=info.fps, width=width, height=height, model=model.name, joints=model.joints,
        keypoints=keypoints, person_found=found, interpolated=interpolated, times=times,
    )
