"""The bundled keypoint model files: each one recorded in PROVENANCE.json with its hash."""

import hashlib
import json

import pytest

from pose2d.blazepose import MODELS_DIR, VARIANTS


def test_every_bundled_model_has_its_provenance_and_hash():
    provenance = json.loads((MODELS_DIR / "PROVENANCE.json").read_text())
    files = sorted(path.name for path in MODELS_DIR.glob("*.onnx"))
    assert files == sorted(f"blazepose_{variant}.onnx" for variant in VARIANTS)
    for name in files:
        digest = hashlib.sha256((MODELS_DIR / name).read_bytes()).hexdigest()
        assert provenance[name]["onnx_sha256"] == digest, name
        assert provenance[name]["license"] == "Apache-2.0"


@pytest.mark.slow
@pytest.mark.video
def test_the_int8_model_is_what_the_committed_script_builds(tmp_path):
    pytest.importorskip("onnx", reason="the quantization script needs the train extra's onnx")
    from pose2d import quantize_blazepose

    assert quantize_blazepose.main(["--out", str(tmp_path)]) == 0
    built = hashlib.sha256((tmp_path / "blazepose_full_int8.onnx").read_bytes()).hexdigest()
    bundled = hashlib.sha256((MODELS_DIR / "blazepose_full_int8.onnx").read_bytes()).hexdigest()
    assert built == bundled
