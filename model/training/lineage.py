"""A lineage: one training run that goes on across machines, its state kept in git.

A machine here lasts one stretch of work, so a run folder (train.py) dies with it. A lineage
folder holds what is needed to continue the run on any fresh clone, small enough to commit
once per stretch of work:

    model/lineage/<name>/
        config.json   the recipe (Config). Fixed for the lineage's life, but for the start of
                      its final decay (`stylize train --lineage DIR --start-final-decay`).
        state.npz     the rest, in one file replaced atomically: the generator (E_C, E_S^3D,
                      E_S^2D, F), its moving average and the discriminator in float16; the
                      iteration, the windows seen, the moving average's update count; the
                      numpy and torch RNG states; the hash of the data split it trains on.
                      Adam's moments are not kept (they would more than double the size): a
                      continuation re-estimates them first over REWARM_ITERATIONS steps at a
                      learning rate of 0, which move nothing else.
        log.csv       append-only: a row every log_every iterations (losses), one at each
                      session's start and end (machine, threads), one per milestone (every
                      MILESTONE_WINDOWS windows) and one per evaluation of a milestone.

The learning rate of a lineage is constant (Config.lr_schedule "constant") until its final
decay is started explicitly: nothing here ends by itself.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
import platform
import signal
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch

from model.training.config import Config
from model.training.data import Prepared, save_stats
from model.training.train import (
    LOSS_NAMES,
    Trainer,
    TrainingDiverged,
    model_description,
    pick_device,
)

log = logging.getLogger(__name__)

FORMAT = "stylize-lineage/1"
REWARM_ITERATIONS = 100  # Adam's second moment from 100 gradients (bias-corrected)
MILESTONE_WINDOWS = 1_280_000  # 1/10 of the authors' 12.8 M (100k iterations at batch 128)
# The figures an evaluation row holds: keys of evaluate.py's report["summary"]["values"]
# (upright_walk_added_lean_deg, a dict per style, is flattened to one column per style).
FIGURES = (
    "style_accuracy_3d",
    "style_accuracy_3d_training_takes",
    "residual_style_accuracy_3d",
    "content_mpjpe_cm",
    "content_classifier_transfer",
    "hf_ratio",
    "xia_hf_ratio",
    "xia_strength_0_lean_change_deg",
    "foot_skating_cm_s_cleaned",
    "added_lean_sad_deg",
    "added_lean_elderly_deg",
    "added_lean_exhausted_deg",
)
COLUMNS = (
    "kind",  # train | rewarm | start | end | milestone | evaluation
    "iteration",
    "windows",
    "train_s",  # training seconds of the lineage so far, over every session
    "utc",
    "machine",
    "threads",
    "it_per_s",
    *LOSS_NAMES,
    *FIGURES,
    "note",
)


# --- what a lineage trains on and where -------------------------------------------------


def split_hash(prepared: Prepared) -> str:
    """sha256 of the data a lineage trains on: its clips (name, frames), windows and which
    of them are held out. A continuation on other data is refused."""
    h = hashlib.sha256()
    h.update(json.dumps([(c["name"], c["frames"]) for c in prepared.meta["clips"]]).encode())
    h.update(np.ascontiguousarray(prepared.windows, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(prepared.window_is_test, dtype=bool).tobytes())
    return h.hexdigest()


def machine_name(device: torch.device) -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one), and the GPU's."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} + {cpu}"
    return cpu


# --- state.npz ---------------------------------------------------------------------------

_NETWORKS = ("generator", "generator_average", "discriminator")


def _modules(trainer: Trainer) -> dict[str, torch.nn.Module]:
    found = {"generator": trainer.gen, "discriminator": trainer.dis}
    if trainer.gen_average is not None:
        found["generator_average"] = trainer.gen_average
    return found


def pack(trainer: Trainer, split: str) -> dict[str, np.ndarray]:
    """The arrays of state.npz: parameters in float16, buffers as they are, the RNG states
    and a JSON record of the counters."""
    arrays: dict[str, np.ndarray] = {}
    for name, module in _modules(trainer).items():
        buffers = {n for n, _ in module.named_buffers()}
        for key, value in module.state_dict().items():
            value = value.detach().cpu()
            if key not in buffers:
                value = value.to(torch.float16)
            arrays[f"{name}/{key}"] = value.numpy()
    arrays["torch_rng"] = trainer.torch_rng.get_state().numpy()
    arrays["torch_global_rng"] = torch.get_rng_state().numpy()
    record = {
        "format": FORMAT,
        "iteration": trainer.iteration,
        "windows_seen": trainer.windows_seen,
        "average_updates": trainer.average_updates,
        "numpy_rng": trainer.rng.bit_generator.state,
        "split_sha256": split,
    }
    arrays["record"] = np.array(json.dumps(record))
    return arrays


def read_record(path: Path) -> dict:
    """The counters of a state.npz (iteration, windows_seen, ...)."""
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["record"]))


def write_state(trainer: Trainer, folder: Path, split: str) -> None:
    tmp = folder / "state.tmp.npz"
    np.savez_compressed(tmp, **pack(trainer, split))  # type: ignore[arg-type]
    os.replace(tmp, folder / "state.npz")  # atomic: a kill leaves the old state or the new


def restore(trainer: Trainer, path: Path, split: str) -> None:
    """Load a state.npz into a freshly built Trainer (optimisers left new: see rewarm)."""
    with np.load(path, allow_pickle=False) as z:
        record = json.loads(str(z["record"]))
        if record.get("format") != FORMAT:
            raise ValueError(f"{path}: not a {FORMAT} state (format {record.get('format')!r})")
        if record["split_sha256"] != split:
            raise ValueError(
                f"{path}: the lineage trains on data with split hash "
                f"{record['split_sha256'][:12]}, the prepared cache has {split[:12]}: run "
                "`stylize data prepare` on the same archives and model/training/split.json"
            )
        for name, module in _modules(trainer).items():
            prefix = f"{name}/"
            keys = [k for k in z.files if k.startswith(prefix)]
            if not keys and name == "generator_average":  # the average turned on later
                module.load_state_dict(trainer.gen.state_dict())
                continue
            own = module.state_dict()
            loaded = {
                k[len(prefix) :]: torch.from_numpy(z[k]).to(own[k[len(prefix) :]].dtype)
                for k in keys
            }
            module.load_state_dict(loaded)
        trainer.torch_rng.set_state(torch.from_numpy(z["torch_rng"].copy()))
        torch.set_rng_state(torch.from_numpy(z["torch_global_rng"].copy()))
    trainer.rng.bit_generator.state = record["numpy_rng"]
    trainer.iteration = int(record["iteration"])
    trainer.windows_seen = int(record["windows_seen"])
    trainer.average_updates = int(record["average_updates"])


# --- log.csv -----------------------------------------------------------------------------


def read_log(folder: Path) -> list[dict]:
    path = folder / "log.csv"
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def append_log(folder: Path, rows: list[dict]) -> None:
    path = folder / "log.csv"
    new = not path.exists()
    if not new:
        _upgrade_header(path)
    with open(path, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        if new:
            w.writeheader()
        w.writerows(rows)


def _upgrade_header(path: Path) -> None:
    """A log written with other COLUMNS (an older version of this module) is rewritten once
    with today's, every value kept under its name; a column that holds values and is gone
    from COLUMNS is refused rather than lost."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) == COLUMNS:
            return
        rows = list(reader)
    lost = {k for r in rows for k, v in r.items() if v and k not in COLUMNS}
    if lost:
        raise ValueError(f"{path}: columns {sorted(lost)} hold values and are not in COLUMNS")
    tmp = path.with_suffix(".tmp.csv")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows({k: r.get(k, "") for k in COLUMNS} for r in rows)
    os.replace(tmp, path)


def trained_seconds(folder: Path) -> float:
    """The lineage's training seconds so far: the last row's train_s."""
    timed = [r["train_s"] for r in read_log(folder) if r.get("train_s")]
    return float(timed[-1]) if timed else 0.0


# --- the loop ----------------------------------------------------------------------------


def create(folder: Path, cfg: Config) -> None:
    """A new lineage folder holding only its recipe; its first session starts at iteration 0."""
    if (folder / "config.json").exists():
        raise FileExistsError(f"{folder} already holds a lineage")
    if cfg.lr_schedule != "constant":
        raise ValueError(
            'a lineage has no declared end: its config needs "lr_schedule": "constant" '
            "(the final decay is started explicitly)"
        )
    folder.mkdir(parents=True, exist_ok=True)
    cfg.save(folder / "config.json")


def start_final_decay(folder: Path, iterations: int | None = None) -> int:
    """Start the lineage's final decay at its current iteration (written into config.json);
    returns that iteration. Refused when it has started already."""
    cfg = Config.load(folder / "config.json")
    if cfg.lr_decay_from > 0:
        raise ValueError(f"{folder}: the final decay started at iteration {cfg.lr_decay_from}")
    state = folder / "state.npz"
    at = read_record(state)["iteration"] if state.exists() else 0
    cfg.lr_decay_from = max(at, 1)
    if iterations is not None:
        cfg.lr_decay_iterations = iterations
    cfg.save(folder / "config.json")
    return cfg.lr_decay_from


@contextmanager
def _stop_on_signals():
    """Yields a one-element list that turns [True] on SIGTERM or SIGINT (the loop then ends
    after its current iteration and writes its state); handlers restored on exit."""
    stop = [False]

    def handler(signum, frame):  # noqa: ARG001
        log.info("signal %d: stopping after this iteration", signum)
        stop[0] = True

    try:
        old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    except ValueError:  # not the main thread: no handlers can be set
        old = {}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def continue_lineage(
    folder: Path,
    prepared: Prepared,
    minutes: float,
    save_every_minutes: float = 10.0,
    device: str | None = None,
    threads: int | None = None,
    max_iterations: int | None = None,
    snapshot_dir: Path | None = None,
    milestone_windows: int = MILESTONE_WINDOWS,
) -> Trainer:
    """Train the lineage in `folder` for `minutes` of wall time from when its networks are
    built (the re-warm included), or until SIGTERM/SIGINT, or `max_iterations` more
    iterations; its state is written every `save_every_minutes` and at the end. At each
    milestone, a run folder that `stylize export` and `stylize evaluate` read is written
    under `snapshot_dir` (default: none)."""
    folder = Path(folder)
    cfg = Config.load(folder / "config.json")
    if device is not None:
        cfg.device = device
    if threads is not None:
        cfg.num_threads = threads
    torch.set_num_threads(cfg.num_threads)
    with _stop_on_signals() as stop:
        trainer = Trainer(cfg, prepared, pick_device(cfg.device))
        split = split_hash(prepared)
        state_path = folder / "state.npz"
        resumed = state_path.exists()
        if resumed:
            restore(trainer, state_path, split)
        base = {"machine": machine_name(trainer.device), "threads": torch.get_num_threads()}
        train_s = trained_seconds(folder)

        def row(kind: str, **values) -> dict:
            return {
                "kind": kind,
                "iteration": trainer.iteration,
                "windows": trainer.windows_seen,
                "train_s": round(train_s, 1),
                "utc": _now(),
                **base,
                **values,
            }

        pending = [row("start", note="continued" if resumed else "new")]
        deadline = time.time() + 60 * minutes  # from here: building the networks is not training
        if resumed:  # Adam's moments were not kept: estimate them before stepping
            t = time.time()
            for _ in range(REWARM_ITERATIONS):
                trainer.step(rewarm=True)
            train_s += time.time() - t
            pending.append(row("rewarm", note=f"{REWARM_ITERATIONS} steps at lr 0"))
        sums, count = dict.fromkeys(LOSS_NAMES, 0.0), 0
        t_rows = t_save = time.time()
        recent: list[float] = []
        done = 0
        while not stop[0] and time.time() < deadline:
            if max_iterations is not None and done >= max_iterations:
                break
            t = time.time()
            values = trainer.step()
            train_s += time.time() - t
            done += 1
            for k, v in values.items():
                sums[k] += v
            count += 1
            if trainer.iteration % cfg.log_every == 0:
                now = time.time()
                means = {k: round(sums[k] / count, 6) for k in LOSS_NAMES}
                rate = round(count / (now - t_rows), 3)
                pending.append(row("train", it_per_s=rate, **means))
                log.info(
                    "iteration %d, %d windows, %.2f it/s, total loss %.4f",
                    trainer.iteration, trainer.windows_seen, rate, means["total"],
                )  # fmt: skip
                if not np.isfinite(means["total"]) or (
                    len(recent) >= 10 and means["total"] > cfg.divergence_factor * np.median(recent)
                ):
                    # the state on disk is the last good one: keep it, log what happened
                    pending.append(row("end", note=f"diverged: total loss {means['total']:.4g}"))
                    append_log(folder, pending)
                    raise TrainingDiverged(
                        f"lineage diverged at iteration {trainer.iteration} (total loss "
                        f"{means['total']:.4g}); its last state in {state_path} is kept"
                    )
                recent = [*recent[-49:], means["total"]]
                sums, count, t_rows = dict.fromkeys(LOSS_NAMES, 0.0), 0, now
            milestone = trainer.windows_seen // milestone_windows > (
                (trainer.windows_seen - cfg.batch_size) // milestone_windows
            )
            if milestone:
                pending.append(row("milestone"))
                if snapshot_dir is not None:
                    to_run_folder(trainer, Path(snapshot_dir) / f"windows_{trainer.windows_seen}")
            if milestone or time.time() - t_save >= 60 * save_every_minutes:
                write_state(trainer, folder, split)
                append_log(folder, pending)  # rows only after the state they lead to
                pending, t_save = [], time.time()
        write_state(trainer, folder, split)
        pending.append(row("end", note="signal" if stop[0] else "time or iteration limit"))
        append_log(folder, pending)
    log.info(
        "lineage %s: iteration %d, %d windows, %.2f h of training",
        folder,
        trainer.iteration,
        trainer.windows_seen,
        train_s / 3600,
    )
    return trainer


def to_run_folder(trainer: Trainer, out: Path) -> Path:
    """A run folder (train.py's layout: checkpoint.pt, config.json, model.json, stats.npz) of
    the trainer's state, for `stylize export` and `stylize evaluate`."""
    out.mkdir(parents=True, exist_ok=True)
    trainer.save(out / "checkpoint.pt")
    trainer.cfg.save(out / "config.json")
    description = model_description(trainer.cfg, trainer.prepared)
    (out / "model.json").write_text(json.dumps(description, indent=1) + "\n")
    save_stats(trainer.prepared, out / "stats.npz")
    return out


def export_run_folder(folder: Path, prepared: Prepared, out: Path) -> Path:
    """The lineage's current state as a run folder (see to_run_folder)."""
    cfg = Config.load(Path(folder) / "config.json")
    cfg.device = "cpu"
    trainer = Trainer(cfg, prepared, torch.device("cpu"))
    restore(trainer, Path(folder) / "state.npz", split_hash(prepared))
    return to_run_folder(trainer, out)


def figures_of(summary_values: dict) -> dict:
    """The FIGURES of an evaluation report's summary values, rounded for the log."""
    flat = dict(summary_values)
    for style, lean in flat.pop("upright_walk_added_lean_deg", {}).items():
        flat[f"added_lean_{style}_deg"] = lean
    return {k: round(float(flat[k]), 4) for k in FIGURES if flat.get(k) is not None}


def evaluate_state(
    folder: Path,
    cache: Path,
    work: Path,
    run_folder: Path | None = None,
    classifier_cache: Path | None = None,
    quick: bool = False,
) -> dict:
    """The fixed evaluation (evaluate.py: held-out takes, upright walks, the Xia samples of
    another rig) of a milestone's run folder, or of the lineage's current state, exported to
    ONNX under `work`; its figures are appended to log.csv as an "evaluation" row."""
    from model.training.data import load
    from model.training.evaluate import evaluate
    from model.training.export import export_model
    from model.training.library import build_library, build_spread

    folder, work = Path(folder), Path(work)
    prepared = load(cache)
    if run_folder is None:
        run_folder = export_run_folder(folder, prepared, work / "run")
    checkpoint = torch.load(run_folder / "checkpoint.pt", map_location="cpu", weights_only=False)
    export_model(run_folder / "checkpoint.pt", work / "model")
    build_library(work / "model", cache)  # the named styles the evaluation transfers to
    build_spread(work / "model", cache)
    report = evaluate(
        work / "model",
        cache,
        work / "eval",
        prepared=prepared,
        quick=quick,
        classifier_cache=classifier_cache,
    )
    figures = figures_of(report["summary"]["values"])
    row = {
        "kind": "evaluation",
        "iteration": checkpoint["iteration"],
        "windows": checkpoint["windows_seen"],
        "train_s": round(trained_seconds(folder), 1),
        "utc": _now(),
        "machine": machine_name(torch.device("cpu")),
        "threads": torch.get_num_threads(),
        **figures,
        "note": "quick" if quick else "",
    }
    append_log(folder, [row])
    return figures


def plot(folder: Path, out: Path) -> Path:
    """One PNG: every loss of the `train` rows and every figure of the `evaluation` rows
    against the windows seen (the curve issue 38's target asks for)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_log(folder)
    train = [r for r in rows if r["kind"] == "train"]
    evaluated = [r for r in rows if r["kind"] == "evaluation"]
    figures = [k for k in FIGURES if any(r.get(k) for r in evaluated)]
    panels = [*LOSS_NAMES, *figures]
    cols = 4
    fig, axes = plt.subplots(
        -(-len(panels) // cols), cols, figsize=(16, 3 * -(-len(panels) // cols))
    )
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, panels, strict=False):
        source = train if name in LOSS_NAMES else evaluated
        points = [(int(r["windows"]) / 1e6, float(r[name])) for r in source if r.get(name)]
        if points:
            x, y = np.array(points).T
            ax.plot(
                x, y, lw=0.6 if source is train else 1.5, marker=None if source is train else "o"
            )
            if source is train and len(y) >= 20:  # a running mean to read the trend
                k = max(5, len(y) // 50)
                ax.plot(x[k - 1 :], np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.5)
        ax.set_title(name if name in LOSS_NAMES else f"{name} (evaluation)", fontsize=9)
        ax.set_xlabel("windows seen (millions)")
    fig.suptitle(f"lineage {Path(folder).name}")
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out
