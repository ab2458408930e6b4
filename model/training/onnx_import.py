"""Load an exported model's ONNX weights back into the torch networks.

The export (model/training/export.py) keeps each network's state_dict keys as the ONNX
initializer names (the decoder's under a `decoder.` prefix, from its export wrapper), so an
exported model folder is enough to rebuild the torch `Generator` and fine-tune part of it
when no checkpoint is at hand. `load_generator_from_onnx` checks that every parameter is
found with the right shape; `max_difference` compares torch with onnxruntime on one input.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from model.runtime.inference import NETWORKS as FILES

# The export wrapper's prefix per network (see export._graphs).
PREFIXES = {"decoder": "decoder."}


def onnx_weights(path: Path) -> dict[str, np.ndarray]:
    """{initializer name: array} of one ONNX file."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(path))
    return {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}


def load_generator_from_onnx(model_dir: Path):
    """(torch Generator with the folder's ONNX weights, in eval mode; its model.json)."""
    import torch

    from model.training.config import Config
    from model.training.networks import Generator

    model_dir = Path(model_dir)
    description = json.loads((model_dir / "model.json").read_text())
    cfg = Config.from_dict(description["config"])
    dims = description["dims"]
    gen = Generator(dims["content_channels"], dims["pos3d_channels"], dims["pos2d_channels"], cfg)
    files = description.get("export", {}).get("files", FILES)
    for name in FILES:
        module = getattr(gen, name)
        weights = onnx_weights(model_dir / files[name])
        prefix = PREFIXES.get(name, "")
        state = module.state_dict()
        missing = [k for k in state if prefix + k not in weights]
        if missing:
            raise ValueError(f"{files[name]}: no initializer for {', '.join(missing)}")
        loaded = {}
        for key, value in state.items():
            array = weights[prefix + key]
            if tuple(array.shape) != tuple(value.shape):
                raise ValueError(
                    f"{files[name]}: {key} has shape {array.shape}, "
                    f"the network {tuple(value.shape)}"
                )
            loaded[key] = torch.as_tensor(array.copy())
        module.load_state_dict(loaded, strict=True)
    gen.eval()
    return gen, description


def max_difference(gen, model_dir: Path, name: str, inputs: dict[str, np.ndarray]) -> float:
    """Largest |torch - onnxruntime| of network `name` (an export.FILES key) on `inputs`."""
    import onnxruntime as ort
    import torch

    session = ort.InferenceSession(
        str(Path(model_dir) / FILES[name]), providers=["CPUExecutionProvider"]
    )
    expected = session.run(None, inputs)[0]
    module = getattr(gen, name)
    with torch.no_grad():
        args = [torch.as_tensor(v) for v in inputs.values()]
        got = module(*args).numpy()
    return float(np.abs(got - expected).max())
