"""ONNX export: dynamic time axis, agreement with torch on random and real inputs (T = 32..600)."""

import json

import numpy as np
import onnx  # noqa: F401  (torch.onnx.export needs it)
import onnxruntime as ort
import pytest
import torch

from model.runtime.inference import Stylizer  # noqa: E402
from model.training.data import iter_archive  # noqa: E402
from model.training.export import (  # noqa: E402
    FILES,
    OPSET,
    compare_with_torch,
    export_model,
    export_untrained,
    model_card,
    real_inputs,
    tile,
)
from motion import bvh  # noqa: E402
from motion.paths import bandai_subset_dir, samples_dir  # noqa: E402
from motion.resample import resample  # noqa: E402
from motion.rigs import to_canonical  # noqa: E402

pytestmark = pytest.mark.torch

LENGTHS = (32, 34, 64, 150, 600)


@pytest.fixture(scope="module", autouse=True)
def _threads():
    torch.set_num_threads(1)


def _bandai_clip(name_part="walk_normal"):
    for stem, data, _ in iter_archive(bandai_subset_dir() / "dataset-1.tar.xz"):
        if data is not None and name_part in stem:
            return bvh.loads(data)
    raise AssertionError(f"no {name_part} clip in dataset-1")


@pytest.fixture(scope="module")
def clips():
    """Real motions: the three Xia samples (CMU rig, 120 fps) and a Bandai walk."""
    xia = [bvh.load(p) for p in sorted((samples_dir() / "bvh").glob("xia_*.bvh"))]
    return xia + [_bandai_clip()]


@pytest.fixture(scope="module")
def untrained(tmp_path_factory, clips):
    out = tmp_path_factory.mktemp("untrained")
    made = export_untrained(out, [to_canonical(resample(c, 30)) for c in clips])
    return out, made["generator"], made["dims"]


def test_export_writes_four_networks_with_dynamic_axes(untrained):
    out, _, dims = untrained
    for name, file in FILES.items():
        session = ort.InferenceSession(str(out / file), providers=["CPUExecutionProvider"])
        for node in session.get_inputs() + session.get_outputs():
            assert not isinstance(node.shape[0], int), f"{name}.{node.name}: batch axis fixed"
            if len(node.shape) == 3:
                assert not isinstance(node.shape[2], int), f"{name}.{node.name}: time axis fixed"

    assert onnx.load(str(out / FILES["decoder"])).opset_import[0].version == OPSET
    inputs = ort.InferenceSession(str(out / FILES["decoder"])).get_inputs()
    assert [i.name for i in inputs] == ["content_code", "style_code"]
    assert inputs[1].shape[1] == 144


def test_onnx_matches_torch_on_random_inputs(untrained):
    out, gen, dims = untrained
    worst = compare_with_torch(gen, dims, out, lengths=LENGTHS)
    assert set(worst) == set(FILES)
    assert max(worst.values()) < 1e-4, worst


def test_onnx_matches_torch_on_real_inputs(untrained, clips):
    """Real clips' network inputs (built by inference) cropped or tiled to 32..600 frames."""
    out, gen, dims = untrained
    stylizer = Stylizer.load(out)
    inputs = real_inputs(out, lengths=LENGTHS)  # the three Xia samples
    for clip in clips[3:]:  # and a Bandai walk, in its own rig
        x, _, features = stylizer.content_input(stylizer.canonical(clip))
        p3 = stylizer.positions_3d(features)
        p2 = p3[:, stylizer.joints2d, :2]  # a front view
        for t in LENGTHS:
            inputs["content"].append(tile(x, t))
            inputs["positions3d"].append(tile(stylizer.style_input_3d(p3), t))
            inputs["positions2d"].append(tile(stylizer.style_input_2d(p2), t))
    assert {a.shape[1] for a in inputs["content"]} == set(LENGTHS)
    assert len(inputs["content"]) == 4 * len(LENGTHS)
    worst = compare_with_torch(gen, dims, out, lengths=(), inputs=inputs)
    assert max(worst.values()) < 1e-4, worst


def test_export_model_from_a_checkpoint(tmp_path, untrained):
    """export_model reads a training checkpoint + its run folder and records the check."""
    src, gen, dims = untrained
    from model.training.config import Config

    run = tmp_path / "run"
    run.mkdir()
    torch.save(
        {"iteration": 7, "config": Config().to_dict(), "dims": dims, "generator": gen.state_dict()},
        run / "checkpoint.pt",
    )
    (run / "model.json").write_text((src / "model.json").read_text())
    (run / "stats.npz").write_bytes((src / "stats.npz").read_bytes())
    record = export_model(run / "checkpoint.pt", tmp_path / "out")
    assert record["iteration"] == 7 and record["opset"] == OPSET
    assert max(record["max_abs_diff_vs_torch"].values()) < 1e-4
    assert max(record["max_abs_diff_vs_torch_real_inputs"].values()) < 1e-4
    written = json.loads((tmp_path / "out" / "model.json").read_text())
    assert written["export"]["checkpoint"] == "checkpoint.pt"
    assert not list((tmp_path / "out").glob(".export-*")), "temporary folder left behind"
    # The exported files give the same style code as the source folder's.
    a, b = Stylizer.load(src), Stylizer.load(tmp_path / "out")
    p = np.random.default_rng(1).standard_normal((1, dims["pos3d_channels"], 40))
    np.testing.assert_allclose(
        a.run("style_encoder_3d", positions3d=p),
        b.run("style_encoder_3d", positions3d=p),
        atol=1e-5,
    )


def test_export_model_writes_the_moving_average_unless_told_live(tmp_path, untrained):
    src, gen, dims = untrained
    from model.training.config import Config

    # stands in for the average: E_S^3D's weights moved, the rest as they are
    shifted = {
        k: v + 0.01 if k.startswith("style_encoder_3d.") else v for k, v in gen.state_dict().items()
    }
    run = tmp_path / "run"
    run.mkdir()
    cfg = Config(ema_decay=0.99).to_dict()
    torch.save(
        {
            "iteration": 7,
            "config": cfg,
            "dims": dims,
            "generator": gen.state_dict(),
            "generator_average": shifted,
            "average_updates": 7,
        },
        run / "checkpoint.pt",
    )
    (run / "model.json").write_text((src / "model.json").read_text())
    (run / "stats.npz").write_bytes((src / "stats.npz").read_bytes())
    average = export_model(run / "checkpoint.pt", tmp_path / "average")
    live = export_model(run / "checkpoint.pt", tmp_path / "live", live=True)
    assert average["weights"] == "moving average (ema_decay 0.99, over 7 updates)"
    assert live["weights"].startswith("as trained")
    p = np.random.default_rng(1).standard_normal((1, dims["pos3d_channels"], 40))
    codes = {
        name: Stylizer.load(tmp_path / name).run("style_encoder_3d", positions3d=p)
        for name in ("average", "live")
    }
    np.testing.assert_allclose(
        codes["live"], Stylizer.load(src).run("style_encoder_3d", positions3d=p), atol=1e-5
    )
    assert np.abs(codes["average"] - codes["live"]).max() > 1e-3
    card = model_card(tmp_path / "average", report=None)
    assert "weights: moving average (ema_decay 0.99, over 7 updates)" in card


def test_export_model_refuses_a_checkpoint_without_its_run_files(tmp_path, untrained):
    _, gen, dims = untrained
    torch.save({"config": {}, "dims": dims, "generator": gen.state_dict()}, tmp_path / "c.pt")
    with pytest.raises(FileNotFoundError, match="model.json"):
        export_model(tmp_path / "c.pt", tmp_path / "out")
