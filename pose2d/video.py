"""Video input: probing with limits, and frame decoding on a background thread.

OpenCV's FFmpeg backend reads mp4, mov, avi, webm and mkv, applies rotation metadata
(CAP_PROP_ORIENTATION_AUTO) and reports each frame's timestamp, so variable frame rates
keep their real timing.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pose2d.errors import VideoError

DEFAULT_MAX_SECONDS = 60.0
DEFAULT_MAX_SIDE = 3840  # 4K UHD
DEFAULT_MAX_PIXELS = 3840 * 2160  # per frame: decoding and the detector scale with it
TRUNCATED_FRACTION = 0.9  # fewer decoded frames than this share of the header's count


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float
    width: int
    height: int
    frame_count: int  # from the container header; may be an estimate
    rotation: int  # degrees of rotation metadata, applied while decoding

    @property
    def duration(self) -> float:
        return self.frame_count / self.fps


def _open(path: Path) -> cv2.VideoCapture:
    if not path.exists():
        raise VideoError(f"no such file: {path}")
    if path.is_dir():
        raise VideoError(f"is a folder, not a video: {path}")
    # A failed open becomes a VideoError; OpenCV need not also print a warning.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not capture.isOpened():
        raise VideoError(f"not a video, or unreadable or truncated: {path.name}")
    capture.set(cv2.CAP_PROP_ORIENTATION_AUTO, 1)
    return capture


def probe(
    path: str | Path,
    max_seconds: float = DEFAULT_MAX_SECONDS,
    max_side: int = DEFAULT_MAX_SIDE,
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> VideoInfo:
    """Read the header and enforce the limits; raises VideoError."""
    path = Path(path)
    capture = _open(path)
    try:
        fps = capture.get(cv2.CAP_PROP_FPS)
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        count = int(max(0, capture.get(cv2.CAP_PROP_FRAME_COUNT)))
        rotation = int(capture.get(cv2.CAP_PROP_ORIENTATION_META) or 0)
    finally:
        capture.release()
    if width <= 0 or height <= 0:
        raise VideoError(f"not a video (no picture stream): {path.name}")
    if not np.isfinite(fps) or fps <= 0:
        raise VideoError(f"video has no frame rate: {path.name}")
    if max(width, height) > max_side:
        raise VideoError(f"resolution {width}x{height} is over the limit of {max_side} pixels")
    if width * height > max_pixels:
        raise VideoError(
            f"resolution {width}x{height} is {width * height} pixels a frame, over the limit "
            f"of {max_pixels}"
        )
    info = VideoInfo(path, float(fps), width, height, count, rotation % 360)
    if info.duration > max_seconds + 1e-6:
        raise VideoError(
            f"video is {info.duration:.1f} s long, over the limit of {max_seconds:g} s"
        )
    if count == 0:
        raise VideoError(f"video has no frames: {path.name}")
    return info


def frames(
    info: VideoInfo, max_seconds: float = DEFAULT_MAX_SECONDS, prefetch: int = 8
) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (timestamp s, BGR frame) for every frame, decoded ahead on a worker thread.

    Raises VideoError when nothing decodes, when far fewer frames decode than the header
    promised (truncated file), or when timestamps pass `max_seconds`.
    """
    buffer: queue.Queue = queue.Queue(maxsize=prefetch)
    stop = threading.Event()
    end = object()

    def decode() -> None:
        capture = _open(info.path)
        try:
            while not stop.is_set():
                ok, frame = capture.read()
                if not ok:
                    break
                buffer.put((capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0, frame))
        finally:
            capture.release()
            buffer.put(end)

    worker = threading.Thread(target=decode, name="pose2d-decode", daemon=True)
    worker.start()
    count, last_time = 0, -np.inf
    try:
        while (item := buffer.get()) is not end:
            stamp, frame = item
            # Container timestamps can be missing or repeat; fall back to the nominal rate.
            timestamp = stamp if np.isfinite(stamp) and stamp > last_time else count / info.fps
            if timestamp > max_seconds + 1.0 / info.fps:
                raise VideoError(f"video is longer than the limit of {max_seconds:g} s")
            last_time = timestamp
            count += 1
            yield timestamp, frame
    finally:
        stop.set()
        while worker.is_alive():  # unblock a worker waiting on a full buffer
            try:
                buffer.get_nowait()
            except queue.Empty:
                worker.join(0.01)
    if count == 0:
        raise VideoError(f"no frame of {info.path.name} could be decoded")
    if count < TRUNCATED_FRACTION * info.frame_count:
        raise VideoError(
            f"video is truncated: {count} of {info.frame_count} frames could be decoded"
        )
