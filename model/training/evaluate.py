"""`stylize evaluate`: measure an exported model on the held-out takes (JSON report + PNGs).

What is measured (issue 4, "Evaluation"), all on test windows (T = 32) of model/training/split.json:

1. Style accuracy. An independent style classifier (a small conv net on 3D joint positions,
   nothing shared with the model) is trained on the training windows. Reported: its accuracy
   on real test windows (the upper bound) and the share of transfer outputs (content of
   style s, style input of another style t, both test windows) that it labels t, with the
   style code from E_S^3D (3D input) and from E_S^2D of a weak-perspective projection at a
   random yaw in +-90 deg and scale in [0.8, 1.2] (2D input). The same with 3D style inputs
   from the training takes (the gap to the held-out inputs is the encoder's) and with the
   held-out inputs' mirror images.
2. Content preservation. MPJPE (cm, root-relative, facing-aligned) of outputs against their
   content input when the style input is another test window of the content's own style
   (and of plain reconstruction, style input = the content itself); a content classifier
   (same design) on real test windows and on the cross-style transfer outputs of item 1.
3. Joint embedding. Top-1 retrieval of the style label of 2D projections (random yaw)
   against the per-style mean 3D codes of the library (training windows); 3D for reference.
4. Foot skating (cm/s of horizontal foot speed during the content's contacts) of whole test
   clips transferred to another library style, with and without the foot-contact cleanup
   (velocity warp off, so only the cleanup differs), next to the input's own skating.
5. Figures: PCA and t-SNE of style codes (3D and 2D in one plot, paper figs. 9-10) and of
   content codes, coloured by style (content codes also by content), and the loss curves.
   Numbers that go with them: k-NN style accuracy of each code space.

Transfer here is the network alone (no warp, no cleanup) except in item 4. Needs torch and
scikit-learn (the `train` extra) for the classifiers and the embeddings.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from model.runtime import representation as rep
from model.runtime.inference import Stylizer
from model.runtime.transfer import (
    CONTENT_RESIDUAL,
    OUTPUT_SMOOTHING,
    POSTURE_SIGMA_S,
    low_pass,
    with_residual,
)

log = logging.getLogger(__name__)

# Targets of issue 10, as (direction, value): "max" for figures that must stay at or below
# the value, "min" for at or above; the added lean must reach the value for every leaning style.
TARGETS = {
    "style_accuracy_3d": ("min", 0.85),
    "style_accuracy_2d": ("min", 0.60),
    "retrieval_2d": ("min", 0.80),
    "content_mpjpe_cm": ("max", 3.0),
    "content_classifier_transfer": ("min", 0.60),
    "hf_ratio": ("max", 1.5),
    "xia_strength_0_lean_change_deg": ("max", 6.0),
    "xia_strength_0_mpjpe_h": ("max", 0.04),
    "upright_walk_added_lean_deg": ("min", 10.0),
}


# --- data -------------------------------------------------------------------------------------


class Windows:
    """Test/train windows of a prepared cache as arrays the networks and classifiers take."""

    def __init__(self, prepared, stylizer: Stylizer):
        self.p = prepared
        self.s = stylizer
        self.T = int(prepared.meta["window"])
        self.clip = prepared.windows[:, 0]
        self.style = prepared.style_index[self.clip]
        self.content = prepared.content_index[self.clip]
        self.test = prepared.window_is_test.astype(bool)

    def frames(self, rows):
        return self.p.windows[rows, 1][:, None] + np.arange(self.T)

    def features(self, rows) -> np.ndarray:  # (N, T, 4J)
        return self.p.features[self.frames(rows)]

    def positions(self, rows) -> np.ndarray:  # (N, T, J, 3)
        return self.p.positions[self.frames(rows)]

    def content_input(self, rows) -> np.ndarray:  # (N, 4J, T)
        st = self.s.stats
        return ((self.features(rows) - st["content_mean"]) / st["content_std"]).transpose(0, 2, 1)

    def pos3d_input(self, positions) -> np.ndarray:
        st = self.s.stats
        n, t = positions.shape[:2]
        x = (positions.reshape(n, t, -1) - st["pos3d_mean"]) / st["pos3d_std"]
        return x.transpose(0, 2, 1)

    def pos2d_input(self, positions, rng, tracks_format: bool = False) -> np.ndarray:
        """Weak-perspective projections of the 2D joints at the training's random yaw/scale.

        tracks_format: make the hips and neck the midpoints of the thighs and shoulders, as a
        detector gives them, and prepare them as inference prepares tracks
        (Stylizer.model_2d; +-3 std clipping for a model before the detector format). The
        detector format's own figures, with cameras and noise: video_eval.py."""
        from model.runtime.inference import TRACKS_CLIP_STD

        st = self.s.stats
        p = positions[:, :, self.s.joints2d]
        yaw = rng.uniform(-np.pi / 2, np.pi / 2, size=len(p))
        scale = rng.uniform(0.8, 1.2, size=len(p))
        proj = np.stack([rep.project_2d(x, a, b) for x, a, b in zip(p, yaw, scale, strict=True)])
        if tracks_format:
            names = list(self.s.style2d_joints)
            thighs = proj[:, :, [names.index("UpperLeg_L"), names.index("UpperLeg_R")]]
            shoulders = proj[:, :, [names.index("UpperArm_L"), names.index("UpperArm_R")]]
            proj = proj.copy()
            proj[:, :, names.index("Neck")] = shoulders.mean(axis=2)
            proj = proj - thighs.mean(axis=2, keepdims=True)
            proj = np.stack([self.s.model_2d(q) for q in proj])
        n, t = proj.shape[:2]
        x = ((proj.reshape(n, t, -1) - st["pos2d_mean"]) / st["pos2d_std"]).transpose(0, 2, 1)
        clip = tracks_format and not self.s.detector_format  # as inference prepares tracks
        return np.clip(x, -TRACKS_CLIP_STD, TRACKS_CLIP_STD) if clip else x


def _say(started: float, what: str) -> None:
    log.info("[evaluate %6.0f s] %s", time.time() - started, what)


def _batched(fn, *arrays, batch=256):
    out = [fn(*(a[i : i + batch] for a in arrays)) for i in range(0, len(arrays[0]), batch)]
    return np.concatenate(out)


def codes_3d(w: Windows, rows) -> np.ndarray:
    return codes_3d_of(w, w.positions(rows))


def codes_3d_of(w: Windows, positions: np.ndarray) -> np.ndarray:
    """E_S^3D codes of 3D style positions (N, T, J, 3)."""
    return _batched(lambda p: w.s.run("style_encoder_3d", positions3d=w.pos3d_input(p)), positions)


def codes_2d(w: Windows, rows, rng, tracks_format: bool = False) -> np.ndarray:
    return _batched(
        lambda p: w.s.run("style_encoder_2d", positions2d=w.pos2d_input(p, rng, tracks_format)),
        w.positions(rows),
    )


def transfer_positions(
    w: Windows,
    content_rows,
    codes,
    residual: float = 0.0,
    smoothing: float = 0.0,
    posture: float | None = None,
) -> np.ndarray:
    """(N, T, J, 3) root-relative positions of F(E_C(content) | code), no warp, no cleanup.

    residual: the weight of the content residual, as in Stylizer.transfer: the decoder's
    rotations turned by (F's reconstruction^-1 content)^residual; 0 is F alone. smoothing:
    the low-pass of F's output (frames), as in Stylizer.transfer; 0 is none. posture: the
    weight of the residual's slow part (the window's posture), as in Stylizer.transfer
    (None: the residual's).
    """
    from motion import rotations as R

    st = w.s.stats

    def rotations(x, c):  # (N, T, J, 4)
        y = w.s.run("decoder", content_code=w.s.run("content_encoder", content=x), style_code=c)
        y = low_pass(y, smoothing)
        f = y.transpose(0, 2, 1) * st["content_std"] + st["content_mean"]
        return R.normalize(f.reshape(*f.shape[:2], -1, 4).astype(np.float64))

    posture = residual if posture is None else posture
    sigma = POSTURE_SIGMA_S * w.s.fps

    def run(x, c, own, content):
        q = rotations(x, c)
        if residual > 0 or posture > 0:
            q_content = R.normalize(content.reshape(q.shape).astype(np.float64))
            q = with_residual(q, rotations(x, own), q_content, residual, posture, sigma)
        return np.stack([w.s.positions_3d(qi.reshape(len(qi), -1)) for qi in q])

    own = codes_3d(w, content_rows) if residual or posture else codes
    return _batched(run, w.content_input(content_rows), codes, own, w.features(content_rows))


# --- classifiers ------------------------------------------------------------------------------


def _classifier_net(channels: int, num_classes: int):
    from torch import nn

    return nn.Sequential(
        nn.Conv1d(channels, 48, 5, padding=2),
        nn.LeakyReLU(0.2),
        nn.MaxPool1d(2),
        nn.Conv1d(48, 64, 5, padding=2),
        nn.LeakyReLU(0.2),
        nn.MaxPool1d(2),
        nn.Conv1d(64, 64, 3, padding=1),
        nn.LeakyReLU(0.2),
        nn.AdaptiveAvgPool1d(1),
        nn.Flatten(),
        nn.Dropout(0.3),
        nn.Linear(64, num_classes),
    )


def train_classifier(
    x: np.ndarray, y: np.ndarray, num_classes: int, iterations: int, seed: int = 0
) -> dict:
    """A small conv net on (N, T, J, 3) positions, class-balanced sampling: its state."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    n, t = x.shape[:2]
    flat = x.reshape(n, t, -1).astype(np.float32)
    mean, std = flat.mean((0, 1)), flat.std((0, 1)) + 1e-3
    data = torch.from_numpy(((flat - mean) / std).transpose(0, 2, 1).copy())
    labels = torch.from_numpy(y.astype(np.int64))
    channels = data.shape[1]
    net = _classifier_net(channels, num_classes)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    by_class = [np.flatnonzero(y == c) for c in range(num_classes)]
    present = [c for c in range(num_classes) if len(by_class[c])]
    net.train()
    for _ in range(iterations):
        cls = rng.choice(present, size=64)
        idx = np.array([rng.choice(by_class[c]) for c in cls])
        batch = data[idx] + 0.05 * torch.randn(len(idx), channels, t)  # mild noise: robustness
        loss = nn.functional.cross_entropy(net(batch), labels[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    return {
        "mean": mean,
        "std": std,
        "channels": channels,
        "num_classes": num_classes,
        "net": net.state_dict(),
    }


def classifier(state: dict):
    """predict((N, T, J, 3) positions) -> (N,) labels, from a train_classifier state."""
    import torch

    net = _classifier_net(state["channels"], state["num_classes"])
    net.load_state_dict(state["net"])
    net.eval()
    mean, std = state["mean"], state["std"]

    def predict(positions: np.ndarray) -> np.ndarray:
        f = positions.reshape(len(positions), positions.shape[1], -1).astype(np.float32)
        z = torch.from_numpy(((f - mean) / std).transpose(0, 2, 1).copy())
        with torch.no_grad():
            return torch.cat([net(z[i : i + 512]).argmax(1) for i in range(0, len(z), 512)]).numpy()

    return predict


def cached_classifier(
    path: Path | None, key: str, x_rows, w, labels, num_classes: int, iterations: int, seed: int
):
    """The classifier for `key`, trained once and kept in `path` (it shares nothing with the
    model, so every model evaluated on one cache is judged by the same classifier)."""
    import torch

    store = torch.load(path, weights_only=False) if path and Path(path).exists() else {}
    if key not in store:
        store[key] = train_classifier(
            w.positions(x_rows), labels[x_rows], num_classes, iterations, seed
        )
        if path:
            torch.save(store, path)
    return classifier(store[key])


def _accuracy(pred, truth) -> dict:
    pred, truth = np.asarray(pred), np.asarray(truth)
    per_class = {int(c): float(np.mean(pred[truth == c] == c)) for c in np.unique(truth)}
    return {
        "accuracy": float(np.mean(pred == truth)),
        "balanced_accuracy": float(np.mean(list(per_class.values()))),
        "n": int(len(truth)),
        "per_class": per_class,
    }


def _named(acc: dict, names) -> dict:
    acc = dict(acc)
    acc["per_class"] = {names[k]: round(v, 3) for k, v in acc["per_class"].items()}
    return acc


# --- the evaluation ---------------------------------------------------------------------------


def _pairs(w: Windows, n: int, rng, same_style: bool):
    """n (content row, style row) test pairs; styles uniform; cross-style unless same_style."""
    test_rows = np.flatnonzero(w.test)
    styles = np.unique(w.style[test_rows])
    by_style = {s: test_rows[w.style[test_rows] == s] for s in styles}
    content, style = [], []
    for _ in range(n):
        s = rng.choice(styles)
        t = s if same_style else rng.choice(styles[styles != s])
        c = rng.choice(by_style[s])
        # Same style: prefer a window of another clip, as the content consistency loss does.
        pool = by_style[t]
        if same_style and np.any(w.clip[pool] != w.clip[c]):
            pool = pool[w.clip[pool] != w.clip[c]]
        content.append(c)
        style.append(rng.choice(pool))
    return np.array(content), np.array(style)


def hits_per_take(correct, styles, takes, style_names, take_names) -> dict:
    """{style: {take: [right, pairs]}}: of the pairs whose style input is a window of that
    held-out take, how many outputs the classifier read as the target style."""
    out: dict = {}
    for style, take, right in zip(styles, takes, correct, strict=True):
        cell = out.setdefault(style_names[style], {}).setdefault(take_names[take], [0, 0])
        cell[0] += int(right)
        cell[1] += 1
    return out


def takes_per_style(per_take: dict, style_names) -> dict[str, int]:
    """{style: number of distinct held-out takes} behind its style inputs (`hits_per_take`),
    in the order of `style_names`."""
    return {name: len(per_take[name]) for name in style_names if name in per_take}


def _pair_counts(per_take: dict) -> dict:
    return {style: {take: n for take, (_, n) in takes.items()} for style, takes in per_take.items()}


def take_spread(per_take: dict, baseline: dict | None = None, rounds=1000, seed=0) -> dict:
    """How far an accuracy could move with another draw of held-out takes of the same sizes:
    the takes behind each style (`hits_per_take`) drawn again with replacement, `rounds`
    times, every pair of a drawn take counted each time it is drawn. A style with two
    held-out takes moves the whole figure by a take's worth. With `baseline` (another
    model's `hits_per_take` over the same pairs) it is the spread of the difference, both
    models drawn with the same takes: whether other held-out takes would rank them alike."""
    if baseline is not None and _pair_counts(per_take) != _pair_counts(baseline):
        raise ValueError("the two reports' style pairs differ (another data cache or seed)")
    cells = [
        np.array(
            [
                [right, pairs, baseline[style][take][0] if baseline else 0]
                for take, (right, pairs) in sorted(takes.items())
            ],
            float,
        )
        for style, takes in sorted(per_take.items())
    ]
    rng = np.random.default_rng(seed)
    values = np.empty(rounds)
    for r in range(rounds):
        drawn = [c[rng.integers(len(c), size=len(c))].sum(0) for c in cells]
        right, pairs, base = np.sum(drawn, axis=0)
        values[r] = (right - base) / pairs
    low, high = np.percentile(values, [5, 95])
    return {"sd": float(values.std()), "p05": float(low), "p95": float(high), "rounds": rounds}


def training_style_rows(w: Windows, styles: np.ndarray, rng) -> np.ndarray | None:
    """A random training window of each of `styles`; None if one has no training window."""
    train_rows = np.flatnonzero(~w.test)
    by_style = {t: train_rows[w.style[train_rows] == t] for t in np.unique(styles)}
    if not all(len(rows) for rows in by_style.values()):
        return None
    return np.array([rng.choice(by_style[t]) for t in styles])


def other_style_inputs(w: Windows, c_rows, s_rows, style_clf, seed: int) -> dict:
    """Style accuracy of the same content windows with two other kinds of 3D style input:
    `training_takes`, a window of the target style from a training take (F rendering codes
    of clips E_S^3D was trained on: the gap to the held-out inputs is the encoder's on new
    takes), and `mirrored`, the held-out style inputs' mirror images (the same performances
    by someone of the other handedness). Drawn from their own random stream, so the rest of
    the report stays as it was without them."""
    from model.training import mirror

    target = w.style[s_rows]
    out = {}
    rows = training_style_rows(w, target, np.random.default_rng([seed, 1]))
    if rows is not None:
        out["training_takes"] = transfer_positions(w, c_rows, codes_3d(w, rows))
    joints = list(w.p.meta["joints"])
    mirrored = mirror.positions(w.positions(s_rows), joints)
    out["mirrored"] = transfer_positions(w, c_rows, codes_3d_of(w, mirrored))
    return {k: _accuracy(style_clf(v), target) for k, v in out.items()}


def library_codes(stylizer: Stylizer, w: Windows, styles) -> np.ndarray:
    """(S, 144) per-style mean 3D codes: the bundled library, else from the training windows."""
    if all(s in stylizer.styles for s in styles):
        return np.stack([stylizer.library_code(s) for s in styles])
    train = np.flatnonzero(~w.test)
    out = []
    for i in range(len(styles)):
        rows = train[w.style[train] == i]
        out.append(codes_3d(w, rows[:2000]).mean(0) if len(rows) else np.full(144, np.inf))
    return np.stack(out)


def evaluate(
    model_dir: Path | None,
    cache: Path | None,
    out_dir: Path,
    *,
    prepared=None,
    run_dir: Path | None = None,
    quick: bool = False,
    seed: int = 0,
    skating_clips: list | None = None,
    threads: int = 2,
    classifier_cache: Path | None = None,
    residual: float = CONTENT_RESIDUAL,
    smoothing: float = OUTPUT_SMOOTHING,
    posture: float | None = None,
    data_dir: Path | None = None,
) -> dict:
    """Run items 1-6 and write out_dir/report.json and the figures; returns the report.

    data_dir: the Bandai Namco folder the held-out clips are read from (default the full
    data, motion.paths.bandai_dir()).

    residual, smoothing, posture: the content-residual weight, the output low-pass and the
    residual's posture weight of the "residual" measures and of part 6 (the service's
    defaults unless given; posture None: the residual's weight); part 6 is also run with the
    network alone (none of them)."""
    import torch

    from model.training.data import load

    torch.set_num_threads(threads)
    started = time.time()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stylizer = Stylizer.load(model_dir, threads=threads)
    if prepared is None:
        assert cache is not None  # the caller passes cache or prepared
        prepared = load(cache)
    _check_same_representation(stylizer, prepared)
    w = Windows(prepared, stylizer)
    styles, contents = list(prepared.styles), list(prepared.meta["contents"])
    rng = np.random.default_rng(seed)
    n_pairs = 64 if quick else 3000
    iters = 40 if quick else 1000
    train_rows = np.flatnonzero(~w.test)
    test_rows = np.flatnonzero(w.test)
    cap = rng.permutation(train_rows)[: (4000 if quick else 60000)]
    report: dict = {
        "model": str(stylizer.model_dir),
        "model_export": stylizer.description.get("export", {}),
        "windows": {"train": int(len(train_rows)), "test": int(len(test_rows)), "T": w.T},
        "seed": seed,
        "quick": quick,
    }

    # 1. Style classifier and style accuracy of transfer outputs.
    _say(started, "style classifier")
    ident = _cache_identity(prepared, iters, seed, len(cap))
    style_clf = cached_classifier(
        classifier_cache, f"style-{ident}", cap, w, w.style, len(styles), iters, seed
    )
    real = _accuracy(style_clf(w.positions(test_rows)), w.style[test_rows])
    c_rows, s_rows = _pairs(w, n_pairs, rng, same_style=False)
    out3d = transfer_positions(w, c_rows, codes_3d(w, s_rows))
    out2d = transfer_positions(w, c_rows, codes_2d(w, s_rows, rng))
    target = w.style[s_rows]
    pred3d = style_clf(out3d)
    acc3d = _accuracy(pred3d, target)
    acc2d = _accuracy(style_clf(out2d), target)
    # How often the output is still classified as the content's own style (no transfer).
    kept = float(np.mean(pred3d == w.style[c_rows]))
    other_inputs = other_style_inputs(w, c_rows, s_rows, style_clf, seed)
    names = [c["name"] for c in prepared.meta["clips"]]
    per_take = hits_per_take(pred3d == target, target, w.clip[s_rows], styles, names)
    report["style_accuracy"] = {
        "classifier_on_real_test": _named(real, styles),
        "transfer_3d": _named(acc3d, styles),
        "transfer_2d": _named(acc2d, styles),
        "transfer_3d_labelled_as_source_style": kept,
        **{f"transfer_3d_{k}": _named(v, styles) for k, v in other_inputs.items()},
        "pairs": int(n_pairs),
        # A style's figure rests on this many held-out takes (2 for each dataset-1-only style).
        "style_input_takes": takes_per_style(per_take, styles),
        "transfer_3d_per_take": per_take,
        "transfer_3d_take_spread": take_spread(per_take, seed=seed),
        "classifier_iterations": iters,
    }

    # 2. Content preservation.
    _say(started, "content preservation")
    cs_rows, ss_rows = _pairs(w, n_pairs, rng, same_style=True)
    same = transfer_positions(w, cs_rows, codes_3d(w, ss_rows))
    recon = transfer_positions(w, cs_rows, codes_3d(w, cs_rows))
    truth = w.positions(cs_rows)
    mpjpe = lambda a, b: float(np.linalg.norm(a - b, axis=-1).mean())  # noqa: E731
    content_clf = cached_classifier(
        classifier_cache, f"content-{ident}", cap, w, w.content, len(contents), iters, seed
    )
    content_pred = content_clf(out3d)
    train_clips = np.unique(w.clip[train_rows])
    pairs = set(
        zip(
            prepared.content_index[train_clips].tolist(),
            prepared.style_index[train_clips].tolist(),
            strict=True,
        )
    )
    seen = np.array(
        [(int(c), int(t)) in pairs for c, t in zip(w.content[c_rows], target, strict=True)]
    )
    report["content_preservation"] = {
        "mpjpe_cm_same_style_input": mpjpe(same, truth),
        "mpjpe_cm_reconstruction": mpjpe(recon, truth),
        "mpjpe_cm_cross_style_3d": mpjpe(out3d, w.positions(c_rows)),
        "content_classifier_on_real_test": _named(
            _accuracy(content_clf(w.positions(test_rows)), w.content[test_rows]), contents
        ),
        "content_classifier_on_transfer_3d": _named(
            _accuracy(content_pred, w.content[c_rows]), contents
        ),
        # The classifier only knows each content in the styles it was captured in: restricted
        # to outputs whose (content, target style) pair exists among the training clips.
        "content_classifier_on_transfer_3d_seen_pairs": _named(
            _accuracy(content_pred[seen], w.content[c_rows][seen]), contents
        )
        if seen.any()
        else {"accuracy": None},
        "seen_pairs_share": float(seen.mean()),
    }

    # The same two measures with the content residual at the service's default weight: the
    # network's change from its reconstruction, applied to the content.
    _say(started, "content residual")
    posture = residual if posture is None else posture
    service = {"residual": residual, "smoothing": smoothing, "posture": posture}
    out3d_r = transfer_positions(w, c_rows, codes_3d(w, s_rows), **service)
    same_r = transfer_positions(w, cs_rows, codes_3d(w, ss_rows), **service)
    report["residual"] = {
        "weight": residual,
        "posture_weight": posture,
        "smoothing": smoothing,
        "style_accuracy_transfer_3d": _named(_accuracy(style_clf(out3d_r), target), styles),
        "mpjpe_cm_same_style_input": mpjpe(same_r, truth),
        "mpjpe_cm_cross_style_3d": mpjpe(out3d_r, w.positions(c_rows)),
        "content_classifier_on_transfer_3d": _named(
            _accuracy(content_clf(out3d_r), w.content[c_rows]), contents
        ),
    }

    # 3. Joint embedding: 2D codes against per-style mean 3D codes.
    _say(started, "joint embedding")
    lib = library_codes(stylizer, w, styles)
    sample = _per_style_sample(w, test_rows, 60 if quick else 400, rng)
    z2 = codes_2d(w, sample, rng)
    z3 = codes_3d(w, sample)
    nearest = lambda z: np.argmin(((z[:, None] - lib[None]) ** 2).sum(-1), axis=1)  # noqa: E731
    z2t = codes_2d(w, sample, rng, tracks_format=True)
    report["joint_embedding"] = {
        "retrieval_2d": _named(_accuracy(nearest(z2), w.style[sample]), styles),
        "retrieval_2d_tracks_format": _named(_accuracy(nearest(z2t), w.style[sample]), styles),
        "retrieval_3d": _named(_accuracy(nearest(z3), w.style[sample]), styles),
        "mean_distance_2d_to_3d_same_window": float(np.linalg.norm(z2 - z3, axis=1).mean()),
        "mean_distance_2d_tracks_format_to_3d_same_window": float(
            np.linalg.norm(z2t - z3, axis=1).mean()
        ),
        "mean_distance_3d_to_random_other_window": float(
            np.linalg.norm(z3 - z3[rng.permutation(len(z3))], axis=1).mean()
        ),
    }

    # 4. Foot skating with and without the cleanup.
    _say(started, "foot skating")
    report["foot_skating"] = foot_skating(
        stylizer, prepared, rng, skating_clips, 4 if quick else 24, data_dir
    )

    # 5. Figures.
    _say(started, "figures")
    methods = ("pca",) if quick else ("pca", "tsne")
    fig_rows = np.concatenate(
        [
            rng.permutation(np.flatnonzero(w.style[sample] == s))[:150]
            for s in np.unique(w.style[sample])
        ]
    )
    report["figures"] = figures(
        w, sample[fig_rows], z3[fig_rows], z2[fig_rows], styles, contents, out_dir, run_dir, methods
    )

    # 6. What a user sees: whole clips through the whole transfer (model/training/user_view.py).
    _say(started, "whole clips (what a user sees)")
    from model.training.user_view import evaluate_user_view, training_walk_leans
    from motion.bvh import load as load_bvh
    from motion.paths import samples_dir

    whole = held_out_clips(prepared, 2 if quick else 12, data_dir=data_dir)
    whole += held_out_clips(prepared, 1 if quick else 4, upright_walks=True, data_dir=data_dir)
    xia = [(f.stem, load_bvh(f)) for f in sorted((samples_dir() / "bvh").glob("xia_*.bvh"))]
    report["user_view"] = evaluate_user_view(
        stylizer,
        whole,
        xia,
        out_dir,
        {"residual": residual, "smoothing": smoothing, "posture": posture},
        styles_per_clip=1 if quick else 3,
        seed=seed,
    )
    report["user_view_network_alone"] = evaluate_user_view(
        stylizer,
        whole,
        xia,
        out_dir / "network_alone",
        {"residual": 0.0, "smoothing": 0.0, "posture": 0.0},
        styles_per_clip=1 if quick else 3,
        seed=seed,
    )

    report["training_walk_added_lean_deg"] = training_walk_leans(prepared)

    report["summary"] = _summary(report)
    report["seconds"] = round(time.time() - started, 1)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def _summary(r: dict) -> dict:
    values = {
        "style_classifier_real_test": r["style_accuracy"]["classifier_on_real_test"]["accuracy"],
        "style_accuracy_3d": r["style_accuracy"]["transfer_3d"]["accuracy"],
        "style_accuracy_2d": r["style_accuracy"]["transfer_2d"]["accuracy"],
        "style_accuracy_3d_training_takes": r["style_accuracy"]
        .get("transfer_3d_training_takes", {})
        .get("accuracy"),
        "style_accuracy_3d_mirrored": r["style_accuracy"]["transfer_3d_mirrored"]["accuracy"],
        "style_accuracy_3d_take_sd": r["style_accuracy"]
        .get("transfer_3d_take_spread", {})
        .get("sd"),
        "content_mpjpe_cm": r["content_preservation"]["mpjpe_cm_same_style_input"],
        "content_classifier_transfer": r["content_preservation"][
            "content_classifier_on_transfer_3d"
        ]["accuracy"],
        "content_classifier_transfer_seen_pairs": r["content_preservation"][
            "content_classifier_on_transfer_3d_seen_pairs"
        ]["accuracy"],
        "content_classifier_real_test": r["content_preservation"][
            "content_classifier_on_real_test"
        ]["accuracy"],
        "retrieval_2d": r["joint_embedding"]["retrieval_2d"]["accuracy"],
        "retrieval_2d_tracks_format": r["joint_embedding"]["retrieval_2d_tracks_format"][
            "accuracy"
        ],
        "foot_skating_cm_s_raw": r["foot_skating"].get("output_without_cleanup"),
        "foot_skating_cm_s_cleaned": r["foot_skating"].get("output_with_cleanup"),
        "residual_style_accuracy_3d": r["residual"]["style_accuracy_transfer_3d"]["accuracy"],
        "residual_content_mpjpe_cm": r["residual"]["mpjpe_cm_same_style_input"],
        "residual_content_classifier_transfer": r["residual"]["content_classifier_on_transfer_3d"][
            "accuracy"
        ],
    }
    for key, part in (("", "user_view"), ("network_alone_", "user_view_network_alone")):
        view = r[part]
        upright = view["upright_walks"] or {}
        values.update(
            {
                f"{key}hf_ratio": view["held_out"]["hf_ratio"],
                f"{key}accel_ratio": view["held_out"]["accel_ratio"],
                f"{key}xia_hf_ratio": view["xia_samples"]["hf_ratio"],
                f"{key}xia_strength_0_lean_change_deg": view["xia_samples"][
                    "strength_0_lean_change_deg"
                ],
                f"{key}xia_strength_0_mpjpe_h": view["xia_samples"]["strength_0_mpjpe_h"],
                f"{key}upright_walk_added_lean_deg": {
                    s: v["added_lean_deg"]
                    for s, v in upright.get("lean_per_target_style", {}).items()
                },
            }
        )
    met = {}
    for k, (direction, target) in TARGETS.items():
        value = values[k]
        worst = min(value.values(), default=None) if isinstance(value, dict) else value
        met[k] = (
            None if worst is None else (worst <= target if direction == "max" else worst >= target)
        )
    return {"values": values, "targets": {k: list(v) for k, v in TARGETS.items()}, "met": met}


def _cache_identity(prepared, iterations: int, seed: int, rows: int) -> str:
    """Which data and settings a cached classifier was trained with."""
    import hashlib

    h = hashlib.sha256()
    for a in (
        prepared.windows,
        prepared.window_is_test,
        prepared.style_index,
        prepared.content_index,
        prepared.stats["pos3d_mean"],
    ):
        h.update(np.ascontiguousarray(a).tobytes())
    return f"{h.hexdigest()[:16]}-{iterations}-{seed}-{rows}"


def _per_style_sample(w: Windows, rows, per_style: int, rng) -> np.ndarray:
    out = []
    for s in np.unique(w.style[rows]):
        r = rows[w.style[rows] == s]
        out.append(rng.choice(r, min(per_style, len(r)), replace=False))
    return np.sort(np.concatenate(out))


def _check_same_representation(stylizer: Stylizer, prepared) -> None:
    """The cache must be the one the model was trained on (same normalisation)."""
    for key in ("content_mean", "content_std", "pos3d_mean", "pos3d_std"):
        a, b = np.asarray(stylizer.stats[key]), np.asarray(prepared.stats[key])
        if a.shape != b.shape or not np.allclose(a, b, atol=1e-4):
            raise ValueError(
                f"the data cache's {key} differs from the model's: "
                "evaluate a model on the cache it was trained from"
            )


# --- 4. foot skating --------------------------------------------------------------------------


def held_out_clips(
    prepared,
    limit: int | None,
    upright_walks: bool = False,
    keep=None,
    data_dir: Path | None = None,
) -> list:
    """Whole held-out clips as (name, Motion), read from the archives (dataset-1 first, then
    dataset-2 until `limit`), alternating datasets so both are represented; limit None:
    every one. upright_walks: only the `walk*` takes of the `normal` style. keep: a further
    test on a clip's entry of prepared.meta["clips"] (its name, style, content). data_dir:
    the archives' folder (default the full data, motion.paths.bandai_dir())."""
    from model.training.data import ARCHIVES, iter_archive
    from motion.bvh import loads
    from motion.paths import bandai_dir

    def wanted(clip: dict) -> bool:
        if upright_walks and not (clip["content"].startswith("walk") and clip["style"] == "normal"):
            return False
        return keep is None or bool(keep(clip))

    flags = _clip_is_test(prepared)
    test = {
        c["name"] for c, t in zip(prepared.meta["clips"], flags, strict=True) if t and wanted(c)
    }
    per_archive = None if limit is None else max(1, limit // len(ARCHIVES))
    clips = []
    for archive in ARCHIVES:
        found = 0
        for stem, data, _ in iter_archive((data_dir or bandai_dir()) / archive):
            if data is not None and stem in test:
                clips.append((stem, loads(data)))
                found += 1
                if per_archive is not None and found >= per_archive:
                    break
    return clips


def _clip_is_test(prepared) -> np.ndarray:
    is_test = np.zeros(len(prepared.meta["clips"]), bool)
    is_test[prepared.windows[prepared.window_is_test, 0]] = True
    return is_test


def foot_skating(
    stylizer: Stylizer, prepared, rng, clips, limit: int, data_dir: Path | None = None
) -> dict:
    from motion.contacts import foot_contacts, skating
    from motion.kinematics import forward_kinematics
    from motion.rigs import joint_map

    if clips is None:
        clips = held_out_clips(prepared, limit, data_dir=data_dir)
    if not clips or not stylizer.styles:
        return {"skipped": "no test clips or no style library"}
    rows: dict[str, list[float]] = {
        "input": [],
        "output_without_cleanup": [],
        "output_with_cleanup": [],
    }
    for name, motion in clips:
        own = next((c["style"] for c in prepared.meta["clips"] if c["name"] == name), None)
        target = rng.choice([s for s in stylizer.styles if s != own])
        code = stylizer.library_code(target)
        contacts = foot_contacts(motion)
        roles = joint_map(motion.skeleton)
        feet = [roles[n] for n in ("Foot_L", "Toes_L", "Foot_R", "Toes_R")]  # contacts' order

        def skate(m, feet=feet, contacts=contacts):
            pos, _ = forward_kinematics(m)
            return skating(pos[:, feet], contacts, m.frame_time)

        rows["input"].append(skate(motion))
        for key, fix in (("output_without_cleanup", False), ("output_with_cleanup", True)):
            out, _ = stylizer.transfer(motion, code, foot_fix=fix, velocity_warp=False)
            rows[key].append(skate(out))
    result: dict[str, Any] = {k: float(np.mean(v)) for k, v in rows.items()}
    result.update(
        unit="cm/s (Bandai rig), mean horizontal foot speed during content contacts",
        clips=[n for n, _ in clips],
    )
    return result


# --- 5. figures -------------------------------------------------------------------------------


def figures(
    w: Windows, rows, z3, z2, styles, contents, out_dir: Path, run_dir, methods=("pca", "tsne")
) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.decomposition import PCA
    from sklearn.manifold import TSNE
    from sklearn.model_selection import cross_val_score
    from sklearn.neighbors import KNeighborsClassifier

    labels = w.style[rows]
    content_codes = _batched(
        lambda x: w.s.run("content_encoder", content=x), w.content_input(rows)
    ).reshape(len(rows), -1)
    cmap = plt.get_cmap("tab20")
    out = {}

    def embed(x, method):
        if method == "pca":
            return PCA(2, random_state=0).fit_transform(x)
        if x.shape[1] > 50:  # the usual PCA-50 before t-SNE: same picture, much faster
            x = PCA(50, random_state=0).fit_transform(x)
        return TSNE(2, init="pca", perplexity=min(30, len(x) // 4), random_state=0).fit_transform(x)

    def knn(x, y):  # 5-NN, up to 5-fold: how much a code space clusters by label
        folds = min(5, int(np.unique(y, return_counts=True)[1].min()))
        if folds < 2:
            return None
        return float(cross_val_score(KNeighborsClassifier(5), x, y, cv=folds).mean())

    out["knn_style_accuracy_style_codes_3d"] = knn(z3, labels)
    out["knn_style_accuracy_style_codes_2d"] = knn(z2, labels)
    out["knn_style_accuracy_content_codes"] = knn(content_codes, labels)
    out["knn_content_accuracy_content_codes"] = knn(content_codes, w.content[rows])
    out["chance_style"] = float(1.0 / len(np.unique(labels)))

    for method in methods:
        both = embed(np.concatenate([z3, z2]), method)
        fig, ax = plt.subplots(figsize=(8, 7))
        for s in np.unique(labels):
            m = labels == s
            xy3, xy2 = both[: len(z3)][m], both[len(z3) :][m]  # (n, 2) each
            ax.scatter(xy3[:, 0], xy3[:, 1], s=10, color=cmap(s % 20), marker="o", label=styles[s])
            ax.scatter(xy2[:, 0], xy2[:, 1], s=14, color=cmap(s % 20), marker="x")
        ax.set_title(f"style codes ({method.upper()}): o = E_S^3D, x = E_S^2D of a projection")
        ax.legend(fontsize=7, markerscale=1.5, ncol=2)
        fig.tight_layout()
        fig.savefig(out_dir / f"style_codes_{method}.png", dpi=90)
        plt.close(fig)

        emb = embed(content_codes, method)
        fig, axes = plt.subplots(1, 2, figsize=(15, 7))
        for s in np.unique(labels):
            m = labels == s
            axes[0].scatter(*emb[m].T, s=8, color=cmap(s % 20), label=styles[s])
        axes[0].set_title(f"content codes ({method.upper()}) by style")
        axes[0].legend(fontsize=7, ncol=2)
        cl = w.content[rows]
        for c in np.unique(cl):
            m = cl == c
            axes[1].scatter(
                *emb[m].T,
                s=8,
                color=plt.get_cmap("gist_ncar")(c / max(1, cl.max())),
                label=contents[c],
            )
        axes[1].set_title("content codes by content")
        axes[1].legend(fontsize=6, ncol=3)
        fig.tight_layout()
        fig.savefig(out_dir / f"content_codes_{method}.png", dpi=90)
        plt.close(fig)

    if run_dir is not None and (Path(run_dir) / "log.csv").exists():
        from model.training.train import plot_losses

        plot_losses(Path(run_dir) / "log.csv", out_dir / "losses.png")
    out["files"] = sorted(p.name for p in out_dir.glob("*.png"))
    return out
