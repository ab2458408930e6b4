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
    # Byte-identical on the CPU that built it. On another the FP32 calibration pass rounds
    # differently, and its crops follow the FP32 model's own tracking, so they move a
    # little too: activation scales came out up to 1.8 % apart on an AVX2-only AMD EPYC,
    # and the 32-bit biases (quantized with those scales) as much. So: the same graph, the
    # 8-bit weights and zero points within one step, scales and 32-bit biases within 2.5 %,
    # everything else (the FP32 layers' weights, shapes) exactly.
    assert [n.op_type for n in built.node] == [n.op_type for n in bundled.node]
    ours = {i.name: numpy_helper.to_array(i) for i in built.initializer}
    for init in bundled.initializer:
        theirs, mine = numpy_helper.to_array(init), ours[init.name]
        assert mine.shape == theirs.shape and mine.dtype == theirs.dtype, init.name
        if theirs.dtype in (np.int8, np.uint8):
            assert np.abs(mine.astype(np.int32) - theirs.astype(np.int32)).max(initial=0) <= 1
        elif init.name.endswith("_scale") or theirs.dtype == np.int32:
            slack = 2.0 if theirs.dtype == np.int32 else 1e-7
            np.testing.assert_allclose(
                mine.astype(np.float64), theirs, rtol=0.025, atol=slack, err_msg=init.name
            )
        else:
            np.testing.assert_array_equal(mine, theirs, err_msg=init.name)


def test_the_8_bit_model_is_the_default_only_where_the_cpu_computes_it_exactly(monkeypatch):
    from pose2d import blazepose

    vnni = "processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f avx512_vnni\n"
    avx2 = "processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\n"
    assert blazepose.int8_is_exact(vnni, "x86_64")
    assert blazepose.int8_is_exact("flags : avx2 avx_vnni\n", "x86_64")
    assert not blazepose.int8_is_exact(avx2, "x86_64")
    assert not blazepose.int8_is_exact("", "AMD64")  # flags unknown: full precision
    assert blazepose.int8_is_exact("", "aarch64")
    # and what the package, the CLI and the service default to follows this CPU's answer
    from pose2d import keypoint_models
    from service.settings import Settings

    expected = "full_int8" if blazepose.int8_is_exact() else "full"
    assert blazepose.DEFAULT_VARIANT == expected
    assert keypoint_models.DEFAULT == f"blazepose_{expected}"
    monkeypatch.delenv("STYLIZE_KEYPOINT_MODEL", raising=False)
    assert Settings().keypoint_model == f"blazepose_{expected}"
    monkeypatch.setenv("STYLIZE_KEYPOINT_MODEL", "blazepose_full_int8")  # a choice is kept
    assert Settings().keypoint_model == "blazepose_full_int8"
