"""The keypoint models pose2d can track with, by name (the setting STYLIZE_KEYPOINT_MODEL).

A second detector is one adapter file implementing pose2d.detector.KeypointModel, plus its
entry here.
"""

from __future__ import annotations

from collections.abc import Callable

from pose2d.blazepose import DEFAULT_VARIANT, BlazePose
from pose2d.detector import KeypointModel

DEFAULT = f"blazepose_{DEFAULT_VARIANT}"  # the 8-bit model where this CPU computes it exactly

KEYPOINT_MODELS: dict[str, Callable[[int | None], KeypointModel]] = {
    "blazepose_full_int8": lambda threads: BlazePose("full_int8", threads=threads),
    "blazepose_full": lambda threads: BlazePose("full", threads=threads),
    "blazepose_lite": lambda threads: BlazePose("lite", threads=threads),
}


def create(name: str = DEFAULT, threads: int | None = None) -> KeypointModel:
    """The named keypoint model, its ONNX session on `threads` threads."""
    if name not in KEYPOINT_MODELS:
        raise ValueError(f"unknown keypoint model {name!r}; known: {', '.join(KEYPOINT_MODELS)}")
    return KEYPOINT_MODELS[name](threads)
