"""`stylize train-2d`: a few iterations from the bundled ONNX weights, resume, export."""

import json

import numpy as np
import pytest

from model.runtime.inference import BUNDLED_DIR, Stylizer
from model.training.train2d import Train2dConfig, export_2d, train_2d

pytestmark = [pytest.mark.torch, pytest.mark.slow]


def test_fine_tune_resume_and_export(tmp_path, prepared_data):
    import torch

    prepared = prepared_data
    cfg = Train2dConfig(
        iterations=3, batch_size=4, threads=1, stats_windows=64, checkpoint_every=2, log_every=1
    )
    run = tmp_path / "run"
    gen, stats, iteration = train_2d(BUNDLED_DIR, prepared, run, cfg, resume=False)
    assert iteration == 3 and (run / "checkpoint.pt").exists()
    before = {k: v.clone() for k, v in gen.style_encoder_3d.state_dict().items()}
    cfg.iterations = 5
    gen, stats, iteration = train_2d(BUNDLED_DIR, prepared, run, cfg)  # resumes at 3
    assert iteration == 5
    rows = (run / "log.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3, 4, 5]
    for key, value in gen.style_encoder_3d.state_dict().items():
        assert torch.equal(value, before[key])  # E_S^3D stays frozen

    out = tmp_path / "model"
    export_2d(gen, stats, BUNDLED_DIR, out, {"iterations": iteration})
    for name in ("content_encoder.onnx", "style_encoder_3d.onnx", "decoder.onnx", "styles.json"):
        assert (out / name).read_bytes() == (BUNDLED_DIR / name).read_bytes(), name
    description = json.loads((out / "model.json").read_text())
    assert description["style2d_format"] == "detector-v1"
    assert description["export"]["style_encoder_2d"]["max_abs_difference_torch_onnx"] < 1e-4
    stylizer = Stylizer.load(out)
    assert stylizer.detector_format
    assert np.allclose(stylizer.stats["pos2d_std"], stats["pos2d_std"])
    x = np.random.default_rng(0).standard_normal((1, 34, 48)).astype(np.float32)
    with torch.no_grad():
        expected = gen.style_encoder_2d(torch.from_numpy(x)).numpy()
    assert np.abs(stylizer.run("style_encoder_2d", positions2d=x) - expected).max() < 1e-4
