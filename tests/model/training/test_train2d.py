"""`stylize train-2d`: a few iterations from the bundled ONNX weights, resume, export."""

import json

import numpy as np
import pytest

from model.runtime.inference import BUNDLED_DIR, Stylizer
from model.training.train2d import Train2dConfig, export_2d, run_record, train_2d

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
    export_2d(gen, stats, BUNDLED_DIR, out, run_record(run, iteration))
    for name in ("content_encoder.onnx", "style_encoder_3d.onnx", "decoder.onnx", "styles.json"):
        assert (out / name).read_bytes() == (BUNDLED_DIR / name).read_bytes(), name
    description = json.loads((out / "model.json").read_text())
    assert description["style2d_format"] == "detector-v1"
    record = description["export"]["style_encoder_2d"]
    assert record["max_abs_difference_torch_onnx"] < 1e-4
    bundled = json.loads((BUNDLED_DIR / "model.json").read_text())["export"]["style_encoder_2d"]
    assert record["started_from"] == bundled  # fine-tuned: the record of what it started from
    stylizer = Stylizer.load(out)
    assert stylizer.detector_format
    assert np.allclose(stylizer.stats["pos2d_std"], stats["pos2d_std"])
    x = np.random.default_rng(0).standard_normal((1, 34, 48)).astype(np.float32)
    with torch.no_grad():
        expected = gen.style_encoder_2d(torch.from_numpy(x)).numpy()
    assert np.abs(stylizer.run("style_encoder_2d", positions2d=x) - expected).max() < 1e-4


def test_new_deeper_encoder_resumes_exports_and_reloads(tmp_path, prepared_data):
    import torch

    from model.training.onnx_import import load_generator_from_onnx
    from model.training.train2d import style2d_widths

    cfg = Train2dConfig(
        iterations=2, batch_size=4, threads=1, stats_windows=64, channels=[32, 64, 144]
    )
    run = tmp_path / "run"
    gen, stats, _ = train_2d(BUNDLED_DIR, prepared_data, run, cfg, resume=False)
    assert style2d_widths(gen) == [32, 64, 144]
    resumed = Train2dConfig(iterations=3, batch_size=4, threads=1, stats_windows=64)
    gen, stats, iteration = train_2d(BUNDLED_DIR, prepared_data, run, resumed)  # no widths given
    assert iteration == 3 and style2d_widths(gen) == [32, 64, 144]
    other = Train2dConfig(iterations=4, batch_size=4, threads=1, channels=[64, 144])
    with pytest.raises(ValueError, match=r"holds an E_S\^2D of widths \[32, 64, 144\]"):
        train_2d(BUNDLED_DIR, prepared_data, run, other)

    out = tmp_path / "model"
    export_2d(gen, stats, BUNDLED_DIR, out, run_record(run, iteration))
    description = json.loads((out / "model.json").read_text())
    assert description["config"]["style2d_channels"] == [32, 64, 144]
    assert description["export"]["style_encoder_2d"]["started_from"] == "random weights"
    reloaded, _ = load_generator_from_onnx(out)  # rebuilt from model.json's widths
    x = torch.from_numpy(np.random.default_rng(1).standard_normal((2, 34, 16)).astype(np.float32))
    with torch.no_grad():
        assert torch.allclose(reloaded.style_encoder_2d(x), gen.style_encoder_2d(x), atol=1e-6)
    code = Stylizer.load(out).run("style_encoder_2d", positions2d=x.numpy())
    assert code.shape == (2, 144)

    # fine-tuning that model again keeps its widths; E_S^3D's widths drop the record of them
    again = Train2dConfig(iterations=1, batch_size=4, threads=1, stats_windows=64)
    gen, stats, _ = train_2d(out, prepared_data, tmp_path / "run2", again, resume=False)
    assert style2d_widths(gen) == [32, 64, 144]
    export_2d(gen, stats, out, tmp_path / "model2", run_record(tmp_path / "run2", 1))
    chain = json.loads((tmp_path / "model2" / "model.json").read_text())["export"]
    assert chain["style_encoder_2d"]["started_from"]["iterations"] == iteration
    assert chain["style_encoder_2d"]["started_from"]["started_from"] == "random weights"
    # the record is the run's, whatever model a later export-only call is given
    export_2d(
        gen, stats, tmp_path / "model2", tmp_path / "model4", run_record(tmp_path / "run2", 1)
    )
    again_record = json.loads((tmp_path / "model4" / "model.json").read_text())["export"]
    assert (
        again_record["style_encoder_2d"]["started_from"]
        == chain["style_encoder_2d"]["started_from"]
    )
    back = Train2dConfig(
        iterations=1, batch_size=4, threads=1, stats_windows=64, channels=[96, 144]
    )
    gen, stats, _ = train_2d(out, prepared_data, tmp_path / "run3", back, resume=False)
    export_2d(gen, stats, out, tmp_path / "model3", {"iterations": 1})
    description = json.loads((tmp_path / "model3" / "model.json").read_text())
    assert "style2d_channels" not in description["config"]


def test_style2d_widths_must_end_with_the_code_size():
    from model.training.config import Config

    with pytest.raises(ValueError, match="style2d_channels must end with the code size 144"):
        Config(style2d_channels=(96, 128))


def test_channels_argument():
    import argparse

    from model.training.cli import _widths

    assert _widths("128,192,144") == [128, 192, 144]
    for bad in ("", "96,x", "96,0,144"):
        with pytest.raises(argparse.ArgumentTypeError):
            _widths(bad)


def test_a_run_from_before_its_widths_and_settings_were_recorded_resumes_as_it_was(
    tmp_path, prepared_data
):
    from model.training.train2d import config_of_run, style2d_widths

    run = tmp_path / "run"
    cfg = Train2dConfig(
        iterations=2, batch_size=4, threads=1, stats_windows=64, channels=[32, 64, 144]
    )
    train_2d(BUNDLED_DIR, prepared_data, run, cfg, resume=False)
    # as written before --channels and --mirror-share existed
    old = json.loads((run / "config.json").read_text())
    del old["channels"], old["mirror_share"]
    state = __import__("torch").load(run / "checkpoint.pt", weights_only=False)
    del state["config"]["channels"]
    __import__("torch").save(state, run / "checkpoint.pt")
    resumed = config_of_run(old)
    assert resumed.mirror_share == 0.0 and resumed.iterations == 2 and resumed.channels == []
    resumed.iterations = 3
    gen, _, iteration = train_2d(BUNDLED_DIR, prepared_data, run, resumed)
    assert iteration == 3 and style2d_widths(gen) == [32, 64, 144]  # from the weights


def test_a_generator_run_from_the_bundled_model_builds_its_style2d_widths(tmp_path, prepared_data):
    import torch

    from model.training.config import Config
    from model.training.onnx_import import load_generator_from_onnx
    from model.training.train import Trainer

    # the training defaults (E_S^2D of style_channels) with only --init-from given
    cfg = Config(init_from=str(BUNDLED_DIR), run_dir=str(tmp_path), batch_size=4)
    trainer = Trainer(cfg, prepared_data)
    bundled = json.loads((BUNDLED_DIR / "model.json").read_text())["config"]
    assert list(cfg.style2d_channels) == bundled["style2d_channels"]
    expected, _ = load_generator_from_onnx(BUNDLED_DIR)
    for key, value in expected.style_encoder_2d.state_dict().items():
        assert torch.equal(trainer.gen.style_encoder_2d.state_dict()[key], value), key
    other = Config(init_from=str(BUNDLED_DIR), run_dir=str(tmp_path), style2d_channels=(8, 144))
    with pytest.raises(ValueError, match="its E_S\\^2D has widths"):
        Trainer(other, prepared_data)


def test_style2d_widths_must_leave_frames_for_the_shortest_clip():
    from model.training.config import Config

    Config(style2d_channels=(128, 192, 144))  # three convs: 16 -> 8 -> 4 -> 2 frames
    with pytest.raises(ValueError, match="4 strided convs leave too few frames"):
        Config(style2d_channels=(64, 96, 128, 144))


def test_the_card_counts_every_run_of_a_fine_tuned_chain():
    from model.training.export import _train_2d_iterations

    assert _train_2d_iterations({"iterations": 36000}) == "36000 iterations"
    first = {"iterations": 36000, "started_from": "random weights"}
    assert _train_2d_iterations({"iterations": 12000, "started_from": first}) == (
        "36000 + 12000 iterations, each run fine-tuning the one before"
    )
    joint = {"iterations": 6000, "started_from": "the model's own E_S^2D"}
    assert _train_2d_iterations(joint) == "6000 iterations on the jointly trained one"


def test_the_adain_loss_moves_the_2d_encoder_and_leaves_the_decoder_alone(tmp_path, prepared_data):
    import torch

    def run(alpha: float, name: str):
        cfg = Train2dConfig(
            iterations=2, batch_size=4, threads=1, stats_windows=64, log_every=1, alpha_adain=alpha
        )
        gen, _, _ = train_2d(BUNDLED_DIR, prepared_data, tmp_path / name, cfg, resume=False)
        rows = (tmp_path / name / "log.csv").read_text().splitlines()
        header = rows[0].split(",")
        first = dict(zip(header, rows[1].split(","), strict=True))
        return gen, first

    plain, plain_log = run(0.0, "plain")
    weighted, weighted_log = run(4.0, "weighted")
    # Same seed, same first batch: the AdaIN distance before the first step is the same and
    # logged in both; only the weighted run adds it to the loss, so its encoder moves apart.
    assert float(plain_log["adain"]) > 0
    assert plain_log["adain"] == weighted_log["adain"]
    assert float(weighted_log["loss"]) > float(plain_log["loss"])
    a, b = plain.style_encoder_2d.state_dict(), weighted.style_encoder_2d.state_dict()
    assert any(not torch.equal(a[k], b[k]) for k in a)
    # the loss reaches E_S^2D through the MLP without training it: no gradient lands there
    assert all(p.grad is None for p in weighted.decoder.mlp.parameters())


def test_a_log_from_before_the_adain_column_is_rewritten_when_resumed(tmp_path, prepared_data):
    run = tmp_path / "run"
    cfg = Train2dConfig(iterations=2, batch_size=4, threads=1, stats_windows=64, log_every=1)
    train_2d(BUNDLED_DIR, prepared_data, run, cfg, resume=False)
    lines = (run / "log.csv").read_text().splitlines()
    old = [",".join(c for i, c in enumerate(line.split(",")) if i != 5) for line in lines]
    (run / "log.csv").write_text("\n".join(old) + "\n")  # as written without "adain"
    cfg.iterations = 3
    train_2d(BUNDLED_DIR, prepared_data, run, cfg)
    rows = [line.split(",") for line in (run / "log.csv").read_text().splitlines()]
    assert rows[0][5] == "adain" and all(len(r) == len(rows[0]) for r in rows)
    assert [r[5] == "" for r in rows[1:]] == [True, True, False]  # only the new row has it
