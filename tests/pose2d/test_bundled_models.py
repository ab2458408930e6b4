"""The bundled keypoint model files: each one recorded in PROVENANCE.json with its hash."""

import hashlib
import json

from pose2d.blazepose import MODELS_DIR, VARIANTS


def test_every_bundled_model_has_its_provenance_and_hash():
    provenance = json.loads((MODELS_DIR / "PROVENANCE.json").read_text())
    files = sorted(path.name for path in MODELS_DIR.glob("*.onnx"))
    assert files == sorted(f"blazepose_{variant}.onnx" for variant in VARIANTS)
    for name in files:
        digest = hashlib.sha256((MODELS_DIR / name).read_bytes()).hexdigest()
        assert provenance[name]["onnx_sha256"] == digest, name
        assert provenance[name]["license"] == "Apache-2.0"
