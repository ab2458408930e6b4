"""`stylize train-2d`: train E_S^2D alone on what a detector sees (detector-v1).

Starts from an exported model folder (its ONNX weights, model/training/onnx_import.py), keeps
E_C, E_S^3D and F frozen, and trains E_S^2D (the model's own, fine-tuned, or a new one of
other widths from random weights: `channels`) on detector-format views of the training
windows (model/training/detector_views.py: detector keypoint definitions, random perspective
cameras, the measured keypoint noise, dropouts, missing frames, the source frame rate),
prepared exactly as inference prepares tracks. Losses, per window and view:

- joint embedding (eq. 6) against the frozen E_S^3D code of the same window: pulls each 2D
  code onto its own 3D code, which also gives 2D codes the 3D codes' norms;
- style retrieval: cross-entropy of the negative squared distances to the library's style
  codes (styles.json, the per-style means of E_S^3D codes that inference ranks by), so a
  2D code lands nearest its own style even where it cannot reach its window's 3D code.

A share of the views (`mirror_share`) shows the window's mirror image (the same style
performed by someone of the other handedness) with the unmirrored window's targets, so
that a performance and its mirror image read alike.

The 2D normalisation statistics are those of the detector-format views of the training
windows (they replace `pos2d_mean` / `pos2d_std` in the exported stats.npz). A run folder
holds checkpoint.pt (resumable), log.csv and stats2d.npz; `export_2d` writes a model folder
whose only changed files are style_encoder_2d.onnx, stats.npz and model.json.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from model.runtime.inference import DETECTOR_FORMAT, MIN_FRAMES
from model.training.detector_views import Cameras, Noise, detector_views, head_up, mirrored

log = logging.getLogger(__name__)


@dataclass
class Train2dConfig:
    iterations: int = 30000
    batch_size: int = 48
    views: int = 2  # detector views per window and iteration
    lr: float = 3e-4
    lr_final_fraction: float = 0.05  # cosine decay to this share of lr
    alpha_retrieval: float = 1.0
    # Weight of a loss on what the decoder makes of the code: F reads a style code only
    # through its MLP's AdaIN parameters, so matching MLP(z2) to MLP(z3) weighs the code's
    # directions by how much they change an output, where the joint loss weighs all alike.
    alpha_adain: float = 0.0
    retrieval_temperature: float = 4.0  # squared-distance scale of the retrieval softmax
    noise_scale: float = 1.0
    clean_share: float = 0.15  # share of views without keypoint noise
    # Share of views of the window's mirror image (detector_views.mirrored), whose target is
    # still the window's own 3D code: a performance's style does not depend on its handedness.
    mirror_share: float = 0.5
    seed: int = 0
    # E_S^2D's widths, one strided conv each, e.g. [128, 192, 144] (the last is the code
    # size); where they differ from the model's E_S^2D, a new one starts from random weights.
    # [] = the model's own widths (fine-tune it).
    channels: list[int] = field(default_factory=list)
    threads: int = 2
    time_limit_minutes: float = 60.0
    checkpoint_every: int = 200
    log_every: int = 50
    stats_windows: int = 6000
    cameras: dict = field(default_factory=lambda: asdict(Cameras()))


def config_of_run(data: dict) -> Train2dConfig:
    """The Train2dConfig of a run folder's config.json. A run from before mirrored views
    had none (mirror_share 0), whatever today's default."""
    known = {f.name for f in fields(Train2dConfig)}
    values = {"mirror_share": 0.0, **{k: v for k, v in data.items() if k in known}}
    return Train2dConfig(**values)


class Views:
    """Detector-format views of windows of a prepared cache."""

    def __init__(self, prepared, stylizer, noise: Noise, cams: Cameras):
        self.p = prepared
        self.T = int(prepared.meta["window"])
        self.joints = tuple(prepared.meta["joints"])
        self.up = head_up(prepared.features, prepared.parents, self.joints).astype(np.float32)
        self.noise = noise
        self.cams = cams
        self.scale_reference = float(stylizer.stats["pos2d_scale_reference"])
        self.hips_height = float(prepared.offsets[0][1]) if prepared.offsets[0][1] > 10 else 94.0

    def frames(self, rows: np.ndarray) -> np.ndarray:
        return self.p.windows[rows, 1][:, None] + np.arange(self.T)

    def positions(self, rows: np.ndarray) -> np.ndarray:
        return self.p.positions[self.frames(rows)]

    def render(
        self, rows: np.ndarray, rng: np.random.Generator, noisy: bool = True, mirror=None
    ) -> np.ndarray:
        """(N, T, J2, 2) 2D style positions of windows `rows`, one random camera each;
        `mirror` (N,) bool: those windows' mirror images."""
        f = self.frames(rows)
        positions, up = self.p.positions[f], self.up[f]
        if mirror is not None and np.any(mirror):
            positions, up = positions.copy(), up.copy()
            positions[mirror], up[mirror] = mirrored(positions[mirror], up[mirror], self.joints)
        return detector_views(
            positions,
            up,
            self.joints,
            rng,
            self.noise if noisy else None,
            self.scale_reference,
            self.cams,
            self.hips_height,
        )


def checkpoint_widths(state: dict) -> list[int]:
    """E_S^2D's widths in its state_dict (a network's, or a checkpoint's from any run, also
    from before --channels): the output channels of its conv weights (keys
    `model.<i>.1.weight`), first to last."""
    return [int(v.shape[0]) for k, v in state.items() if k.endswith(".1.weight")]


def style2d_widths(gen) -> list[int]:
    """The widths of a generator's E_S^2D."""
    return checkpoint_widths(gen.style_encoder_2d.state_dict())


def new_style_encoder_2d(description: dict, channels: list[int], seed: int):
    """A randomly initialised E_S^2D of the given widths for the model of `description`."""
    import torch

    from model.training.config import Config
    from model.training.networks import StyleEncoder

    cfg = Config.from_dict({**description["config"], "style2d_channels": tuple(channels)})
    torch.manual_seed(seed)
    return StyleEncoder(description["dims"]["pos2d_channels"], cfg, cfg.style2d_channels)


def view_stats(views: Views, rows: np.ndarray, rng, batch: int = 256) -> tuple:
    """Per-channel mean and std (34,) of noisy detector views of `rows`."""
    from model.runtime import representation as rep

    out = [views.render(rows[i : i + batch], rng) for i in range(0, len(rows), batch)]
    x = np.concatenate(out)
    return rep.channel_stats(x.reshape(-1, x.shape[2] * 2))


def lr_at(cfg: Train2dConfig, iteration: int) -> float:
    progress = min(1.0, iteration / max(1, cfg.iterations))
    low = cfg.lr_final_fraction
    return cfg.lr * (low + (1 - low) * 0.5 * (1 + np.cos(np.pi * progress)))


def train_2d(
    model_dir: Path,
    prepared,
    run_dir: Path,
    cfg: Train2dConfig,
    resume: bool = True,
    noise: Noise | None = None,
):
    """Fine-tune E_S^2D of the model in model_dir; returns (generator, stats2d dict)."""
    import torch

    from model.runtime.inference import Stylizer
    from model.training.onnx_import import load_generator_from_onnx

    torch.set_num_threads(cfg.threads)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    stylizer = Stylizer.load(model_dir, threads=1)
    gen, description = load_generator_from_onnx(model_dir)
    ckpt = run_dir / "checkpoint.pt"
    st = torch.load(ckpt, weights_only=False) if resume and ckpt.exists() else None
    saved = checkpoint_widths(st["style_encoder_2d"]) if st is not None else []
    if saved and cfg.channels and list(cfg.channels) != saved:
        raise ValueError(
            f"{ckpt} holds an E_S^2D of widths {saved}, not {list(cfg.channels)}: resume "
            "without --channels, or start over with --restart or another run folder"
        )
    widths = list(cfg.channels or saved or style2d_widths(gen))
    fine_tune = widths == style2d_widths(gen)
    if not fine_tune:
        gen.style_encoder_2d = new_style_encoder_2d(description, widths, cfg.seed)
    if st is None:  # what this run starts from, for the export's record (run_record)
        previous = description.get("export", {}).get("style_encoder_2d")
        start = (previous or "the model's own E_S^2D") if fine_tune else "random weights"
        (run_dir / STARTED_FROM).write_text(json.dumps(start, indent=1) + "\n")
    cfg.channels = widths  # recorded in config.json and the checkpoint
    enc2d, enc3d, mlp = gen.style_encoder_2d, gen.style_encoder_3d, gen.decoder.mlp
    enc3d.requires_grad_(False)
    mlp.requires_grad_(False)  # gradients still flow through it to E_S^2D
    noise = noise or Noise.load()
    noise = Noise(**{**asdict(noise), "scale": cfg.noise_scale})
    views = Views(prepared, stylizer, noise, Cameras(**cfg.cameras))
    rng = np.random.default_rng(cfg.seed)
    train_rows = np.flatnonzero(~prepared.window_is_test)
    wstyle = prepared.style_index[prepared.windows[:, 0]]
    by_style = [train_rows[wstyle[train_rows] == s] for s in range(len(prepared.styles))]
    by_style = [(s, r) for s, r in enumerate(by_style) if len(r)]

    stats_path = run_dir / "stats2d.npz"
    if stats_path.exists():
        with np.load(stats_path) as z:
            q_mean, q_std = z["pos2d_mean"], z["pos2d_std"]
    else:
        sample = rng.choice(train_rows, min(cfg.stats_windows, len(train_rows)), replace=False)
        q_mean, q_std = view_stats(views, sample, np.random.default_rng(cfg.seed + 1))
        np.savez(stats_path, pos2d_mean=q_mean, pos2d_std=q_std)
    p_mean = torch.as_tensor(stylizer.stats["pos3d_mean"])
    p_std = torch.as_tensor(stylizer.stats["pos3d_std"])
    q_mean_t, q_std_t = torch.as_tensor(q_mean), torch.as_tensor(q_std)
    library = torch.as_tensor(np.stack([stylizer.library_code(s) for s in prepared.styles]))

    opt = torch.optim.Adam(enc2d.parameters(), lr=cfg.lr)
    iteration = 0
    if st is not None:
        enc2d.load_state_dict(st["style_encoder_2d"])
        opt.load_state_dict(st["opt"])
        rng.bit_generator.state = st["rng"]
        iteration = st["iteration"]
        log.info("resumed at iteration %d", iteration)
    if iteration < cfg.iterations:  # an export-only call (--iterations 0) keeps the record
        (run_dir / "config.json").write_text(json.dumps(asdict(cfg), indent=1))

    def save():
        tmp = ckpt.with_suffix(".tmp")
        state = {
            "iteration": iteration,
            "style_encoder_2d": enc2d.state_dict(),
            "opt": opt.state_dict(),
            "rng": rng.bit_generator.state,
            "config": asdict(cfg),
        }
        torch.save(state, tmp)
        os.replace(tmp, ckpt)

    log_path = run_dir / "log.csv"
    header = ["iteration", "loss", "joint", "retrieval", "accuracy", "adain", "lr", "seconds"]
    new_log = not log_path.exists() or iteration == 0
    if not new_log:  # a log from before a column was added: rewritten with it left blank
        with open(log_path, newline="") as old:
            logged = list(csv.DictReader(old))
        if logged and list(logged[0]) != header:
            with open(log_path, "w", newline="") as fresh:
                rewriter = csv.DictWriter(fresh, header)
                rewriter.writeheader()
                rewriter.writerows({k: r.get(k, "") for k in header} for r in logged)
    fh = open(log_path, "w" if new_log else "a", newline="")
    writer = csv.writer(fh)
    if new_log:
        writer.writerow(header)
    started = time.time()
    sums = np.zeros(5)
    count = 0
    enc2d.train()
    try:
        while iteration < cfg.iterations:
            if (time.time() - started) / 60 > cfg.time_limit_minutes:
                log.info("time limit reached at iteration %d", iteration)
                break
            for group in opt.param_groups:
                group["lr"] = lr_at(cfg, iteration)
            picks = rng.integers(len(by_style), size=cfg.batch_size)
            rows = np.array([rng.choice(by_style[i][1]) for i in picks])
            labels = torch.as_tensor([by_style[i][0] for i in picks])
            p3 = torch.as_tensor(views.positions(rows))
            with torch.no_grad():
                z3 = enc3d(((p3.flatten(2) - p_mean) / p_std).transpose(1, 2))
            rep_rows = np.tile(rows, cfg.views)
            flip = rng.random(len(rep_rows)) < cfg.mirror_share if cfg.mirror_share > 0 else None
            v = views.render(rep_rows, rng, mirror=flip)
            clean = rng.random(len(rep_rows)) < cfg.clean_share
            if clean.any():
                v[clean] = views.render(
                    rep_rows[clean], rng, noisy=False, mirror=None if flip is None else flip[clean]
                )
            x = ((torch.as_tensor(v).flatten(2) - q_mean_t) / q_std_t).transpose(1, 2)
            z2 = enc2d(x).view(cfg.views, cfg.batch_size, -1)
            joint = (z2 - z3[None]).pow(2).sum(-1).mean()
            d = (z2.reshape(-1, z2.shape[-1])[:, None] - library[None]).pow(2).sum(-1)
            logits = -d / cfg.retrieval_temperature
            target = labels.repeat(cfg.views)
            retrieval = torch.nn.functional.cross_entropy(logits, target)
            loss = joint + cfg.alpha_retrieval * retrieval
            # summed over the parameters like the joint loss over the code (logged when off)
            with torch.set_grad_enabled(cfg.alpha_adain > 0):
                adain = (mlp(z2) - mlp(z3)[None]).pow(2).sum(-1).mean()
            if cfg.alpha_adain > 0:
                loss = loss + cfg.alpha_adain * adain
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            iteration += 1
            acc = float((logits.argmax(1) == target).float().mean())
            sums += [loss.item(), joint.item(), retrieval.item(), acc, adain.item()]
            count += 1
            if iteration % cfg.log_every == 0:
                mean = sums / count
                writer.writerow(
                    [iteration, *(f"{m:.4f}" for m in mean), f"{lr_at(cfg, iteration):.2e}",
                     f"{time.time() - started:.0f}"]
                )  # fmt: skip
                fh.flush()
                log.info(
                    "it %d loss %.3f joint %.3f retrieval %.3f acc %.3f adain %.4f (%.0f s)",
                    iteration, *mean, time.time() - started,
                )  # fmt: skip
                sums[:] = 0
                count = 0
            if iteration % cfg.checkpoint_every == 0:
                save()
    finally:
        save()
        fh.close()
    enc2d.eval()
    return gen, {"pos2d_mean": q_mean, "pos2d_std": q_std}, iteration


STARTED_FROM = "started_from.json"  # in the run folder, written when the run starts


def run_record(run_dir: Path, iteration: int) -> dict:
    """model.json's record of a train-2d export: the run, its settings and what it started
    from ("random weights", or the record of the E_S^2D it fine-tuned: a chain of runs)."""
    run_dir = Path(run_dir)
    record: dict = {"trained_by": "stylize train-2d", "iterations": iteration, "run": str(run_dir)}
    if (run_dir / "config.json").exists():  # the run's own settings
        record["config"] = json.loads((run_dir / "config.json").read_text())
    if (run_dir / STARTED_FROM).exists():  # runs from before 2026-12-23 lack it
        record["started_from"] = json.loads((run_dir / STARTED_FROM).read_text())
    return record


def export_2d(gen, stats2d: dict, model_dir: Path, out_dir: Path, record: dict) -> dict:
    """A copy of model_dir with the fine-tuned style_encoder_2d.onnx, the detector-format
    2D statistics in stats.npz and model.json's `style2d_format`; the other networks are
    copied byte for byte. Checks the ONNX file against torch first; returns model.json."""

    from model.training.export import _graphs, export_graph
    from model.training.onnx_import import max_difference

    model_dir, out_dir = Path(model_dir), Path(out_dir)
    if out_dir.resolve() != model_dir.resolve():
        shutil.copytree(model_dir, out_dir, dirs_exist_ok=True)
    description = json.loads((model_dir / "model.json").read_text())
    graph = next(g for g in _graphs(gen, description["dims"]) if g[0] == "style_encoder_2d")
    name = graph[0]
    export_graph(graph, out_dir)
    rng = np.random.default_rng(0)
    worst = max(
        max_difference(
            gen,
            out_dir,
            name,
            {
                "positions2d": rng.standard_normal(
                    (2, description["dims"]["pos2d_channels"], t)
                ).astype(np.float32)
            },
        )  # fmt: skip
        for t in (MIN_FRAMES, 32, 150, 600)
    )
    if worst > 1e-4:
        raise RuntimeError(f"style_encoder_2d.onnx differs from torch by {worst:.2e}")
    with np.load(model_dir / "stats.npz") as z:
        stats = {k: z[k] for k in z.files}
    stats.update({k: np.asarray(v, np.float32) for k, v in stats2d.items()})
    np.savez(out_dir / "stats.npz", **stats)
    description["style2d_format"] = DETECTOR_FORMAT
    widths = style2d_widths(gen)  # what load_generator_from_onnx rebuilds the network from
    if widths == list(description["config"]["style_channels"]):
        description["config"].pop("style2d_channels", None)
    else:
        description["config"]["style2d_channels"] = widths
    description.setdefault("export", {})["style_encoder_2d"] = {
        **record,
        "max_abs_difference_torch_onnx": worst,
    }
    (out_dir / "model.json").write_text(json.dumps(description, indent=1) + "\n")
    return description
