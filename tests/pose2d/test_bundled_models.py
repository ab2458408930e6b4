"""The bundled keypoint model files: each one recorded in PROVENANCE.json with its hash."""

import hashlib
import json

import numpy as np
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
    onnx = pytest.importorskip("onnx", reason="the quantization script needs the train extra")
    from onnx import numpy_helper

    from pose2d import quantize_blazepose

    assert quantize_blazepose.main(["--out", str(tmp_path)]) == 0
    built = onnx.load(str(tmp_path / "blazepose_full_int8.onnx")).graph
    bundled = onnx.load(str(MODELS_DIR / "blazepose_full_int8.onnx")).graph
    # Byte-identical here; on another CPU the FP32 calibration pass may round differently,
    # so: the same graph, scales within 0.1 %, 8-bit weights within one step.
    assert [n.op_type for n in built.node] == [n.op_type for n in bundled.node]
    ours = {i.name: numpy_helper.to_array(i) for i in built.initializer}
    for init in bundled.initializer:
        theirs, mine = numpy_helper.to_array(init), ours[init.name]
        assert mine.shape == theirs.shape and mine.dtype == theirs.dtype, init.name
        if np.issubdtype(theirs.dtype, np.integer):
            assert np.abs(mine.astype(np.int32) - theirs.astype(np.int32)).max(initial=0) <= 1
        else:
            np.testing.assert_allclose(mine, theirs, rtol=1e-3, atol=1e-7, err_msg=init.name)
