"""The interface every keypoint model adapter implements (pose2d/keypoint_models.py lists them).

A model adapter takes an upright square crop and returns keypoints in crop pixels, a
pose score, and two anchor points (hip centre, a point above the head) from which the
tracker builds the next frame's region. Another ONNX model (RTMPose SimCC, YOLO-pose)
is one more adapter file with the same members plus its joint-name table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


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
