"""`Tracks`: per-frame 2D keypoints of one person, the one object every pose2d source produces."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pose2d.errors import VideoError


@dataclass(frozen=True)
class Tracks:
    """2D keypoints of one person, one row per source frame.

    Attributes:
        fps: nominal source frame rate.
        width, height: source frame size in pixels (after rotation metadata is applied).
        model: what produced the keypoints ("blazepose_full_int8", "openpose_body25", ...).
        joints: keypoint names, e.g. the 33 BlazePose names (which include COCO-17's).
        keypoints: float32 (T, len(joints), 3): x, y in source pixels and confidence in
            [0, 1]; a frame without data is all NaN; a joint another detector did not find
            (OpenPose's 0, 0, 0) has NaN x, y and confidence 0.
        person_found: bool (T,): the detector saw the person in that frame.
        interpolated: bool (T,): the frame's keypoints fill a short gap (low confidence).
        times: float64 (T,): frame timestamps in seconds (variable frame rates keep theirs).
    """

    fps: float
    width: int
    height: int
    model: str
    joints: tuple[str, ...]
    keypoints: np.ndarray
    person_found: np.ndarray
    interpolated: np.ndarray
    times: np.ndarray

    def __len__(self) -> int:
        return len(self.keypoints)

    @property
    def has_data(self) -> np.ndarray:
        """bool (T,): the frame has keypoints (found or interpolated)."""
        return np.isfinite(self.keypoints[:, :, 2]).all(axis=1)

    def joint(self, name: str) -> np.ndarray:
        """(T, 3) x, y, confidence of one named keypoint."""
        return self.keypoints[:, self.joints.index(name)]

    def select(self, frames: slice | np.ndarray) -> Tracks:
        return replace(
            self,
            keypoints=self.keypoints[frames],
            person_found=self.person_found[frames],
            interpolated=self.interpolated[frames],
            times=self.times[frames],
        )

    def longest_segment(self) -> Tracks:
        """The longest run of consecutive frames with data (empty if there is none)."""
        best_start, best_length, start = 0, 0, None
        for i, present in enumerate([*self.has_data, False]):
            if present and start is None:
                start = i
            elif not present and start is not None:
                if i - start > best_length:
                    best_start, best_length = start, i - start
                start = None
        return self.select(slice(best_start, best_start + best_length))

    def resampled(self, fps: float) -> Tracks:
        """Linear resampling by timestamp to `fps`; a sample next to a missing frame is missing."""
        if len(self) < 2:
            return replace(self, fps=fps)
        times = self.times[0] + np.arange(0.0, self.times[-1] - self.times[0] + 1e-9, 1.0 / fps)
        left = np.clip(np.searchsorted(self.times, times, side="right") - 1, 0, len(self) - 2)
        span = self.times[left + 1] - self.times[left]
        weight = np.clip((times - self.times[left]) / span, 0.0, 1.0)[:, None, None]
        a, b = self.keypoints[left], self.keypoints[left + 1]
        # Where the weight is 0 or 1 take the frame itself, so a missing neighbour is not needed.
        blend = (1 - weight) * a + weight * b
        keypoints = np.where(weight == 0, a, np.where(weight == 1, b, blend))
        exact_left = weight[:, 0, 0] == 0
        exact_right = weight[:, 0, 0] == 1

        def both(flags: np.ndarray, combine) -> np.ndarray:
            pair = combine(flags[left], flags[left + 1])
            return np.where(exact_left, flags[left], np.where(exact_right, flags[left + 1], pair))

        return replace(
            self,
            fps=fps,
            keypoints=keypoints.astype(np.float32),
            person_found=both(self.person_found, np.logical_and),
            interpolated=both(self.interpolated, np.logical_or),
            times=times,
        )

    # --- JSON -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        # JSON has no NaN: a missing joint is written as OpenPose does, (0, 0, 0).
        written = np.round(np.nan_to_num(self.keypoints.astype(np.float64), nan=0.0), 3)
        frames = [
            frame.tolist() if present else None
            for frame, present in zip(written, self.has_data, strict=True)
        ]
        return {
            "fps": self.fps,
            "width": self.width,
            "height": self.height,
            "model": self.model,
            "joints": list(self.joints),
            "frames": frames,
            "person_found": self.person_found.tolist(),
            "interpolated": self.interpolated.tolist(),
            "times": np.round(self.times, 6).tolist(),
        }

    def to_json(self) -> str:
        """The documented tracks JSON: one entry per source frame, null where no person."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_dict(cls, data: dict) -> Tracks:
        try:
            joints = tuple(data["joints"])
            frames = data["frames"]
            nan_frame = np.full((len(joints), 3), np.nan)
            keypoints = np.array(
                [
                    nan_frame if f is None else np.asarray(f, float).reshape(len(joints), 3)
                    for f in frames
                ],
                np.float32,
            ).reshape(len(frames), len(joints), 3)
            absent = (keypoints == 0).all(axis=2)
            keypoints[absent, :2] = np.nan
            fps = float(data["fps"])
            count = len(frames)
            return cls(
                fps=fps,
                width=int(data["width"]),
                height=int(data["height"]),
                model=str(data.get("model", "unknown")),
                joints=joints,
                keypoints=keypoints,
                person_found=np.array(
                    data.get("person_found", [f is not None for f in frames]), bool
                ).reshape(count),
                interpolated=np.array(data.get("interpolated", [False] * count), bool).reshape(
                    count
                ),
                times=np.array(data.get("times", np.arange(count) / fps), float).reshape(count),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise VideoError(f"not a tracks JSON document: {exc}") from exc

    @classmethod
    def from_json(cls, text: str) -> Tracks:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise VideoError(f"tracks JSON does not parse: {exc}") from exc
        if not isinstance(data, dict):
            raise VideoError("tracks JSON must be an object")
        return cls.from_dict(data)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> Tracks:
        return cls.from_json(Path(path).read_text())
