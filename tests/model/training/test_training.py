"""Data preparation on a few real clips, the representations' round trip, a tiny training
run that reduces the losses, and resuming a killed run from its checkpoint."""

import json

import numpy as np
import pytest
import torch

from model.runtime import representation as rep  # noqa: E402
from model.training.config import Config  # noqa: E402
from model.training.data import load, make_split, merged_style, parse_name, prepare  # noqa: E402
from motion import rotations as R  # noqa: E402
from motion.paths import bandai_subset_dir  # noqa: E402

pytestmark = [pytest.mark.torch, pytest.mark.slow]


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "tiny.npz"
    prepare(Config(), shared=bandai_subset_dir(), out=out, limit=24, progress=False)
    return load(out)


def test_names_and_vocabulary():
    assert parse_name("dataset-1_walk-left_tired_001") == ("dataset-1", "walk-left", "tired", 1)
    assert merged_style("old") == "elderly" and merged_style("happy") == "happy"


def test_split_holds_out_takes_per_pair():
    clips = [
        {"name": f"d_{c}_{s}_{k:03d}", "dataset": "d", "content": c, "style": s}
        for c in ("walk", "run")
        for s in ("a", "b")
        for k in range(20)
    ]
    split = make_split(clips, 0.1, 7)
    assert len(split["test"]) == 8  # 2 of the 20 takes of each of the 4 pairs
    assert split == make_split(clips, 0.1, 7)  # fixed seed
    assert not set(split["test"]) & set(split["train"])


def test_committed_split_file_is_consistent():
    from model.training.data import SPLIT_FILE

    split = json.loads(SPLIT_FILE.read_text())
    assert len(split["train"]) + len(split["test"]) == 174 + 2902
    assert 0.05 < len(split["test"]) / (len(split["train"]) + len(split["test"])) < 0.15


def test_prepared_arrays(prepared):
    p = prepared
    j = len(p.meta["joints"])
    assert j == 21 and p.meta["joints"][0] == "Hips"
    assert p.features.shape[1] == 4 * j and p.positions.shape[1:] == (j, 3)
    q = p.features.reshape(-1, j, 4)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-4)
    assert np.all(np.sum(q * p.stats["content_reference"], -1) >= -1e-6)  # one hemisphere
    assert np.allclose(p.positions[:, 0], 0)  # root-relative
    assert p.windows.shape[1] == 2 and len(p.windows) > 50
    for key in ("content_mean", "content_std", "pos3d_mean", "pos2d_std"):
        assert np.all(np.isfinite(p.stats[key]))


def test_content_features_round_trip(prepared):
    rng = np.random.default_rng(3)
    parents, offsets, names = prepared.parents, prepared.offsets, prepared.meta["joints"]
    rot = R.normalize(rng.normal(size=(12, 21, 4)) * 0.2 + np.array([1.0, 0, 0, 0]))
    f, yaw = rep.content_features(rot, parents, offsets, names, prepared.stats["content_reference"])
    back = rep.rotations_from_features(f, yaw)
    assert np.all(R.angle_between(back, rot) < 1e-3)
    # the facing-relative positions face +Z: the left hip is on +X
    pos = rep.positions_3d(f, parents, offsets)
    fwd = rep.facing_yaw(pos, names)
    assert np.allclose(R.rotate(fwd, np.array([0.0, 0, 1])), [0, 0, 1], atol=1e-4)


def _tiny_config(tmp_path, **kw):
    base = dict(
        batch_size=6,
        iterations=40,
        checkpoint_every=20,
        keep_every=20,
        log_every=5,
        lr=1e-3,
        lr_dis=1e-3,
        lr_decay_start=1.0,
        run_dir=str(tmp_path / "run"),
        num_threads=1,
        device="cpu",
    )
    base.update(kw)
    return Config(**base)


def test_learning_rate_schedule():
    cfg = Config(iterations=100, lr_decay_start=0.5, lr_final_fraction=0.1)
    assert cfg.lr_scale(0) == cfg.lr_scale(50) == 1.0
    assert abs(cfg.lr_scale(75) - 0.55) < 1e-9 and abs(cfg.lr_scale(100) - 0.1) < 1e-9


def test_tiny_training_reduces_losses(prepared, tmp_path):
    from model.training.train import Trainer

    torch.set_num_threads(1)
    tr = Trainer(_tiny_config(tmp_path), prepared)
    history = [tr.step() for _ in range(60)]
    first = {k: np.mean([h[k] for h in history[:8]]) for k in history[0]}
    last = {k: np.mean([h[k] for h in history[-8:]]) for k in history[0]}
    assert last["con"] < 0.8 * first["con"]
    assert last["joint"] < first["joint"]
    assert last["total"] < first["total"]
    assert all(np.isfinite(v) for h in history for v in h.values())


# torch.compile builds the FK's kernels with the C++ compiler: 300 s on a slow 2-core
# machine beside one other busy process (2026-12-24), more than 600 s under heavier load
@pytest.mark.timeout(1500)
def test_a_compiled_fk_trains_as_the_plain_one(prepared, tmp_path):
    from model.training.train import Trainer

    torch.set_num_threads(1)
    plain = Trainer(_tiny_config(tmp_path), prepared)
    compiled = Trainer(_tiny_config(tmp_path, compile_fk=True), prepared)
    assert type(compiled.fk) is not type(plain.fk)  # wrapped by torch.compile
    a, b = plain.step(), compiled.step()  # same seed, same batch: the same losses
    for name in a:
        assert b[name] == pytest.approx(a[name], rel=1e-6, abs=1e-7), name
    # and the same gradients back into the decoder's output (later steps drift apart by
    # ~1e-4 as Adam scales float rounding up, as any change of kernels would)
    features, _ = plain.window(np.arange(12))  # 2B real windows, as F's output would be:
    y = plain.norm_content(features)  # normalised, channels-first (2B, 4J, T)
    grads = []
    for fk in (plain.fk, compiled.fk):
        x = y.clone().requires_grad_(True)
        fk(plain.rotations(x)).pow(2).sum().backward()
        grads.append(x.grad)
    assert (grads[0] - grads[1]).abs().max() < 1e-5 * grads[0].abs().max()  # float rounding


def test_resume_continues_exactly(prepared, tmp_path):
    from model.training.train import load_generator, train

    torch.set_num_threads(1)
    straight = train(
        _tiny_config(tmp_path, iterations=20, run_dir=str(tmp_path / "a")), prepared, progress=False
    )
    train(
        _tiny_config(tmp_path, iterations=10, run_dir=str(tmp_path / "b")), prepared, progress=False
    )
    resumed = train(
        _tiny_config(tmp_path, iterations=20, run_dir=str(tmp_path / "b")),
        prepared,
        resume=True,
        progress=False,
    )
    assert resumed.iteration == 20
    for a, b in zip(straight.gen.parameters(), resumed.gen.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    run = tmp_path / "b"
    rows = (run / "log.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 20 // 5
    assert (run / "losses.png").exists() and (run / "model.json").exists()
    gen, state = load_generator(run / "checkpoint.pt")
    assert state["iteration"] == 20 and gen.decoder.mlp is not None
    desc = json.loads((run / "model.json").read_text())
    assert desc["fps"] == 30 and len(desc["styles"]) == state["dims"]["num_styles"]


def test_the_moving_average_follows_the_live_weights_at_its_decay():
    from model.training.train import ema_decay_at, update_moving_average

    live, average = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    before = [p.detach().clone() for p in average.parameters()]
    update_moving_average(average, live, 0.9)
    for a, b, p in zip(average.parameters(), before, live.parameters(), strict=True):
        torch.testing.assert_close(a, 0.9 * b + 0.1 * p)
    # ramped: the random start is forgotten quickly, then the configured decay holds
    assert ema_decay_at(0.999, 0) == pytest.approx(0.1)
    assert ema_decay_at(0.999, 100) == pytest.approx(101 / 110)
    assert ema_decay_at(0.999, 100000) == 0.999
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="ema_decay"):
            Config(ema_decay=bad)


def test_a_run_with_a_moving_average_keeps_it_through_a_resume_and_exports_it(prepared, tmp_path):
    from model.training.train import load_generator, train

    torch.set_num_threads(1)
    straight = train(
        _tiny_config(tmp_path, iterations=20, ema_decay=0.9, run_dir=str(tmp_path / "a")),
        prepared,
        progress=False,
    )
    train(
        _tiny_config(tmp_path, iterations=10, ema_decay=0.9, run_dir=str(tmp_path / "b")),
        prepared,
        progress=False,
    )
    resumed = train(
        _tiny_config(tmp_path, iterations=20, ema_decay=0.9, run_dir=str(tmp_path / "b")),
        prepared,
        resume=True,
        progress=False,
    )
    assert straight.gen_average is not None and resumed.gen_average is not None
    assert resumed.average_updates == straight.average_updates == 20
    for a, b in zip(
        straight.gen_average.parameters(), resumed.gen_average.parameters(), strict=True
    ):
        assert torch.allclose(a, b, atol=1e-6)
    # the average lags the live weights, and the checkpoint gives either on request
    average, _ = load_generator(tmp_path / "b" / "checkpoint.pt")
    live, _ = load_generator(tmp_path / "b" / "checkpoint.pt", live=True)
    pairs = list(zip(average.parameters(), resumed.gen_average.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b in pairs)
    pairs = list(zip(live.parameters(), resumed.gen.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b in pairs)
    gap = max(
        (a - b).abs().max().item()
        for a, b in zip(average.parameters(), live.parameters(), strict=True)
    )
    assert gap > 1e-4


def test_static_root_round_trip():
    from motion.kinematics import forward_kinematics
    from motion.rigs import CANONICAL

    rng = np.random.default_rng(5)
    t = 9
    rots = R.normalize(rng.normal(size=(t, 21, 4)) * 0.3 + np.array([1.0, 0, 0, 0]))
    hips = rng.normal(size=(t, 3)) * 30
    full = rep.add_static_root(rots, hips, CANONICAL, 1 / 30)
    small = rep.drop_static_root(full)
    assert small.skeleton.names == CANONICAL.names[1:]
    assert np.allclose(small.rotations, rots) and np.allclose(small.root_translation, hips)
    pos_full, _ = forward_kinematics(full)
    pos_small, _ = forward_kinematics(small)
    assert np.allclose(pos_full[:, 1:], pos_small, atol=1e-6)


def test_gpu_session_resumes_a_run_into_its_output_folder(prepared, tmp_path):
    """The borrowed-GPU script on the CPU with a budget of seconds: it copies the run's
    checkpoint, trains on from it, and leaves a resumable checkpoint in --out only."""
    from model.training.gpu_session import MAX_MINUTES, run_session
    from model.training.train import train

    torch.set_num_threads(1)
    source = tmp_path / "run"
    train(_tiny_config(tmp_path, iterations=10, run_dir=str(source)), prepared, progress=False)
    before = (source / "checkpoint.pt").read_bytes()
    cache = tmp_path / "cache.npz"
    prepare(Config(), shared=bandai_subset_dir(), out=cache, limit=24, progress=False)
    out = tmp_path / "out"
    reached = run_session(source, out, minutes=0.02, cache=cache, device="cpu", iterations=10_000)
    assert 10 < reached < 10_000  # went on from 10, stopped by the time budget
    assert torch.load(out / "checkpoint.pt", weights_only=False)["iteration"] == reached
    assert (source / "checkpoint.pt").read_bytes() == before  # the source run is untouched
    with pytest.raises(ValueError, match="minutes"):
        run_session(source, out, minutes=MAX_MINUTES + 1, cache=cache, device="cpu")


def test_a_run_can_start_from_an_exported_models_weights(prepared, tmp_path):
    from model.runtime.inference import BUNDLED_DIR
    from model.training.onnx_import import load_generator_from_onnx
    from model.training.train import Trainer, train

    bundled = json.loads((BUNDLED_DIR / "model.json").read_text())["config"]
    cfg = Config.from_dict(
        {**bundled, "init_from": str(BUNDLED_DIR), "run_dir": str(tmp_path), "iterations": 2}
    )
    cfg.batch_size, cfg.checkpoint_every = 4, 1
    fresh = Trainer(cfg, prepared)
    expected, _ = load_generator_from_onnx(BUNDLED_DIR)
    for key, value in expected.state_dict().items():
        assert torch.equal(fresh.gen.state_dict()[key], value), key
    assert train(cfg, prepared, progress=False).iteration == 2
    # A model of other sizes cannot start this run: a clear error, before any training.
    with pytest.raises(RuntimeError, match="size mismatch"):
        Trainer(Config.from_dict({**cfg.to_dict(), "content_channels": 96}), prepared)


def test_stylize_train_resume_keeps_the_runs_own_settings(tmp_path):
    import argparse

    from model.training.cli import _config

    run = tmp_path / "run"
    run.mkdir()
    Config(r1_weight=3.0, compile_fk=True, iterations=50).save(run / "config.json")
    args = argparse.Namespace(
        config=None, resume=True, run_dir=str(run), iterations=80, batch_size=None,
        device=None, time_limit_minutes=None, init_from=None, compile_fk=False,
    )  # fmt: skip
    cfg = _config(args)
    assert cfg.r1_weight == 3.0  # from the run's config.json
    assert cfg.iterations == 80 and cfg.compile_fk is False  # the flags given override it
    args.resume = False
    assert _config(args).r1_weight == 0.0  # a new run starts from the defaults


def test_stylize_train_will_not_overwrite_a_run_unless_told(tmp_path, capsys):
    from service.cli import main

    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"a run's checkpoint")
    assert main(["train", "--run-dir", str(run), "--iterations", "1"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (run / "checkpoint.pt").read_bytes() == b"a run's checkpoint"  # untouched


def test_a_run_whose_losses_blow_up_stops_and_keeps_its_last_good_checkpoint(
    prepared, tmp_path, monkeypatch
):
    """Config.divergence_factor: a logged generator loss 1,000 times its recent median (a GAN
    that has blown up, as one run did at 14,170 iterations) stops the run before that step is
    saved."""
    from model.training import train as T

    torch.set_num_threads(1)
    real_step = T.Trainer.step

    def exploding_step(self):
        values = real_step(self)
        if self.iteration > 24:  # a real step, its reported losses made to blow up
            values = {**values, "total": values["total"] * 1000.0}
        return values

    monkeypatch.setattr(T.Trainer, "step", exploding_step)
    cfg = _tiny_config(tmp_path, iterations=60, run_dir=str(tmp_path / "run"))
    cfg.log_every, cfg.checkpoint_every = 2, 8
    with pytest.raises(T.TrainingDiverged, match="diverged at iteration 26"):
        T.train(cfg, prepared, progress=False)
    _, state = T.load_generator(tmp_path / "run" / "checkpoint.pt")
    assert state["iteration"] == 24  # the last save before the blow-up, not after it
    # off: the same run goes to its end
    cfg.divergence_factor, cfg.run_dir = 0.0, str(tmp_path / "off")
    assert T.train(cfg, prepared, progress=False).iteration == 60
    # a loss that is not finite stops it at once, whatever the factor
    with pytest.raises(T.TrainingDiverged, match="nan"):
        T._stop_if_diverged(float("nan"), [], 100.0, 3, tmp_path / "none.pt")
    T._stop_if_diverged(50.0, [1.0] * 9, 10.0, 3, tmp_path / "none.pt")  # too few logs to judge
