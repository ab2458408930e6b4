"""Locating people: a person detector behind one small interface, and how one is chosen.

The tracker calls a `PersonDetector` only at the start of a clip and when it has lost
the person, never on frames it is tracking, so the detector's cost (tens of ms) is paid
rarely. The bundled one is OpenCV's HOG people detector; another (a YOLO export, the
BlazePose detector once it converts) is one more class with a `detect` method.

Choosing among the boxes found:
- at the start, `main_person_order`: largest and most central first, score
  = (box height / frame height) * (1 - distance from the frame centre / half the frame
  diagonal); a person filling the frame height at the centre scores 1;
- on re-location, `nearest_order`: nearest box centre to where the person was last seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from pose2d.roi import Roi

HOG_HEIGHT = 400  # frames are shrunk to this height for the HOG search (speed)
HOG_MIN_WEIGHT = 0.5  # SVM margin under which a HOG box is dropped (false hits score < 0.3)


@dataclass(frozen=True)
class Box:
    """A person's upright bounding box in source pixels, and the detector's confidence."""

    x: float
    y: float
    w: float
    h: float
    score: float = 1.0

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.x + self.w / 2, self.y + self.h / 2])

    def roi(self, scale: float = 1.1) -> Roi:
        """An upright square region around the box for the landmark model's first look."""
        cx, cy = self.centre
        return Roi(float(cx), float(cy), float(max(self.w, self.h) * scale))


class PersonDetector(Protocol):
    def detect(self, bgr: np.ndarray) -> list[Box]:
        """People's boxes in a BGR frame, in source pixels, any order."""
        ...


class HogPeopleDetector:
    """OpenCV's built-in HOG + linear SVM people detector (Dalal-Triggs, 64x128 window).

    The frame is shrunk to `height` pixels high first (about 85 ms for a 400 x 400 image on
    this shared 2-core box), so small people are missed (the window is 128 pixels high): on
    the sample, a person 0.26 of the frame height was found in 9 of 9 sampled frames, 0.22
    in 5, 0.18 in none. The tracker then falls back to the landmark model on the whole frame.
    """

    def __init__(self, height: int = HOG_HEIGHT, min_weight: float = HOG_MIN_WEIGHT):
        self.height = height
        self.min_weight = min_weight
        self._hog = cv2.HOGDescriptor()
        # cv2's stubs type the detector Sequence[float]; it is a float32 ndarray.
        detector = cv2.HOGDescriptor.getDefaultPeopleDetector()
        self._hog.setSVMDetector(detector)  # type: ignore[call-overload]

    def detect(self, bgr: np.ndarray) -> list[Box]:
        scale = min(1.0, self.height / bgr.shape[0])
        small = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        rects, weights = self._hog.detectMultiScale(
            small, winStride=(8, 8), padding=(8, 8), scale=1.05
        )
        return [
            Box(x / scale, y / scale, w / scale, h / scale, float(weight))
            for (x, y, w, h), weight in zip(rects, np.ravel(weights), strict=True)
            if weight >= self.min_weight
        ]


class NoPeopleDetector:
    """Finds no one: the tracker then locates with the landmark model on the whole frame."""

    def detect(self, bgr: np.ndarray) -> list[Box]:
        return []


def main_person_score(box: Box, width: int, height: int) -> float:
    """Largest and most central: relative height times closeness to the frame centre."""
    offset = np.linalg.norm(box.centre - np.array([width / 2, height / 2]))
    return (box.h / height) * (1.0 - offset / (np.hypot(width, height) / 2))


def main_person_order(boxes: list[Box], width: int, height: int) -> list[Box]:
    return sorted(boxes, key=lambda box: -main_person_score(box, width, height))


def nearest_order(boxes: list[Box], point: np.ndarray) -> list[Box]:
    return sorted(boxes, key=lambda box: float(np.linalg.norm(box.centre - point)))
