"""Keypoint models behind one small interface, and the bundled BlazePose ONNX adapter.

A model adapter takes an upright square crop and returns keypoints in crop pixels, a
pose score, and two anchor points (hip centre, a point above the head) from which the
tracker builds the next frame's region. Another ONNX model (RTMPose SimCC, YOLO-pose)
is one more class with the same three members plus its joint-name table.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from pose2d.errors import VideoError
from pose2d.joints import BLAZEPOSE_33

MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_VARIANT = "full"


@dataclass(frozen=True)
class Prediction:
    """One crop's result: keypoints (N, 3) x, y in crop pixels + confidence, and anchors."""

    keypoints: np.ndarray
    score: float
    centre: np.ndarray  # (2,) crop pixels: where the next region is centred
    top: np.ndarray  # (2,) crop pixels: centre-to-top gives the next region's size and roll


class KeypointModel(Protocol):
    name: str
    joints: tuple[str, ...]
    input_size: int

    def predict(self, crop_rgb: np.ndarray) -> Prediction:
        """crop_rgb: uint8 (input_size, input_size, 3) RGB."""
        ...


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def default_threads() -> int:
    return max(1, min(4, os.cpu_count() or 1))


class BlazePose:
    """MediaPipe BlazePose landmark model (lite / full / heavy) converted to ONNX."""

    joints = BLAZEPOSE_33
    input_size = 256

    def __init__(self, variant: str = DEFAULT_VARIANT, threads: int | None = None,
                 model_path: str | Path | None = None):
        import onnxruntime as ort

        path = Path(model_path) if model_path else MODELS_DIR / f"blazepose_{variant}.onnx"
        if not path.exists():
            raise VideoError(f"no BlazePose model {variant!r} at {path}")
        self.name = f"blazepose_{variant}"
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads or default_threads()
        options.inter_op_num_threads = 1
        # Spinning workers steal the cores the decode thread and other processes need; on a
        # shared 2-core box that made inference 2x slower when the machine was busy.
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self._session = ort.InferenceSession(
            str(path), options, providers=["CPUExecutionProvider"]
        )
        self._input = self._session.get_inputs()[0].name

    def predict(self, crop_rgb: np.ndarray) -> Prediction:
        tensor = (crop_rgb.astype(np.float32) * (1.0 / 255.0))[None]
        landmarks, score = self._session.run(["Identity", "Identity_1"], {self._input: tensor})
        points = landmarks.reshape(-1, 5)  # 39 x (x, y, z, visibility, presence)
        confidence = _sigmoid(points[:33, 3])
        keypoints = np.column_stack([points[:33, :2], confidence]).astype(np.float32)
        # Points 33 and 34 are BlazePose's alignment pair: hip centre, top of the body circle.
        return Prediction(keypoints, float(np.ravel(score)[0]), points[33, :2], points[34, :2])
