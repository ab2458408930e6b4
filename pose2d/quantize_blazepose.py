"""Build-time script: the INT8 BlazePose full model (`blazepose_full_int8.onnx`) from the FP32 one.

Not imported by the package. Static quantization with onnxruntime's quantization tools
(QDQ format, per-channel signed 8-bit weights, unsigned 8-bit activations, min/max
calibration). Needs the `onnx` package (the `train` extra)::

    .venv/bin/python pose2d/quantize_blazepose.py

Calibration inputs: the crops the FP32 model's own tracker cuts from the sample clip
(`data/samples/video/27_Tennage_Hooligan.mp4`), every second one, mirrored left
to right, so the frames the accuracy check scores are not themselves the calibration
images. Kept in FP32 (STEM, STAGE_32, TAIL_CONVS): the full-resolution stem (the first 3
convolutions, 6 % of the multiply-adds), the 32x32 stage (convolutions 10-15, 10 %) and
everything from the 4x4 stage on (the last 24 convolutions, both output heads and the
score's Sigmoid, 3 %).
Why each: quantizing the tail cost 0.017 PCK@0.2 against OpenPose, and a quantized score
Sigmoid saw a person in empty frames; with only the stem and tail in FP32 the pose score
of empty scenes still drifted (0.87 in a plain grey room where FP32 gives 0.00, a
"person" in 17 of 245 empty scenes FP32 rejects); keeping the 32x32 stage too brought that
to 0.015 and 1 of 245 (layer groups measured one by one; calibrating with empty scenes as
well made it worse). Measurements: docs/pose2d.md, `benchmarks/bench_int8_agreement.py`.
`pose2d/models/PROVENANCE.json` records the hashes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

MODELS_DIR = Path(__file__).resolve().parent / "models"
SOURCE = "blazepose_full.onnx"
TARGET = "blazepose_full_int8.onnx"
# Convolutions kept in FP32, by position among the graph's 73 Conv nodes (see the docstring).
STEM = range(0, 3)  # 128x128
STAGE_32 = range(10, 16)  # 32x32: its quantization moved empty scenes' pose score most
TAIL_CONVS = 24  # from the 4x4 stage on, with every node after the first of them
CALIBRATION_STEP = 2


def calibration_crops(video: Path, model_path: Path) -> np.ndarray:
    """The (N, 256, 256, 3) uint8 RGB crops the FP32 tracker feeds its model, mirrored."""
    from pose2d import tracking
    from pose2d.blazepose import BlazePose

    crops: list[np.ndarray] = []

    class Recording(BlazePose):
        def predict(self, crop_rgb):
            crops.append(crop_rgb.copy())
            return super().predict(crop_rgb)

    # every frame, as when the bundled build was made (keyframes would calibrate on fewer)
    tracking.track_video(
        video, model=Recording("full", threads=1, model_path=model_path), keyframe_every=1
    )
    return np.stack(crops[::CALIBRATION_STEP])[:, :, ::-1]


def quantize(source: Path, target: Path, crops: np.ndarray) -> None:
    import onnx
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Crops(CalibrationDataReader):
        def __init__(self) -> None:
            self.items: Iterator[np.ndarray] = iter(crops)

        def get_next(self) -> dict[str, np.ndarray] | None:
            crop = next(self.items, None)
            if crop is None:
                return None
            return {"input_1": (crop.astype(np.float32) / 255.0)[None]}

    with tempfile.TemporaryDirectory() as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quant_pre_process(str(source), str(prepared), skip_symbolic_shape=True)
        nodes = onnx.load(str(prepared)).graph.node
        convs = [n.name for n in nodes if n.op_type == "Conv"]
        # The tail's other nodes too: a quantized score Sigmoid, calibrated on crops with a
        # person (scores ~1), answered 0.502 for any input, so empty frames had a "person".
        tail = [n.name for n in nodes[_index(nodes, convs[-TAIL_CONVS]) :]]
        keep_fp32 = [convs[i] for i in (*STEM, *STAGE_32)] + tail
        quantize_static(
            str(prepared),
            str(target),
            Crops(),
            quant_format=QuantFormat.QDQ,
            per_channel=True,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            calibrate_method=CalibrationMethod.MinMax,
            nodes_to_exclude=keep_fp32,
        )


def _index(nodes, name: str) -> int:
    return next(i for i, node in enumerate(nodes) if node.name == name)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    from motion.paths import samples_dir

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--video", type=Path, default=samples_dir() / "video" / "27_Tennage_Hooligan.mp4"
    )
    parser.add_argument("--out", type=Path, default=MODELS_DIR)
    args = parser.parse_args(argv)

    source, target = MODELS_DIR / SOURCE, args.out / TARGET
    crops = calibration_crops(args.video, source)
    quantize(source, target, crops)
    provenance_path = args.out / "PROVENANCE.json"
    provenance = json.loads(provenance_path.read_text()) if provenance_path.exists() else {}
    provenance[TARGET] = {
        "source": f"{SOURCE} (sha256 {sha256(source)})",
        "converter": "pose2d/quantize_blazepose.py: onnxruntime.quantization.quantize_static, "
        f"QDQ, per-channel S8 weights, U8 activations, MinMax on {len(crops)} mirrored crops "
        f"of {args.video.name}; Conv {STEM.start}-{STEM.stop - 1}, {STAGE_32.start}-"
        f"{STAGE_32.stop - 1} and all from the last {TAIL_CONVS} Conv on kept FP32",
        "license": "Apache-2.0",
        "onnx_sha256": sha256(target),
    }
    provenance_path.write_text(json.dumps(provenance, indent=2, sort_keys=True) + "\n")
    print(f"{target}: {target.stat().st_size / 1e6:.1f} MB from {len(crops)} calibration crops")
    return 0


if __name__ == "__main__":
    sys.exit(main())
