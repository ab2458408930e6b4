"""A lineage (model/training/lineage.py): created, stopped and continued in a new process's
way (a fresh Trainer from the folder alone), its log appended to, SIGTERM honoured, other
data refused, the schedule that only decays when told."""

import csv
import os
import signal
import threading

import numpy as np
import pytest
import torch

from model.training import lineage
from model.training.config import Config
from model.training.train import Trainer

pytestmark = [pytest.mark.torch, pytest.mark.slow]


def _recipe(**kw) -> Config:
    base = dict(
        lr_schedule="constant",
        batch_size=6,
        log_every=5,
        lr=1e-3,
        lr_dis=1e-3,
        ema_decay=0.9,
        disc_input="both",  # D with a buffer (its velocity scale), as the lineage's recipe
        num_threads=1,
        device="cpu",
    )
    base.update(kw)
    return Config(**base)


def _rows(folder):
    with open(folder / "log.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_constant_schedule_decays_only_once_started():
    cfg = Config(lr_schedule="constant", iterations=100, lr_final_fraction=0.1)
    assert cfg.lr_scale(0) == cfg.lr_scale(100) == cfg.lr_scale(10**7) == 1.0  # no end
    cfg.lr_decay_from, cfg.lr_decay_iterations = 1000, 100
    assert cfg.lr_scale(1000) == 1.0
    assert cfg.lr_scale(1050) == pytest.approx(0.55)
    assert cfg.lr_scale(1100) == cfg.lr_scale(5000) == pytest.approx(0.1)  # the floor
    with pytest.raises(ValueError, match="lr_schedule"):
        Config(lr_schedule="cosine")


def test_a_lineage_needs_a_schedule_without_an_end(tmp_path):
    with pytest.raises(ValueError, match="constant"):
        lineage.create(tmp_path / "l", Config())
    lineage.create(tmp_path / "l", _recipe())
    with pytest.raises(FileExistsError):
        lineage.create(tmp_path / "l", _recipe())


def test_the_state_round_trips_at_float16_precision(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    trainer = lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=7)
    assert (trainer.iteration, trainer.windows_seen, trainer.average_updates) == (7, 42, 7)
    fresh = Trainer(_recipe(), prepared_data)
    lineage.restore(fresh, folder / "state.npz", lineage.split_hash(prepared_data))
    assert (fresh.iteration, fresh.windows_seen, fresh.average_updates) == (7, 42, 7)
    for a, b in (
        (trainer.gen, fresh.gen),
        (trainer.gen_average, fresh.gen_average),
        (trainer.dis, fresh.dis),
    ):
        for x, y in zip(a.parameters(), b.parameters(), strict=True):
            # float16: 11 significant bits
            assert torch.allclose(x, y, rtol=2**-10, atol=1e-7)
    assert float(fresh.dis.velocity_scale) == float(trainer.dis.velocity_scale)  # buffer
    # the random streams go on where they stopped
    assert fresh.rng.random() == trainer.rng.random()
    assert torch.equal(
        torch.rand(3, generator=fresh.torch_rng), torch.rand(3, generator=trainer.torch_rng)
    )
    # and the file stays small: parameters in float16, no optimiser moments
    params = sum(
        p.numel() for m in (trainer.gen, trainer.gen_average, trainer.dis) for p in m.parameters()
    )
    assert (folder / "state.npz").stat().st_size < 2 * params * 1.05


def test_a_stopped_lineage_continues_where_it_stopped(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=10)
    first = (folder / "log.csv").read_text()
    before = lineage.read_record(folder / "state.npz")
    again = lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=10)
    assert again.iteration == 20 and again.windows_seen == 120
    assert (folder / "log.csv").read_text().startswith(first)  # append-only
    kinds = [r["kind"] for r in _rows(folder)]
    assert kinds == ["start", "train", "train", "end", "start", "rewarm", "train", "train", "end"]
    rows = _rows(folder)
    assert [int(r["iteration"]) for r in rows if r["kind"] == "train"] == [5, 10, 15, 20]
    train_s = [float(r["train_s"]) for r in rows]
    assert train_s == sorted(train_s) and train_s[-1] > 0
    assert all(r["machine"] and r["threads"] == "1" for r in rows)
    assert before["iteration"] == 10

    # the re-warm moves Adam's moments only: weights, average and counters stay
    trainer = Trainer(_recipe(), prepared_data)
    lineage.restore(trainer, folder / "state.npz", lineage.split_hash(prepared_data))
    weights = [p.detach().clone() for p in trainer.gen.parameters()]
    average = [p.detach().clone() for p in trainer.gen_average.parameters()]
    for _ in range(3):
        trainer.step(rewarm=True)
    assert trainer.iteration == 20 and trainer.average_updates == 20
    assert all(torch.equal(a, b) for a, b in zip(weights, trainer.gen.parameters(), strict=True))
    assert all(
        torch.equal(a, b) for a, b in zip(average, trainer.gen_average.parameters(), strict=True)
    )
    assert trainer.opt_gen.state  # the moments exist now
    losses = [trainer.step()["con"] for _ in range(5)]
    assert all(np.isfinite(losses))


def test_a_lineage_refuses_other_data(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=2)
    trainer = Trainer(_recipe(), prepared_data)
    with pytest.raises(ValueError, match="split hash"):
        lineage.restore(trainer, folder / "state.npz", "0" * 64)


def test_sigterm_stops_the_lineage_cleanly_with_its_state(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    handler = signal.getsignal(signal.SIGTERM)
    timer = threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        trainer = lineage.continue_lineage(folder, prepared_data, minutes=10)
    finally:
        timer.cancel()
    assert trainer.iteration > 0
    assert lineage.read_record(folder / "state.npz")["iteration"] == trainer.iteration
    assert _rows(folder)[-1]["kind"] == "end" and _rows(folder)[-1]["note"] == "signal"
    assert signal.getsignal(signal.SIGTERM) is handler  # given back


def test_milestones_write_a_run_folder_that_export_reads(prepared_data, tmp_path):
    from model.training.export import export_model

    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    lineage.continue_lineage(
        folder,
        prepared_data,
        minutes=5,
        max_iterations=8,
        snapshot_dir=tmp_path / "snapshots",
        milestone_windows=24,  # every 4 iterations of 6 windows
    )
    milestones = [r for r in _rows(folder) if r["kind"] == "milestone"]
    assert [int(r["windows"]) for r in milestones] == [24, 48]
    run = tmp_path / "snapshots" / "windows_48"
    record = export_model(run / "checkpoint.pt", tmp_path / "model")
    assert record["iteration"] == 8


def test_start_final_decay_is_explicit_and_once(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=3)
    assert lineage.start_final_decay(folder, iterations=50) == 3
    cfg = Config.load(folder / "config.json")
    assert (cfg.lr_decay_from, cfg.lr_decay_iterations) == (3, 50)
    assert cfg.lr_scale(28) == pytest.approx(1 - 0.5 * 0.9)
    with pytest.raises(ValueError, match="started at iteration 3"):
        lineage.start_final_decay(folder)


def test_the_gpu_session_continues_a_copy_of_the_lineage(tmp_path):
    """The borrowed-GPU script, on the CPU with a budget of seconds: it continues a copy of
    the lineage in --out and leaves the lineage itself as it was."""
    from model.training.data import prepare
    from model.training.gpu_session import run_lineage_session
    from motion.paths import bandai_subset_dir

    torch.set_num_threads(1)
    cache = tmp_path / "cache.npz"
    prepare(Config(), shared=bandai_subset_dir(), out=cache, limit=24, progress=False)
    source = tmp_path / "l"
    lineage.create(source, _recipe())
    before = (source / "config.json").read_bytes()
    out = tmp_path / "out"
    reached = run_lineage_session(source, out, minutes=0.05, cache=cache, device="cpu")
    assert reached > 0 and lineage.read_record(out / "state.npz")["iteration"] == reached
    assert sorted(p.name for p in source.iterdir()) == ["config.json"]  # untouched
    assert (source / "config.json").read_bytes() == before
    assert [r["kind"] for r in _rows(out)][0] == "start"


def test_evaluation_figures_are_logged_and_plotted(prepared_data, tmp_path):
    torch.set_num_threads(1)
    folder = tmp_path / "l"
    lineage.create(folder, _recipe())
    lineage.continue_lineage(folder, prepared_data, minutes=5, max_iterations=10)
    leans = {"sad": 9.0, "elderly": 4.0, "exhausted": -2.0}
    values = {
        "style_accuracy_3d": 0.8,
        "hf_ratio": 1.1,
        "style_classifier_real_test": 0.9,  # not a lineage figure
        "upright_walk_added_lean_deg": leans,
    }
    figures = lineage.figures_of(values)
    assert figures == {
        "style_accuracy_3d": 0.8,
        "hf_ratio": 1.1,
        "added_lean_sad_deg": 9.0,
        "added_lean_elderly_deg": 4.0,
        "added_lean_exhausted_deg": -2.0,
    }
    lineage.append_log(folder, [{"kind": "evaluation", "iteration": 10, "windows": 60, **figures}])
    png = lineage.plot(folder, tmp_path / "lineage.png")
    assert png.stat().st_size > 20_000
    assert _rows(folder)[-1]["added_lean_sad_deg"] == "9.0"


def test_a_log_of_older_columns_is_rewritten_once_with_every_value_kept(tmp_path):
    folder = tmp_path / "l"
    folder.mkdir()
    (folder / "log.csv").write_text(
        "kind,iteration,windows,train_s,total,old_figure,note\n"
        "start,0,0,0.0,,,new\n"
        "train,100,3200,30.5,2.5,,\n"
    )
    lineage.append_log(folder, [{"kind": "end", "iteration": 100, "windows": 3200}])
    rows = _rows(folder)
    assert tuple(rows[0]) == lineage.COLUMNS
    assert [(r["kind"], r["total"], r["note"]) for r in rows] == [
        ("start", "", "new"),
        ("train", "2.5", ""),
        ("end", "", ""),
    ]
    assert lineage.trained_seconds(folder) == 30.5  # the last row that names it
    (folder / "log.csv").write_text("kind,iteration,gone\nstart,0,7\n")
    with pytest.raises(ValueError, match="gone"):
        lineage.append_log(folder, [{"kind": "end"}])
