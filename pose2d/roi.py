"""Rotated square regions of interest and the affine maps between a crop and the source frame."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Roi:
    """A square region: centre and side in source pixels, rotation in radians.

    `angle` turns the crop's "up" into the source direction from the centre to the head,
    so the person always stands upright in the crop whatever the camera roll.
    """

    cx: float
    cy: float
    side: float
    angle: float = 0.0

    @classmethod
    def whole_frame(cls, width: int, height: int) -> Roi:
        """The letterboxed whole frame: a square around it, no rotation."""
        return cls(width / 2, height / 2, float(max(width, height)))

    @classmethod
    def from_anchors(cls, centre: np.ndarray, top: np.ndarray, scale: float = 1.25) -> Roi:
        """BlazePose's alignment rule: centre at the hips, side 2*|top - centre| * scale."""
        dx, dy = top[0] - centre[0], top[1] - centre[1]
        radius = float(np.hypot(dx, dy))
        # Crop "up" is (0, -1); rotating it by angle must give the hips-to-head direction.
        angle = float(np.arctan2(dy, dx) + np.pi / 2)
        return cls(float(centre[0]), float(centre[1]), 2 * radius * scale, angle)

    def crop_to_source(self, size: int) -> np.ndarray:
        """2x3 affine matrix taking crop pixels (size x size) to source pixels."""
        scale = self.side / size
        c, s = np.cos(self.angle) * scale, np.sin(self.angle) * scale
        half = size / 2
        return np.array(
            [[c, -s, self.cx - c * half + s * half], [s, c, self.cy - s * half - c * half]],
            np.float64,
        )

    def crop(self, frame: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """The region resampled to size x size (black outside the frame), and crop->source map."""
        to_source = self.crop_to_source(size)
        pixels = cv2.warpAffine(
            frame,
            to_source,
            (size, size),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
        )
        return pixels, to_source


def map_points(points: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """Apply a 2x3 affine matrix to (N, 2) points."""
    return points @ affine[:, :2].T + affine[:, 2]
