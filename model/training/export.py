"""Export a trained checkpoint to ONNX: the four networks inference runs, plus their metadata.

`stylize export CHECKPOINT -o DIR` (or `export_model`) writes into DIR:

    content_encoder.onnx    content   (N, 4J, T)  -> content_code (N, 144, T/2)
    style_encoder_3d.onnx   positions3d (N, 3J, T) -> style_code (N, 144)
    style_encoder_2d.onnx   positions2d (N, 2J2, T) -> style_code (N, 144)
    decoder.onnx            content_code, style_code -> rotations (N, 4J, T)   (F with its MLP)
    model.json              the run's model description + the export record
    stats.npz               the run's normalisation statistics and FK skeleton

N and T are dynamic axes, opset 17. The export is checked against torch on random inputs of
several lengths before anything is written, and the largest difference is recorded in
model.json. Needs torch and onnx (the `train` extra); model/runtime/inference.py needs neither.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from model.runtime.inference import DETECTOR_FORMAT, NETWORKS

OPSET = 17
CHECK_LENGTHS = (32, 64, 150, 600)
# The network files of a model folder: the names the runtime loads.
FILES = NETWORKS


def _graphs(gen, dims: dict):
    """(name, module, example inputs, input names, output names, dynamic axes) per file."""
    import torch
    from torch import nn

    class DecoderGraph(nn.Module):
        # Decoder.forward takes (content, style); wrapped so the graph has fixed I/O names.
        def __init__(self, decoder):
            super().__init__()
            self.decoder = decoder

        def forward(self, content_code, style_code):
            return self.decoder(content_code, style_code)

    t = 32
    batch_time = {0: "N", 2: "T"}
    batch = {0: "N"}
    content = torch.randn(1, dims["content_channels"], t)
    positions3d = torch.randn(1, dims["pos3d_channels"], t)
    with torch.no_grad():  # the decoder's example inputs are what the encoders produce
        content_code = gen.content_encoder(content)
        style_code = gen.style_encoder_3d(positions3d)
    return [
        (
            "content_encoder",
            gen.content_encoder,
            (content,),
            ["content"],
            ["content_code"],
            {"content": batch_time, "content_code": {0: "N", 2: "T2"}},
        ),
        (
            "style_encoder_3d",
            gen.style_encoder_3d,
            (positions3d,),
            ["positions3d"],
            ["style_code"],
            {"positions3d": batch_time, "style_code": batch},
        ),
        (
            "style_encoder_2d",
            gen.style_encoder_2d,
            (torch.randn(1, dims["pos2d_channels"], t),),
            ["positions2d"],
            ["style_code"],
            {"positions2d": batch_time, "style_code": batch},
        ),
        (
            "decoder",
            DecoderGraph(gen.decoder),
            (content_code, style_code),
            ["content_code", "style_code"],
            ["rotations"],
            {"content_code": {0: "N", 2: "T2"}, "style_code": batch, "rotations": batch_time},
        ),
    ]


def export_generator(gen, dims: dict, out_dir: Path) -> None:
    """Write the four ONNX files of a Generator (eval mode) into out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    gen.eval()
    for graph in _graphs(gen, dims):
        export_graph(graph, out_dir)


def export_graph(graph: tuple, out_dir: Path) -> None:
    """One of `_graphs`' (name, module, args, inputs, outputs, axes) as its ONNX file."""
    import warnings

    import torch

    name, module, args, inputs, outputs, axes = graph
    module.eval()
    with torch.no_grad(), warnings.catch_warnings():
        # The TorchScript exporter warns about its own deprecation and about IN in "train"
        # mode (our IN is plain ops, it has no running stats): nothing to act on.
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            args,
            str(out_dir / FILES[name]),
            input_names=inputs,
            output_names=outputs,
            dynamic_axes=axes,
            opset_version=OPSET,
            dynamo=False,
            do_constant_folding=True,
        )


def compare_with_torch(
    gen,
    dims: dict,
    model_dir: Path,
    lengths=CHECK_LENGTHS,
    inputs: dict | None = None,
    seed: int = 0,
) -> dict:
    """Largest |ONNX - torch| per network over random inputs (or given `inputs`) per length.

    inputs: optional {"content": [(C, T) arrays], "positions3d": [...], "positions2d": [...]}
    of real, normalised clips, checked next to the random ones.
    """
    import onnxruntime as ort
    import torch

    rng = np.random.default_rng(seed)
    sessions = {
        k: ort.InferenceSession(str(model_dir / f), providers=["CPUExecutionProvider"])
        for k, f in FILES.items()
    }
    worst = dict.fromkeys(FILES, 0.0)

    def check(name, module, feed):
        ours = sessions[name].run(None, {k: v for k, v in feed.items()})[0]
        with torch.no_grad():
            ref = module(*[torch.from_numpy(v) for v in feed.values()]).numpy()
        if ours.shape != ref.shape:
            raise AssertionError(f"{name}: ONNX shape {ours.shape} != torch {ref.shape}")
        worst[name] = max(worst[name], float(np.abs(ours - ref).max()))

    def clips(key, channels):
        out = [rng.standard_normal((2, channels, t)).astype(np.float32) for t in lengths]
        for x in (inputs or {}).get(key, []):
            t = x.shape[-1] - x.shape[-1] % 2
            out.append(np.ascontiguousarray(x[None, :, :t], dtype=np.float32))
        return out

    gen.eval()
    for x in clips("content", dims["content_channels"]):
        check("content_encoder", gen.content_encoder, {"content": x})
        with torch.no_grad():
            z = gen.content_encoder(torch.from_numpy(x))
            # A style code as E_S^3D gives it, for a random clip of the same batch size.
            p = rng.standard_normal((x.shape[0], dims["pos3d_channels"], 32)).astype(np.float32)
            s = gen.style_encoder_3d(torch.from_numpy(p))
        check("decoder", gen.decoder, {"content_code": z.numpy(), "style_code": s.numpy()})
    for x in clips("positions3d", dims["pos3d_channels"]):
        check("style_encoder_3d", gen.style_encoder_3d, {"positions3d": x})
    for x in clips("positions2d", dims["pos2d_channels"]):
        check("style_encoder_2d", gen.style_encoder_2d, {"positions2d": x})
    return worst


def tile(a: np.ndarray, t: int) -> np.ndarray:
    """(C, T0) -> (C, t): cropped, or played back and forth (stays continuous) to length t."""
    reps = -(-t // (2 * a.shape[1]))
    return np.concatenate([a, a[:, ::-1]] * reps, axis=1)[:, :t]


def real_inputs(model_dir: Path, lengths=CHECK_LENGTHS, seed: int = 0) -> dict:
    """Normalised network inputs of real motions (the sample Xia clips, as inference builds
    them from a model folder), tiled or cropped to `lengths`: for compare_with_torch."""
    from model.runtime.inference import Stylizer
    from motion import bvh
    from motion.paths import samples_dir

    stylizer = Stylizer.load(model_dir)
    rng = np.random.default_rng(seed)
    inputs: dict[str, list[np.ndarray]] = {"content": [], "positions3d": [], "positions2d": []}
    for path in sorted((samples_dir() / "bvh").glob("xia_*.bvh")):
        x, _, features = stylizer.content_input(stylizer.canonical(bvh.load(path)))
        p3 = stylizer.positions_3d(features)
        yaw = rng.uniform(-np.pi / 2, np.pi / 2)
        p2 = np.stack([np.cos(yaw) * p3[..., 0] + np.sin(yaw) * p3[..., 2], p3[..., 1]], -1)
        for t in lengths:
            inputs["content"].append(tile(x, t))
            inputs["positions3d"].append(tile(stylizer.style_input_3d(p3), t))
            inputs["positions2d"].append(tile(stylizer.style_input_2d(p2[:, stylizer.joints2d]), t))
    return inputs


def export_model(
    checkpoint: Path,
    out_dir: Path,
    run_dir: Path | None = None,
    tolerance: float = 1e-4,
    live: bool = False,
) -> dict:
    """Export a training checkpoint (and its run's model.json + stats.npz) to out_dir: the
    moving average of the generator's weights where the run kept one, unless `live`.

    The files are written to a temporary folder first and moved into place only after the
    ONNX/torch check passes, so a failed export never leaves a half-updated model folder.
    Returns the export record stored in model.json.
    """
    from model.training.train import load_generator

    checkpoint = Path(checkpoint)
    run_dir = Path(run_dir) if run_dir else checkpoint.parent
    for needed in ("model.json", "stats.npz"):
        if not (run_dir / needed).exists():
            raise FileNotFoundError(f"{run_dir / needed} (the run folder of the checkpoint)")
    gen, state = load_generator(checkpoint, live=live)
    dims = state["dims"]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".export-") as tmp_name:
        tmp = Path(tmp_name)
        export_generator(gen, dims, tmp)
        (tmp / "stats.npz").write_bytes((run_dir / "stats.npz").read_bytes())
        (tmp / "model.json").write_text((run_dir / "model.json").read_text())
        worst = compare_with_torch(gen, dims, tmp)
        worst_real = compare_with_torch(gen, dims, tmp, lengths=(), inputs=real_inputs(tmp))
        for w in (worst, worst_real):
            if max(w.values()) > tolerance:
                raise AssertionError(f"ONNX differs from torch by {w} (> {tolerance})")
        description = json.loads((run_dir / "model.json").read_text())
        record = {
            "opset": OPSET,
            "files": FILES,
            "checkpoint": checkpoint.name,
            "iteration": int(state.get("iteration", 0)),
            "weights": _weights_exported(state, live),
            "max_abs_diff_vs_torch": worst,
            "max_abs_diff_vs_torch_real_inputs": worst_real,
            "checked_lengths": list(CHECK_LENGTHS),
            "real_inputs": "the samples' xia_*.bvh clips, tiled or cropped to the same lengths",
        }
        description["export"] = record
        (tmp / "model.json").write_text(json.dumps(description, indent=1) + "\n")
        for f in [*FILES.values(), "model.json", "stats.npz"]:
            shutil.move(str(tmp / f), str(out_dir / f))
    return record


def _weights_exported(state: dict, live: bool) -> str:
    if live or "generator_average" not in state:
        return "as trained (the checkpoint's live weights)"
    decay = state["config"]["ema_decay"]
    return f"moving average (ema_decay {decay}, over {state['average_updates']} updates)"


def export_untrained(out_dir: Path, clips: list, seed: int = 0) -> dict:
    """A model folder with random weights and statistics from `clips` (canonical Motions):
    the same files as a trained export, for tests and development without a checkpoint."""
    import torch

    from model.runtime import representation as rep
    from model.training.config import Config
    from model.training.data import compute_stats
    from model.training.networks import Generator
    from motion import rotations as R

    cfg = Config()
    skeleton = clips[0].skeleton
    rotations = [c.rotations for c in clips]
    names, parents, offsets = list(skeleton.names), skeleton.parents, skeleton.offsets
    if names[0] == "joint_Root":  # the contract's 21-joint rig: Hips is the root
        rotations = [
            np.concatenate([R.multiply(q[:, :1], q[:, 1:2]), q[:, 2:]], axis=1) for q in rotations
        ]
        names, parents, offsets = names[1:], np.maximum(parents[1:] - 1, -1), offsets[1:]
    feats = [rep.content_features(q, parents, offsets, names)[0] for q in rotations]
    reference = rep.average_rotations(np.concatenate(feats).reshape(-1, len(names), 4))
    feats = [
        rep.content_features(q, parents, offsets, names, reference=reference)[0] for q in rotations
    ]
    features = np.concatenate(feats)
    positions = rep.positions_3d(features, parents, offsets)
    stats = compute_stats(features, positions, names, cfg)
    stats["content_reference"] = reference.astype(np.float32)
    joints2d = [names[i] for i in stats["joints2d"]]
    dims = {
        "content_channels": 4 * len(names),
        "pos3d_channels": 3 * len(names),
        "pos2d_channels": 2 * len(joints2d),
        "num_styles": 1,
    }
    torch.manual_seed(seed)
    gen = Generator(dims["content_channels"], dims["pos3d_channels"], dims["pos2d_channels"], cfg)
    out_dir = Path(out_dir)
    export_generator(gen, dims, out_dir)
    description = {
        "format": "stylize-model/1",
        "config": cfg.to_dict(),
        "dims": dims,
        "fps": cfg.fps,
        "window": cfg.window,
        "step": cfg.step,
        "rotation_joints": names,
        "position_joints": names,
        "style2d_joints": joints2d,
        "parents": [int(p) for p in parents],
        "styles": ["untrained"],
        "stats": "stats.npz",
        "export": {"opset": OPSET, "files": FILES, "untrained": True},
    }
    (out_dir / "model.json").write_text(json.dumps(description, indent=1) + "\n")
    np.savez(out_dir / "stats.npz", parents=parents, offsets=offsets, **stats)
    return {"generator": gen, "dims": dims}


def _train_2d_iterations(record: dict) -> str:
    """'N iterations', with the runs it was fine-tuned on top of (train2d.export_2d's
    started_from chain) where there were any."""
    counts = [record.get("iterations")]
    start = record.get("started_from")
    while isinstance(start, dict):
        counts.append(start.get("iterations"))
        start = start.get("started_from")
    on_joint = " on the jointly trained one" if start == "the model's own E_S^2D" else ""
    if len(counts) == 1:
        return f"{counts[0]} iterations{on_joint}"
    runs = " + ".join(str(c) for c in reversed(counts))
    return f"{runs} iterations, each run fine-tuning the one before{on_joint}"


def model_card(
    model_dir: Path, report: dict | None, run_log: Path | None = None, notes: str = ""
) -> str:
    """MODEL_CARD.md text for an exported model folder: data and license, the training
    config, the export check, and the evaluation report's numbers (as measured)."""
    model_dir = Path(model_dir)
    desc = json.loads((model_dir / "model.json").read_text())
    cfg, export = desc.get("config", {}), desc.get("export", {})
    lines = [
        "# Model card: motion style transfer (Aberman et al. 2020), bundled default model",
        "",
        "## What it is",
        "The four networks of *Unpaired Motion Style Transfer from Video to Animation* "
        "(Aberman, Weng, Lischinski, Cohen-Or, Chen; ACM TOG 39(4), SIGGRAPH 2020), trained "
        "by this project from scratch (no weights of the paper's authors exist here) and "
        "exported to ONNX (opset "
        f"{export.get('opset')}, dynamic batch and time axes): E_C (`content_encoder.onnx`), "
        "E_S^3D (`style_encoder_3d.onnx`), E_S^2D (`style_encoder_2d.onnx`) and F with its "
        "AdaIN MLP (`decoder.onnx`). `model.json` and `stats.npz` hold the configuration, joint "
        "lists and normalisation statistics (see `model/CONTRACT.md`); `styles.json` is the "
        "named style library (the mean E_S^3D code of each training style's training windows). "
        "Inference: `model/runtime/inference.py` (numpy + onnxruntime).",
        "",
        "## Data and license",
        "Trained on the **Bandai Namco Research Motion datasets 1 and 2** (Kobayashi et al. "
        "2023, *Motion Capture Dataset for Practical Use of AI-based Motion Editing and "
        "Stylization*, arXiv:2306.08861; github.com/BandaiNamcoResearchInc/"
        "Bandai-Namco-Research-Motiondataset), used unchanged from "
        "`../shared/data/bandai-namco/`. The data are licensed **CC BY-NC 4.0**; this model is "
        "trained on them and is therefore for **non-commercial use only, with attribution** to "
        "Bandai Namco Research Inc. (the same terms apply to outputs you redistribute).",
        "",
        f"- styles ({len(desc.get('styles', []))}, merged vocabulary, `model/training/data.py`): "
        + ", ".join(desc.get("styles", [])),
        f"- merged synonyms: {desc.get('style_merge', {})}",
        f"- contents: {len(desc.get('contents', []))}; rig: the 21 body joints of the Bandai rig "
        f"(root Hips), {desc.get('fps')} fps, windows of {desc.get('window')} frames, step "
        f"{desc.get('step')}",
        "- split: `model/training/split.json` (about 10% of the takes of every (style, content) "
        "pair held out, fixed seed); every number below is on the held-out takes.",
        "",
        "## Training",
        f"- checkpoint: iteration {export.get('iteration')} (`{export.get('checkpoint')}`)"
        + (f"; weights: {export['weights']}" if export.get("weights") else ""),
        "- config (`model/training/config.py` defaults unless listed in the run's config.json): "
        + ", ".join(
            f"{k}={cfg[k]}"
            for k in (
                "batch_size",
                "iterations",
                "lr",
                "lr_dis",
                "weight_decay",
                "alpha_adv",
                "alpha_reg",
                "alpha_joint",
                "alpha_trip",
                "triplet_margin",
                "num_projections",
                "mirror_share",
                "other_take",
                "style_speed_range",
                "ema_decay",
                "yaw_range_deg",
                "scale_range",
                "content_channels",
                "style_channels",
                "mlp_dims",
                "seed",
                "device",
            )
            if k in cfg
        ),
    ]
    if cfg.get("init_from"):
        lines.append(
            f"- the generator started from the weights of the model in `{cfg['init_from']}` "
            "(its ONNX files; the discriminator and the optimisers started afresh), so the "
            "iterations below come on top of that model's"
        )
    if run_log and Path(run_log).exists():
        lines += training_extent(
            Path(run_log), int(export.get("iteration") or 0), int(cfg.get("batch_size", 0))
        )
    diffs = export.get("max_abs_diff_vs_torch", {})
    if diffs:
        lines += [
            "",
            "## Export check",
            "Largest |ONNX - torch| over random inputs of T = "
            f"{export.get('checked_lengths')}: "
            + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()),
        ]
        real = export.get("max_abs_diff_vs_torch_real_inputs")
        if real:
            lines[-1] += f"; on real inputs ({export.get('real_inputs')}): " + ", ".join(
                f"{k} {v:.1e}" for k, v in real.items()
            )
        later_2d = export.get("style_encoder_2d")  # E_S^2D replaced by `train-2d`
        if later_2d and "max_abs_difference_torch_onnx" in later_2d:
            lines[-1] += (
                ". style_encoder_2d.onnx was replaced afterwards by `stylize train-2d` "
                f"({_train_2d_iterations(later_2d)}; the figures above are the "
                "replaced network's); the new one against torch on random inputs: "
                f"{later_2d['max_abs_difference_torch_onnx']:.1e}"
            )
    if report:
        lines += [
            "",
            "## Evaluation (`stylize evaluate`, held-out takes)",
            "",
            *evaluation_table(report["summary"]),
            "",
            "Full report: `eval/report.json`; figures and filmstrips in `eval/`.",
        ]
    if report and desc.get("style2d_format") == DETECTOR_FORMAT:
        lines += [
            "",
            "The rows on a 2D projection and on 2D-to-3D retrieval feed E_S^2D the rig's own "
            "joints under a weak-perspective camera, the format of the joint training. This "
            "model's E_S^2D is trained on a detector's keypoints (`style2d_format: "
            f"{DETECTOR_FORMAT}`), so those rows no longer measure it; its 2D figures are "
            'under "Video input" below (`stylize evaluate --detector-format`).',
        ]
    if notes:
        lines += ["", notes.strip()]
    return "\n".join(lines) + "\n"


# (label, summary key): the model card's evaluation table, in reading order.
CARD_ROWS = (
    ("style classifier on real test windows (upper bound)", "style_classifier_real_test"),
    ("style accuracy of outputs, 3D style input", "style_accuracy_3d"),
    ("same, its sd over draws of the held-out takes", "style_accuracy_3d_take_sd"),
    ("same, with the content residual (the service's default)", "residual_style_accuracy_3d"),
    ("same, style inputs from training takes (not held out)", "style_accuracy_3d_training_takes"),
    ("same, the held-out style inputs mirrored", "style_accuracy_3d_mirrored"),
    ("style accuracy of outputs, 2D projection (random yaw)", "style_accuracy_2d"),
    ("content MPJPE, style input of the content's own style (cm)", "content_mpjpe_cm"),
    ("same, with the content residual (cm)", "residual_content_mpjpe_cm"),
    ("content classifier on real test windows (upper bound)", "content_classifier_real_test"),
    ("content classifier on cross-style outputs", "content_classifier_transfer"),
    ("same, with the content residual", "residual_content_classifier_transfer"),
    (
        "same, (content, target style) pairs present in training",
        "content_classifier_transfer_seen_pairs",
    ),
    ("2D-to-3D style retrieval, top-1", "retrieval_2d"),
    ("same, 2D in a detector's track format", "retrieval_2d_tracks_format"),
    ("foot skating without cleanup (cm/s)", "foot_skating_cm_s_raw"),
    ("foot skating with cleanup (cm/s)", "foot_skating_cm_s_cleaned"),
    ("whole clips: HF share of outputs / of real clips", "hf_ratio"),
    ("same, network alone (no residual)", "network_alone_hf_ratio"),
    ("whole clips: mean acceleration of outputs / of real clips", "accel_ratio"),
    ("Xia samples: HF share of outputs / of inputs", "xia_hf_ratio"),
    ("Xia samples, strength 0: lean change (deg)", "xia_strength_0_lean_change_deg"),
    ("same, network alone (deg)", "network_alone_xia_strength_0_lean_change_deg"),
    ("Xia samples, strength 0: MPJPE to the content (H)", "xia_strength_0_mpjpe_h"),
    ("same, network alone (H)", "network_alone_xia_strength_0_mpjpe_h"),
    ("upright held-out walks: lean added per style (deg)", "upright_walk_added_lean_deg"),
    ("same, network alone (deg)", "network_alone_upright_walk_added_lean_deg"),
)


def evaluation_table(summary: dict) -> list[str]:
    """Markdown rows of the evaluation summary, with each target and whether it is met."""

    def fmt(x) -> str:
        if x is None:
            return "n/a"
        if isinstance(x, dict):
            return ", ".join(f"{k} {fmt(v)}" for k, v in x.items()) or "n/a"
        return f"{x:.3f}"

    values, targets, met = summary["values"], summary["targets"], summary["met"]
    rows = ["| measure | value | target |", "|---|---|---|"]
    for label, key in CARD_ROWS:
        target = ""
        if key in targets:
            direction, limit = targets[key]
            verdict = {True: "met", False: "not met", None: "n/a"}[met.get(key)]
            target = f"{'<=' if direction == 'max' else '>='} {limit} ({verdict})"
        rows.append(f"| {label} | {fmt(values.get(key))} | {target} |")
    return rows


def training_extent(log_path: Path, iteration: int, batch_size: int) -> list[str]:
    """Model-card lines: iterations, samples seen and wall time, from the run's log.csv (its
    elapsed_s runs on across resumes)."""
    import csv

    with open(log_path) as fh:
        rows = [r for r in csv.DictReader(fh) if int(r["iteration"]) <= iteration]
    if not rows:
        return []
    hours = float(rows[-1]["elapsed_s"]) / 3600
    return [
        f"- {iteration} iterations at batch {batch_size}: {iteration * batch_size:,} content "
        f"windows seen (each with a same-style and an other-style window, and 5 2D projections "
        f"of every window), {hours:.2f} h of training wall time "
        f"({iteration / max(hours * 3600, 1e-9):.1f} it/s on average; log: `{log_path.name}`)"
    ]
