"""Video -> Tracks: decode, locate the person, track a rotated region, run the keypoint model.

At the start a person detector (pose2d.people) picks the largest, most central person and
the landmark model runs on that box's crop. Per frame the region comes from the previous
frame's anchor points; when the pose score drops below `min_score` the person is located
again: near where they were last seen, then the detector's box nearest that position, then
the whole letterboxed frame; each guess is refined with a second pass on the region it gives.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from motion.gaps import fill_gaps as fill_gaps_linear
from pose2d.blazepose import DEFAULT_VARIANT, BlazePose
from pose2d.detector import KeypointModel, Prediction
from pose2d.errors import VideoError
from pose2d.filters import fill_gaps, gaussian_smooth, one_euro_smooth
from pose2d.people import (
    HogPeopleDetector,
    NoPeopleDetector,
    PersonDetector,
    main_person_order,
    nearest_order,
)
from pose2d.roi import Roi, map_points
from pose2d.tracks import Tracks
from pose2d.video import DEFAULT_MAX_PIXELS, DEFAULT_MAX_SECONDS, DEFAULT_MAX_SIDE, frames, probe

MIN_SCORE = 0.5
SEARCH_GROWTH = 1.6  # how much the last region grows when searching near it
MAX_JUMP = 0.4  # a re-located person must be within this many last-region sides of it
REDETECT_EVERY = 8  # while the person is lost, the person detector runs every this many frames
SMOOTHING = ("gaussian", "one_euro", "none")
# Keypoint-model runs a second by default while the person is tracked (track_video
# keyframe_every): a walk's limbs move smoothly at this rate, the frames between interpolate.
KEYFRAME_RATE = 12.0
MAX_KEYFRAME_EVERY = 5  # the frames held between two keyframes, and interpolated, at most


class RoiTracker:
    """Follows one person from frame to frame; `step` returns (K, 3) source keypoints or None.

    Start: the person detector's boxes, largest and most central first, each tried with
    the landmark model on its crop; the whole letterboxed frame if none gives a pose.
    Lost (pose score under `min_score`): first the grown last region, then the detector's
    boxes nearest the last position, then the whole frame; a pose found farther than
    MAX_JUMP last-region sides away is not taken (it is someone else) until the person has
    been missing for more than `patience` frames, after which the start rule applies again.
    """

    def __init__(
        self,
        model: KeypointModel,
        width: int,
        height: int,
        min_score: float = MIN_SCORE,
        people: PersonDetector | None = None,
        patience: int = 12,
    ):
        self.model = model
        self.min_score = min_score
        self.people = people if people is not None else NoPeopleDetector()
        self.patience = patience
        self.width, self.height = width, height
        self.whole_frame = Roi.whole_frame(width, height)
        self.roi: Roi | None = None  # region for the next frame
        self.last_seen: Roi | None = None
        self.missing = 0  # frames since the person was last seen

    def _run(self, bgr: np.ndarray, roi: Roi) -> tuple[Prediction, np.ndarray]:
        crop, to_source = roi.crop(bgr, self.model.input_size)
        return self.model.predict(cv2.cvtColor(crop, cv2.COLOR_BGR2RGB)), to_source

    def _next_roi(self, prediction: Prediction, to_source: np.ndarray) -> Roi:
        anchors = map_points(np.stack([prediction.centre, prediction.top]), to_source)
        return Roi.from_anchors(anchors[0], anchors[1])

    def _candidates(self, bgr: np.ndarray) -> Iterator[Roi]:
        """Regions to try, cheapest and likeliest first; the detector runs only if reached."""
        detect = self.missing % REDETECT_EVERY == 0  # never on every frame of a long gap
        if self.last_seen is None:
            if detect:
                boxes = main_person_order(self.people.detect(bgr), self.width, self.height)
                yield from (box.roi() for box in boxes)
        else:
            yield replace(self.last_seen, side=self.last_seen.side * SEARCH_GROWTH)
            if detect:
                last = np.array([self.last_seen.cx, self.last_seen.cy])
                yield from (box.roi() for box in nearest_order(self.people.detect(bgr), last))
        yield self.whole_frame

    def _is_near(self, roi: Roi) -> bool:
        if self.last_seen is None:
            return True
        jump = np.hypot(roi.cx - self.last_seen.cx, roi.cy - self.last_seen.cy)
        return jump <= MAX_JUMP * self.last_seen.side

    def _locate(self, bgr: np.ndarray) -> tuple[Prediction, np.ndarray] | None:
        for roi in self._candidates(bgr):
            prediction, to_source = self._run(bgr, roi)
            if prediction.score < self.min_score:
                continue
            # A coarse region gives a coarse pose: run again on the region it implies.
            refined = self._run(bgr, self._next_roi(prediction, to_source))
            result = refined if refined[0].score >= self.min_score else (prediction, to_source)
            if self._is_near(self._next_roi(*result)):
                return result
        return None

    def follow(self, bgr: np.ndarray) -> np.ndarray | None:
        """The keypoints in the tracked region if the person is still there; else None, and
        the tracker is as it was (step then searches)."""
        if self.roi is None:
            return None
        result = self._run(bgr, self.roi)
        return self._accept(result) if result[0].score >= self.min_score else None

    def step(self, bgr: np.ndarray) -> np.ndarray | None:
        """Track one BGR frame; only the small crop is converted to RGB for the model."""
        points = self.follow(bgr)
        if points is not None:
            return points
        if self.missing > self.patience:
            self.last_seen = None  # gone too long: choose the main person afresh
        result = self._locate(bgr)
        if result is None:
            self.roi = None
            self.missing += 1
            return None
        return self._accept(result)

    def _accept(self, result: tuple[Prediction, np.ndarray]) -> np.ndarray:
        prediction, to_source = result
        self.roi = self.last_seen = self._next_roi(prediction, to_source)
        self.missing = 0
        points = map_points(prediction.keypoints[:, :2].astype(np.float64), to_source)
        return np.column_stack([points, prediction.keypoints[:, 2]]).astype(np.float32)


CHECKPOINT_FRAMES = 16  # about half a second of CPU between cancellation checks


def track_video(
    path: str | Path,
    *,
    variant: str = DEFAULT_VARIANT,
    model: KeypointModel | None = None,
    max_seconds: float = DEFAULT_MAX_SECONDS,
    max_side: int = DEFAULT_MAX_SIDE,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    checkpoint: Callable[[], None] | None = None,
    smoothing: str = "gaussian",
    sigma: float = 2.0,
    max_gap_seconds: float = 0.5,
    min_score: float = MIN_SCORE,
    threads: int | None = None,
    people: PersonDetector | None = None,
    each_frame: Callable[[np.ndarray], None] | None = None,
    keyframe_every: int | None = None,
) -> Tracks:
    """2D keypoints of the main person in a video, one row per decoded frame.

    Args:
        path: an mp4, mov, avi, webm or mkv file (rotation metadata is applied).
        variant: bundled BlazePose variant, "full_int8" (8-bit), "full" (full precision) or
            "lite"; default blazepose.DEFAULT_VARIANT (full_int8 on CPUs with VNNI, else
            full); ignored with `model`.
        model: any KeypointModel adapter, instead of the bundled BlazePose.
        max_seconds, max_side, max_pixels: limits on duration, on the longer frame side and
            on the pixels of a frame.
        checkpoint: called every CHECKPOINT_FRAMES frames; whatever it raises (a cancelled
            request) stops the tracking there.
        smoothing: "gaussian" (sigma in frames, as the paper's authors did), "one_euro" or "none".
        max_gap_seconds: gaps without a person up to this long are interpolated (flagged, low
            confidence); longer gaps stay empty and end the track.
        min_score: pose score under which a frame counts as "no person".
        threads: onnxruntime threads (default: the CPU count, at most 4).
        people: the person detector used at the start and on re-location (default: OpenCV's
            HOG people detector; `NoPeopleDetector()` leaves it to the landmark model).
        each_frame: called with every decoded BGR frame, in order (e.g.
            `pose2d.selection.FrameDifferences().add`: shot cuts without a second decode).
        keyframe_every: while the person is tracked, the keypoint model runs on every this
            many frames and the frames between take keypoints interpolated linearly from
            the frames on either side (1: every frame). Lost, it runs on every frame.
            Default: the model about KEYFRAME_RATE times a second (2 at 24-30 fps, at most
            MAX_KEYFRAME_EVERY): 0.64x the CPU a frame on the sample clip at PCK@0.2 within
            0.01 of every frame (docs/pose2d.md).

    Returns:
        Tracks in source pixels at the source frame rate.

    Raises:
        VideoError: not a video, unreadable or truncated, no frames, over a limit, or no
            person in any frame.
    """
    if smoothing not in SMOOTHING:
        raise ValueError(f"smoothing must be one of {SMOOTHING}")
    info = probe(path, max_seconds=max_seconds, max_side=max_side, max_pixels=max_pixels)
    if keyframe_every is not None and not 1 <= keyframe_every <= MAX_KEYFRAME_EVERY:
        raise ValueError(f"keyframe_every must be 1-{MAX_KEYFRAME_EVERY}, got {keyframe_every}")
    model = model or BlazePose(variant, threads=threads)
    people = people if people is not None else HogPeopleDetector()
    max_gap = int(round(max_gap_seconds * info.fps))
    if keyframe_every is None:
        # (a header's frame rate can be wrong: never more than MAX_KEYFRAME_EVERY)
        keyframe_every = min(MAX_KEYFRAME_EVERY, max(1, int(round(info.fps / KEYFRAME_RATE))))
    tracker = None
    stamps: list[float] = []
    rows: list[np.ndarray | None] = []
    held: list[tuple[int, np.ndarray]] = []  # (row, frame) skipped since the last keyframe
    skipped: list[int] = []  # rows that take keypoints interpolated between keyframes
    for timestamp, frame in frames(info, max_seconds=max_seconds):
        if tracker is None:  # the decoded (rotated) size, not the header's
            height, width = frame.shape[:2]
            tracker = RoiTracker(model, width, height, min_score, people, patience=max_gap)
        if checkpoint is not None and len(rows) % CHECKPOINT_FRAMES == 0:
            checkpoint()
        if each_frame is not None:
            each_frame(frame)
        stamps.append(timestamp)
        if len(rows) % keyframe_every != 0 and tracker.roi is not None:
            held.append((len(rows), frame))  # a frame between keyframes: skipped for now
            rows.append(None)
            continue
        points = None
        if held:
            points = tracker.follow(frame)
            if points is None:
                # Lost by this keyframe: the frames skipped since the last one get the model
                # after all (the person may have gone at any of them), then this one is
                # searched as any frame is.
                for row, skipped_frame in held:
                    rows[row] = tracker.step(skipped_frame)
            else:
                skipped.extend(row for row, _ in held)
            held.clear()
        rows.append(points if points is not None else tracker.step(frame))
    skipped.extend(row for row, _ in held)  # after the last keyframe
    missing = np.full((len(model.joints), 3), np.nan, np.float32)
    keypoints = np.stack([missing if row is None else row for row in rows])
    if skipped:  # between two tracked keyframes; after the last one, held
        between = np.zeros(len(rows), bool)
        between[skipped] = True
        keypoints, _ = fill_gaps_linear(keypoints, ~between, hold_ends=True)
    found = np.asarray(np.isfinite(keypoints[:, :, 0]).all(axis=1))  # (T,): a typed array
    if not found.any():
        raise VideoError(f"no person found in any frame of {Path(path).name}")
    times = np.asarray(stamps)
    keypoints, interpolated = fill_gaps(keypoints, max_gap)
    if smoothing == "gaussian":
        keypoints = gaussian_smooth(keypoints, sigma)
    elif smoothing == "one_euro":
        keypoints = one_euro_smooth(keypoints, times)
    return Tracks(
        fps=info.fps,
        width=width,
        height=height,
        model=model.name,
        joints=model.joints,
        keypoints=keypoints,
        person_found=found,
        interpolated=interpolated,
        times=times,
    )
