"""Build-time script: convert MediaPipe BlazePose landmark models (TFLite) to bundled ONNX.

Not imported by the package; tensorflow is not a dependency. Reproduce the committed models with::

    python -m venv /tmp/tfvenv
    /tmp/tfvenv/bin/pip install tf2onnx==1.17.0 tensorflow-cpu==2.22.0 onnx
    /tmp/tfvenv/bin/python pose2d/convert_blazepose.py --variants lite full

The TFLite files come from the npm package ``@mediapipe/pose`` (Apache-2.0), fetched with
``npm pack`` unless ``--package`` names an already unpacked package folder or its .tgz.
Each ONNX file has input ``input_1`` (1x256x256x3 float RGB in [0, 1]) and outputs
``Identity`` (1x195: 39 points x (x, y, z, visibility, presence) in input pixels) and
``Identity_1`` (pose score). The segmentation, heatmap and world-landmark heads are cut
from the graph: nothing here reads them, and pruning makes the full model about 2.5x faster
on CPU. ``pose2d/models/PROVENANCE.json`` records the hashes.
"""

import argparse
import hashlib
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

NPM_PACKAGE = "@mediapipe/pose@0.5.1675469404"
MODELS_DIR = Path(__file__).resolve().parent / "models"
VARIANTS = ("lite", "full", "heavy")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def unpacked_package(source: str | None, workdir: Path) -> Path:
    """The folder holding the .tflite files: given, unpacked from a .tgz, or fetched by npm."""
    if source and Path(source).is_dir():
        return Path(source)
    if source is None:
        subprocess.run(["npm", "pack", NPM_PACKAGE], cwd=workdir, check=True)
        source = str(next(workdir.glob("mediapipe-pose-*.tgz")))
    with tarfile.open(source) as archive:
        archive.extractall(workdir, filter="data")
    return workdir / "package"


KEPT_OUTPUTS = ["Identity", "Identity_1"]  # landmarks, pose score


def convert(tflite: Path, onnx_path: Path) -> None:
    """tf2onnx conversion, then prune the graph to the landmark and score outputs."""
    import onnx.utils  # installed with tf2onnx

    raw = onnx_path.with_suffix(".raw.onnx")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "tf2onnx.convert",
            "--tflite",
            str(tflite),
            "--output",
            str(raw),
            "--opset",
            "17",
        ],
        check=True,
    )
    onnx.utils.extract_model(str(raw), str(onnx_path), ["input_1"], KEPT_OUTPUTS)
    raw.unlink()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--package", help="unpacked @mediapipe/pose folder or its .tgz")
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=["lite", "full"])
    parser.add_argument("--out", type=Path, default=MODELS_DIR)
    args = parser.parse_args(argv)

    args.out.mkdir(parents=True, exist_ok=True)
    provenance_path = args.out / "PROVENANCE.json"
    provenance = json.loads(provenance_path.read_text()) if provenance_path.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        package = unpacked_package(args.package, Path(tmp))
        for variant in args.variants:
            tflite = package / f"pose_landmark_{variant}.tflite"
            onnx_path = args.out / f"blazepose_{variant}.onnx"
            convert(tflite, onnx_path)
            provenance[onnx_path.name] = {
                "source": f"npm {NPM_PACKAGE}: {tflite.name}",
                "source_sha256": sha256(tflite),
                "onnx_sha256": sha256(onnx_path),
                "converter": "tf2onnx 1.17.0 (tensorflow-cpu 2.22.0), opset 17, pruned to "
                + ", ".join(KEPT_OUTPUTS),
                "license": "Apache-2.0",
            }
    provenance_path.write_text(json.dumps(provenance, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
