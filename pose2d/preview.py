"""A preview video: the tracked skeleton drawn over the source frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pose2d.errors import VideoError
from pose2d.joints import SKELETON_EDGES
from pose2d.tracks import Tracks
from pose2d.video import DEFAULT_MAX_SECONDS, frames, probe

FOUND_COLOUR = (0, 220, 255)  # BGR amber
INTERPOLATED_COLOUR = (160, 160, 160)
MIN_DRAWN_CONFIDENCE = 0.05


def draw_skeleton(
    frame: np.ndarray, points: np.ndarray, joints: tuple[str, ...], colour: tuple[int, int, int]
) -> None:
    """Draw bones and joints of one frame's (K, 3) keypoints onto `frame` in place."""
    thickness = max(2, round(max(frame.shape[:2]) / 300))
    index = {name: i for i, name in enumerate(joints)}
    visible = np.isfinite(points[:, 0]) & (points[:, 2] >= MIN_DRAWN_CONFIDENCE)
    for a, b in SKELETON_EDGES:
        if a in index and b in index and visible[index[a]] and visible[index[b]]:
            start = tuple(np.round(points[index[a], :2]).astype(int))
            end = tuple(np.round(points[index[b], :2]).astype(int))
            cv2.line(frame, start, end, colour, thickness, cv2.LINE_AA)
    for x, y, _ in points[visible]:
        cv2.circle(frame, (round(x), round(y)), thickness + 1, (255, 255, 255), -1, cv2.LINE_AA)


def write_preview(
    video: str | Path, tracks: Tracks, out: str | Path, max_seconds: float = DEFAULT_MAX_SECONDS
) -> int:
    """Write `out` (mp4) with the skeleton over every frame; returns the frames written."""
    info = probe(video, max_seconds=max_seconds)
    writer = None
    written = 0
    try:
        for i, (_, frame) in enumerate(frames(info, max_seconds=max_seconds)):
            if writer is None:
                size = (frame.shape[1], frame.shape[0])
                writer = cv2.VideoWriter(str(out), cv2.VideoWriter.fourcc(*"mp4v"), info.fps, size)
                if not writer.isOpened():
                    raise VideoError(f"cannot write a preview video to {out}")
            if i < len(tracks) and tracks.has_data[i]:
                colour = INTERPOLATED_COLOUR if tracks.interpolated[i] else FOUND_COLOUR
                draw_skeleton(frame, tracks.keypoints[i], tracks.joints, colour)
            else:
                cv2.putText(
                    frame,
                    "no person",
                    (20, 40),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    1.0,
                    (0, 0, 255),
                    2,
                    cv2.LINE_AA,
                )
            writer.write(frame)
            written += 1
    finally:
        if writer is not None:
            writer.release()
    return written
