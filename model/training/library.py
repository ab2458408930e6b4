"""The named style library: the mean E_S^3D code of each training style (model/bundled/styles.json).

Built from the prepared data cache (`stylize data prepare`) with the exported ONNX style
encoder, so the codes are exactly what inference computes. Per style it also records the
mean velocity factor V (paper eq. 2, leg lengths per second) of its training windows, so a
library style can drive the global velocity warp, and once for the whole library the ratio
of V measured on 2D projections (the training's random yaw) to V in 3D: a 2D view loses the
depth part of every joint's speed, and style_velocity_from_tracks divides it back out.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from model.runtime.inference import LIBRARY_FILE, Stylizer, velocity_factor

FORMAT = "stylize-styles/1"


def _window_frames(prepared, windows: np.ndarray) -> np.ndarray:
    """(W, T) frame indices of the given window rows."""
    window = int(prepared.meta["window"])
    return prepared.windows[windows, 1][:, None] + np.arange(window)


def style_codes(stylizer: Stylizer, prepared, windows: np.ndarray, batch: int = 512) -> np.ndarray:
    """(W, 144) E_S^3D codes of the given windows of a prepared cache."""
    out = []
    mean, std = stylizer.stats["pos3d_mean"], stylizer.stats["pos3d_std"]
    for a in range(0, len(windows), batch):
        frames = _window_frames(prepared, windows[a : a + batch])
        p = prepared.positions[frames].reshape(len(frames), frames.shape[1], -1)
        x = ((p - mean) / std).transpose(0, 2, 1)
        out.append(stylizer.run("style_encoder_3d", positions3d=x))
    return np.concatenate(out) if out else np.zeros((0, 144), np.float32)


def build_library(model_dir: Path, cache: Path, per_style: int = 2000, seed: int = 0) -> dict:
    """Write model_dir/styles.json from the training windows of `cache`; return it."""
    from model.training.data import load

    prepared = load(cache)
    stylizer = Stylizer.load(model_dir)
    rng = np.random.default_rng(seed)
    train = ~prepared.window_is_test
    wstyle = prepared.window_styles()
    datasets = np.array([c["dataset"] for c in prepared.meta["clips"]])
    leg = stylizer.leg_length
    styles = {}
    for s, name in enumerate(prepared.styles):
        rows = np.flatnonzero(train & (wstyle == s))
        if len(rows) == 0:
            continue
        if len(rows) > per_style:  # dataset-2 styles have ~5000 windows: a sample is plenty
            rows = np.sort(rng.choice(rows, per_style, replace=False))
        codes = style_codes(stylizer, prepared, rows)
        frames = _window_frames(prepared, rows)
        velocity = [velocity_factor(prepared.positions[f], stylizer.fps, leg) for f in frames]
        clip_ids = np.unique(prepared.windows[rows, 0])
        styles[name] = {
            "code": [round(float(v), 6) for v in codes.mean(0)],
            "velocity": float(np.mean(velocity)),
            "windows": int(len(rows)),
            "clips": int(len(clip_ids)),
            "datasets": sorted(set(datasets[clip_ids].tolist())),
            "spread": float(np.linalg.norm(codes - codes.mean(0), axis=1).mean()),
        }
    library = {
        "format": FORMAT,
        "what": "mean E_S^3D style code of each training style's training windows",
        "velocity_unit": "canonical leg lengths per second (eq. 2, root-relative, facing-aligned)",
        "velocity_2d_calibration": velocity_2d_calibration(stylizer, prepared, rng),
        "styles": styles,
    }
    (Path(model_dir) / LIBRARY_FILE).write_text(json.dumps(library, indent=1) + "\n")
    return library


def velocity_2d_calibration(stylizer: Stylizer, prepared, rng, samples: int = 2000) -> float:
    """Mean of V(2D joints projected at a random yaw in +-90 deg) / V(all 3D joints) over
    training windows."""
    rows = np.flatnonzero(~prepared.window_is_test)
    rows = rng.choice(rows, min(samples, len(rows)), replace=False)
    joints2d = stylizer.joints2d
    ratios = []
    for f in _window_frames(prepared, rows):
        p = prepared.positions[f]
        v3 = velocity_factor(p, stylizer.fps, 1.0)
        if v3 <= 1e-6:
            continue
        yaw = rng.uniform(-np.pi / 2, np.pi / 2)
        p2 = p[:, joints2d]
        proj = np.stack([np.cos(yaw) * p2[..., 0] + np.sin(yaw) * p2[..., 2], p2[..., 1]], -1)
        # Against V over all 3D joints: that is the V_con a transfer divides by.
        hips = list(stylizer.style2d_joints).index("Hips")
        ratios.append(velocity_factor(proj, stylizer.fps, 1.0, hips) / v3)
    return float(np.mean(ratios)) if ratios else 1.0


SPREAD_COMPONENTS = 8


def build_spread(
    model_dir: Path,
    cache: Path,
    per_style: int = 2000,
    seed: int = 0,
    components: int = SPREAD_COMPONENTS,
) -> dict[str, np.ndarray]:
    """Write model_dir/style_spread.npz: for each library style, the principal directions of
    its training windows' E_S^3D codes around their mean and the spread (standard deviation)
    along each, `components` of them; return the arrays.

    The variations of a transfer (model/runtime/variations.py) sample codes within this
    spread. Same cache, model and seed: the same windows and the same file.
    """
    from model.runtime.library import SPREAD_FILE
    from model.training.data import load

    prepared = load(cache)
    stylizer = Stylizer.load(model_dir, threads=1)
    rng = np.random.default_rng(seed)
    train = ~prepared.window_is_test
    wstyle = prepared.window_styles()
    names, directions, scales, counts = [], [], [], []
    for s, name in enumerate(prepared.styles):
        rows = np.flatnonzero(train & (wstyle == s))
        if len(rows) <= components or name not in stylizer.styles:
            continue
        if len(rows) > per_style:
            rows = np.sort(rng.choice(rows, per_style, replace=False))
        codes = style_codes(stylizer, prepared, rows).astype(np.float64)
        centred = codes - codes.mean(0)
        _, singular, vt = np.linalg.svd(centred, full_matrices=False)
        names.append(name)
        directions.append(vt[:components].astype(np.float32))
        scales.append((singular[:components] / np.sqrt(len(rows) - 1)).astype(np.float32))
        counts.append(len(rows))
    arrays = {
        "styles": np.array(names),
        "directions": np.stack(directions),  # (S, K, 144) unit rows
        "scales": np.stack(scales),  # (S, K) std of the window codes along each
        "windows": np.array(counts),
    }
    np.savez(Path(model_dir) / SPREAD_FILE, **arrays)  # type: ignore[arg-type]
    return arrays
