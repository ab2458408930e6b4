"""The bundled keypoint model: MediaPipe BlazePose landmarks (lite / full / heavy) in ONNX.

Variants: "full_int8" (the full model statically quantized to 8 bits by
pose2d/quantize_blazepose.py, less model CPU, PCK@0.2 0.982 against 0.981 on the sample, and
no person in the empty rooms full precision rejects), "full" (full precision), "lite";
"heavy" when built (not bundled). The default is "full_int8" on CPUs that compute 8-bit
products exactly (int8_is_exact), else "full".
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np

from motion.onnx_session import open_session
from pose2d.detector import Prediction
from pose2d.errors import VideoError
from pose2d.joints import BLAZEPOSE_33

MODELS_DIR = Path(__file__).resolve().parent / "models"
# CPU features with which onnxruntime multiplies 8-bit values into 32-bit sums directly.
_EXACT_INT8_FLAGS = ("avx512_vnni", "avx_vnni", "amx_int8")


def int8_is_exact(cpuinfo: str | None = None, machine: str | None = None) -> bool:
    """Whether onnxruntime's 8-bit convolutions are exact on this CPU. An x86 CPU without
    VNNI (AVX2 only: many AMD EPYC / Ryzen before Zen 4, Intel before Ice Lake) multiplies
    unsigned x signed 8-bit pairs into 16-bit sums that saturate: on such a CPU the 8-bit
    model fell from PCK@0.2 0.978 to 0.952 on the sample and saw people in empty rooms
    (docs/pose2d.md). Other architectures: True. cpuinfo, machine: for tests (default: read
    /proc/cpuinfo, platform.machine()); an x86 CPU whose flags cannot be read counts as
    inexact."""
    machine = (machine or platform.machine()).lower()
    if machine not in ("x86_64", "amd64", "i386", "i686", "x86"):
        return True
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return False
    flags = set()
    for line in cpuinfo.splitlines():
        if line.startswith("flags"):
            flags.update(line.split(":", 1)[-1].split())
    return any(flag in flags for flag in _EXACT_INT8_FLAGS)


DEFAULT_VARIANT = "full_int8" if int8_is_exact() else "full"
VARIANTS = ("full_int8", "full", "lite")  # the bundled files


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80.0, 80.0)))  # no overflow for wild logits


class BlazePose:
    """MediaPipe BlazePose landmark model (full_int8 / full / lite / heavy) converted to ONNX."""

    joints: tuple[str, ...] = BLAZEPOSE_33
    input_size = 256

    def __init__(
        self,
        variant: str = DEFAULT_VARIANT,
        threads: int | None = None,
        model_path: str | Path | None = None,
    ):
        path = Path(model_path) if model_path else MODELS_DIR / f"blazepose_{variant}.onnx"
        if not path.exists():
            raise VideoError(f"no BlazePose model {variant!r} at {path}")
        self.name = f"blazepose_{variant}"
        self._session = open_session(path, threads)
        self._input = self._session.get_inputs()[0].name

    def predict(self, crop_rgb: np.ndarray) -> Prediction:
        tensor = (crop_rgb.astype(np.float32) * (1.0 / 255.0))[None]
        landmarks, score = self._session.run(["Identity", "Identity_1"], {self._input: tensor})
        points = landmarks.reshape(-1, 5)  # 39 x (x, y, z, visibility, presence)
        confidence = _sigmoid(points[:33, 3])
        keypoints = np.column_stack([points[:33, :2], confidence]).astype(np.float32)
        # Points 33 and 34 are BlazePose's alignment pair: hip centre, top of the body circle.
        return Prediction(keypoints, float(np.ravel(score)[0]), points[33, :2], points[34, :2])
