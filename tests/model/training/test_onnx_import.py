"""The bundled model's ONNX weights back in the torch networks: the same outputs."""

import numpy as np
import pytest
import torch

from model.runtime.inference import BUNDLED_DIR
from model.training.onnx_import import load_generator_from_onnx, max_difference, onnx_weights

pytestmark = pytest.mark.torch


@pytest.fixture(scope="module")
def generator():
    torch.set_num_threads(1)
    gen, description = load_generator_from_onnx(BUNDLED_DIR)
    return gen, description


@pytest.mark.parametrize("t", [32, 150])
def test_every_network_matches_onnxruntime(generator, t):
    gen, description = generator
    dims = description["dims"]
    rng = np.random.default_rng(t)
    x = lambda *shape: rng.standard_normal(shape).astype(np.float32)  # noqa: E731
    inputs = {
        "content_encoder": {"content": x(2, dims["content_channels"], t)},
        "style_encoder_3d": {"positions3d": x(2, dims["pos3d_channels"], t)},
        "style_encoder_2d": {"positions2d": x(2, dims["pos2d_channels"], t)},
        "decoder": {"content_code": x(2, 144, t // 2), "style_code": x(2, 144)},
    }
    # float32 rounding: the two runtimes sum in different orders, and differently on
    # different CPUs (1.4e-5 for the decoder at T=150 on an AMD EPYC, < 1e-5 on Intel); a
    # wrong or misplaced weight moves outputs by 1e-2 and more.
    for name, feed in inputs.items():
        assert max_difference(gen, BUNDLED_DIR, name, feed) < 5e-5, name


def test_every_parameter_comes_from_an_initializer(generator):
    gen, _ = generator
    weights = onnx_weights(BUNDLED_DIR / "style_encoder_2d.onnx")
    state = gen.style_encoder_2d.state_dict()
    assert set(weights) >= set(state)
    for key, value in state.items():
        assert np.array_equal(value.numpy(), weights[key])


def test_a_missing_initializer_is_named(tmp_path):
    import shutil

    import onnx

    shutil.copytree(BUNDLED_DIR, tmp_path / "m")
    path = tmp_path / "m" / "style_encoder_2d.onnx"
    model = onnx.load(str(path))
    model.graph.initializer[0].name = "renamed"
    onnx.save(model, str(path))
    with pytest.raises(ValueError, match="model.0.1.weight"):
        load_generator_from_onnx(tmp_path / "m")
