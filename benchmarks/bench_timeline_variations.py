"""Style timelines and variations, measured on the held-out takes (issue 16, part 4).

Usage: python benchmarks/bench_timeline_variations.py [--cache cache/bandai.npz]
           [--classifiers cache/eval_classifiers.pt] [--clips N] [--json out.json]
           [--figures docs/] [--amount A] [--only-figures]

Contents: the held-out clips of dataset-1 (model/training/split.json) of at least 4.5 s,
through the whole transfer (model/pipeline.py, the service's defaults). The judge is the
style classifier of `stylize evaluate` (model/training/evaluate.py: same training rows,
iterations and seed, so with --classifiers both use the very same one; needs torch).

Timelines: each clip gets a two-segment timeline, style A then style B from the middle
(0.5 s blend), A and B drawn at random. Reported, against the constant-style transfers of A
and of B of the same clip in the same run: the share of the classifier's windows (32 frames,
step 8, wholly inside a segment and outside the blend) labelled with the segment's style,
and its ratio to the constant transfer's share on the same windows (target >= 0.9); and the
blend smoothness, the largest ratio over joints of the peak acceleration in the blend to the
joint's own 99th percentile over the clip (target <= 1.5). For the network alone (no foot
cleanup), the two ways of following a timeline side by side: F's outputs mixed per frame
(what the transfer does) and F's AdaIN layers given a code per frame (Stylizer.decode_frames):
how far each strays from the constant transfers inside the segments ("leak", in units of
the distance between the two constant transfers) and its blend ratio.

Variations: 4 variations (seed 0) of each clip in one style, made four ways
(VARIATION_KINDS): one constant code each (as variations were first made), the path of codes
alone (variation timing 0, no noise), the path with each variation's own timing (no noise),
and with the content noise as well (the defaults).
Reported for each: the mean pairwise distance between variations (mean joint distance, in
body heights; also with the hips' travel taken out, "pose") against the distance between
the outputs of two different styles of the same clip; the classifier's accuracy on the
variations' windows against the plain transfer's (target >= 0.95 of it); the landing lag,
the mean number of frames from a landing of one variation's foot to the nearest landing of
the same foot in another (0 in lockstep), and the share of landings within 1 frame of it;
and the foot skating (ankles' horizontal speed over their contact frames) and the HF share
(jitter, motion/metrics.py) against the plain transfer's. With --figures, also the landing
lag of 20 variations of the figure clip (docs/variations-landings.png).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from model import pipeline
from model.runtime.inference import Stylizer
from model.runtime.timeline import Segment, Timeline, blend_acceleration_ratio
from model.runtime.variations import DEFAULT_NOISE
from motion import metrics as M
from motion.kinematics import forward_kinematics
from motion.paths import REPO_ROOT, bandai_dir

WINDOW, STEP = 32, 8
MIN_SECONDS = 4.5
BLEND = 0.5


def held_out_clips(limit: int):
    from model.training.data import iter_archive

    test = set(json.loads((REPO_ROOT / "model" / "training" / "split.json").read_text())["test"])
    clips = []
    for stem, data, _ in iter_archive(bandai_dir() / "dataset-1.tar.xz"):
        if data is None or stem not in test:
            continue
        motion = pipeline.read_motion(data)
        if motion.duration >= MIN_SECONDS:
            clips.append((stem, motion))
    return sorted(clips, key=lambda c: c[0])[:limit]


def style_classifier(cache: Path, classifiers: Path | None):
    """evaluate.py's style classifier: same rows, iterations and seed, cached by its key."""
    from model.training import evaluate as ev
    from model.training.data import load

    prepared = load(cache)
    stylizer = Stylizer.load(threads=2)
    w = ev.Windows(prepared, stylizer)
    rng = np.random.default_rng(0)
    train_rows = np.flatnonzero(~w.test)
    cap = rng.permutation(train_rows)[:60000]
    iters = 1000
    key = f"style-{ev._cache_identity(prepared, iters, 0, len(cap))}"
    predict = ev.cached_classifier(
        classifiers, key, cap, w, w.style, len(prepared.styles), iters, 0
    )
    test_rows = np.flatnonzero(w.test)
    real = float(np.mean(predict(w.positions(test_rows)) == w.style[test_rows]))
    return predict, list(prepared.styles), real


def network_timeline(stylizer: Stylizer, content, timeline: Timeline, per_frame: bool):
    """The network's part of a timeline transfer (decode with the content residual, no foot
    cleanup), canonical rig: F's outputs mixed per frame (what the transfer does), or
    per_frame: F's AdaIN layers given the per-frame code (Stylizer.decode_frames)."""
    from model.runtime import representation as rep
    from model.runtime import transfer as steps
    from motion import rotations as R

    canon = stylizer.canonical(content)
    enc = steps.encode_content(stylizer, canon)
    if not per_frame:
        codes = np.stack([s.code for s in timeline.segments])
        weights = timeline.weights(canon.num_frames, stylizer.fps)
        return steps.decode(stylizer, enc, codes, 1.0, weights=weights)
    t = enc.x.shape[1]
    content_code = stylizer.run("content_encoder", content=steps.even_frames(enc.x)[None])

    def rotations(y):
        f = rep.denormalise(y[:, :t], stylizer.stats["content_mean"], stylizer.stats["content_std"])
        return rep.rotations_from_features(f)

    q = rotations(stylizer.decode_frames(content_code, timeline.codes(t, stylizer.fps)))
    own = stylizer.run("decoder", content_code=content_code, style_code=enc.own_code[None])[0]
    weight = steps.residual_weight(1.0, steps.CONTENT_RESIDUAL)
    q = steps.with_residual(q, rotations(own), enc.rotations, weight)
    q[:, 0] = R.multiply(enc.yaw, q[:, 0])
    return stylizer.canonical_motion(canon, q)


def window_positions(stylizer: Stylizer, motion, starts) -> np.ndarray:
    """(N, 32, J, 3) the classifier's input (root-relative, facing-aligned positions) of the
    windows of `motion` starting at the given frames (the model's 30 fps)."""
    canon = stylizer.canonical(motion)
    _, _, features = stylizer.content_input(canon)
    positions = stylizer.positions_3d(features)
    return np.stack([positions[s : s + WINDOW] for s in starts])


def windows_inside(first: int, stop: int) -> list[int]:
    return list(range(first, stop - WINDOW + 1, STEP))


def body_height(positions: np.ndarray) -> float:
    return float(np.median(positions[..., 1].max(axis=1) - positions[..., 1].min(axis=1)))


def filmstrip(path: Path, motions: list, titles: list[str], frames: list[int], title: str) -> None:
    """Side views of each motion (rows) at the given frames (columns)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(motions), len(frames), figsize=(1.6 * len(frames), 2.4 * len(motions))
    )
    axes = np.atleast_2d(axes)
    for r, (motion, name) in enumerate(zip(motions, titles, strict=True)):
        positions, _ = forward_kinematics(motion)
        parents = motion.skeleton.parents
        hips = motion.skeleton.index("Hips")
        # A side view: along the hips' overall travel (z when they stay in place), and up.
        travel = positions[-1, hips] - positions[0, hips]
        travel[1] = 0.0
        norm = np.linalg.norm(travel)
        along = travel / norm if norm > 1.0 else np.array([0.0, 0.0, 1.0])
        for c, f in enumerate(frames):
            ax = axes[r, c]
            p = positions[f] - positions[f, hips] * np.array([1, 0, 1])
            x, y = p @ along, p[:, 1]
            for j, parent in enumerate(parents):
                if parent >= 0 and motion.skeleton.names[parent] != "joint_Root":  # static
                    ax.plot(x[[parent, j]], y[[parent, j]], color=f"C{r}", lw=1.5)
            ax.set_xlim(-60, 60)
            ax.set_ylim(-5, 185)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"{f / motion.fps:.1f} s", fontsize=8)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# The variations compared: "constant" one code per variation and the content's own timing
# (what variations were before the knots and the timing), "knots" the code path alone
# (timing 0, no noise), "timed" the code path and the timing (no noise: the defaults before
# the content noise), "default" all three (the service's defaults).
VARIATION_KINDS = ("constant", "knots", "timed", "default")
VARIATIONS = 4


def make_variations(stylizer: Stylizer, content, style, kind: str, count: int, amount: float):
    if kind == "constant":
        from model.runtime.variations import variation_codes

        name = stylizer.nearest_styles(style.code, k=1)[0][0]
        directions, scales = stylizer.library.spread(name)
        codes = variation_codes(style.code, directions, scales, count, 0, amount)
        return [
            pipeline.transfer(stylizer, content, pipeline.Style(c, style.velocity))[0]
            for c in codes
        ]
    timing = 0.0 if kind == "knots" else 1.0
    noise = {"default": DEFAULT_NOISE}.get(kind, 0.0)
    outs = pipeline.variations(
        stylizer, content, style, count=count, seed=0, amount=amount, timing=timing, noise=noise
    )
    return [m for m, _ in outs]


def landing_lag(motions) -> tuple[float, float]:
    """(mean frames from a landing of one motion to the nearest landing of the same foot
    in another, share of landings within 1 frame of it) over all ordered pairs."""
    from motion.cycles import landings

    feet = [landings(m) for m in motions]
    lags = []
    for a in range(len(motions)):
        for b in range(len(motions)):
            if a == b:
                continue
            for mine, theirs in zip(feet[a], feet[b], strict=True):
                if len(mine) and len(theirs):
                    lags += list(np.abs(mine[:, None] - theirs[None, :]).min(axis=1))
    if not lags:
        return float("nan"), float("nan")
    lags_array = np.asarray(lags, dtype=np.float64)
    return float(lags_array.mean()), float(np.mean(lags_array <= 1))


def foot_skating(motion) -> float:
    """Mean horizontal ankle speed over the motion's own contact frames, body heights/s."""
    from motion import rigs
    from motion.contacts import foot_contacts, skating

    p = forward_kinematics(motion)[0]
    found = rigs.joint_map(motion.skeleton)
    feet = p[:, [found["Foot_L"], found["Foot_R"]]]
    return skating(feet, foot_contacts(motion)[:, [0, 2]], motion.frame_time) / body_height(p)


def body_hf(motion) -> float:
    """HF share (motion/metrics.py) of the hips and the joints below them. Not of the Bandai
    rig's joint_Root: that static anchor, seen from the hips and turned with the facing, is
    metres away and swings with every small turn of the path (a prolonged walk's seam)."""
    from motion import cycles

    body = cycles.body_joints(motion.skeleton)
    names = [motion.skeleton.names[j] for j in body]
    return M.figures_of_local(M.motion_local(motion)[:, body], names).hf


def mean_pairwise(positions: list, height: float) -> float:
    """Mean over pairs of the mean joint distance between two motions, in body heights."""
    n = len(positions)
    return float(
        np.mean(
            [
                np.linalg.norm(positions[i] - positions[j], axis=-1).mean() / height
                for i in range(n)
                for j in range(i + 1, n)
            ]
        )
    )


def variation_figures(stylizer, content, style, plains, predict, label: int, amount: float):
    """One clip's variation figures, for each of VARIATION_KINDS (see the module)."""
    plain_a, plain_b = plains
    pa, pb = forward_kinematics(plain_a)[0], forward_kinematics(plain_b)[0]
    height = body_height(pa)
    frames = stylizer.canonical(content).num_frames
    every = windows_inside(0, frames)
    row = {
        "between_styles_h": float(np.linalg.norm(pa - pb, axis=-1).mean() / height),
        "plain_accuracy": float(
            np.mean(predict(window_positions(stylizer, plain_a, every)) == label)
        ),
        "plain_skating": foot_skating(plain_a),
        "plain_hf": body_hf(plain_a),
    }
    for kind in VARIATION_KINDS:
        motions = make_variations(stylizer, content, style, kind, VARIATIONS, amount)
        assert all(m.num_frames == plain_a.num_frames for m in motions)
        world = [forward_kinematics(m)[0] for m in motions]
        hips = plain_a.skeleton.index("Hips")
        pose = [p - p[:, hips : hips + 1] for p in world]  # the pose without the travel
        row[f"{kind}_pairwise_h"] = mean_pairwise(world, height)
        row[f"{kind}_pose_pairwise_h"] = mean_pairwise(pose, height)
        row[f"{kind}_accuracy"] = float(
            np.mean(
                [np.mean(predict(window_positions(stylizer, m, every)) == label) for m in motions]
            )
        )
        row[f"{kind}_landing_lag"], row[f"{kind}_lockstep_share"] = landing_lag(motions)
        row[f"{kind}_skating"] = float(np.mean([foot_skating(m) for m in motions]))
        row[f"{kind}_hf"] = float(np.mean([body_hf(m) for m in motions]))
    return row


def variation_summary(rows: list[dict], kind: str) -> dict:
    def mean(key):
        return float(np.nanmean([r[key] for r in rows]))

    walks = [r for r in rows if np.isfinite(r[f"{kind}_landing_lag"])]
    return {
        "pairwise_h": mean(f"{kind}_pairwise_h"),
        "pose_pairwise_h": mean(f"{kind}_pose_pairwise_h"),
        "vs_between_styles": mean(f"{kind}_pairwise_h") / mean("between_styles_h"),
        "pose_vs_between_styles": mean(f"{kind}_pose_pairwise_h") / mean("between_styles_h"),
        "accuracy": mean(f"{kind}_accuracy"),
        "vs_plain_accuracy": mean(f"{kind}_accuracy") / max(mean("plain_accuracy"), 1e-9),
        "landing_lag_frames": mean(f"{kind}_landing_lag"),
        "lockstep_share": mean(f"{kind}_lockstep_share"),
        "clips_with_landings": len(walks),
        "skating_vs_plain": mean(f"{kind}_skating") / max(mean("plain_skating"), 1e-12),
        # jitter: share of joint-velocity energy above 5 Hz (motion/metrics.py), the
        # variations' over the plain transfer's
        "hf_vs_plain": mean(f"{kind}_hf") / max(mean("plain_hf"), 1e-12),
    }


FIGURE_CLIP = "dataset-1_walk_happy_001"  # held out


def landings_figure(stylizer: Stylizer, content, style, path: Path, count: int = 20) -> dict:
    """Where the feet come down in `count` variations: one row per variation, a tick per
    landing (left foot dark, right light), constant codes against the defaults; returns
    each one's landing lag and lockstep share (landing_lag)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motion.cycles import landings

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    crowd: dict = {}
    for ax, kind, title in (
        (axes[0], "constant", "one code each, the content's timing (before)"),
        (axes[1], "default", "a path of codes and its own timing (now)"),
    ):
        motions = make_variations(stylizer, content, style, kind, count, 1.0)
        lag, share = landing_lag(motions)
        crowd[kind] = {"landing_lag_frames": lag, "lockstep_share": share}
        for r, motion in enumerate(motions):
            for foot, colour in zip(landings(motion), ("C0", "C1"), strict=True):
                ax.vlines(foot / motion.fps, r + 0.6, r + 1.4, color=colour, lw=2)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("s (blue: left foot lands, orange: right)")
    axes[0].set_ylabel("variation")
    fig.suptitle(f"{FIGURE_CLIP} (held out): {count} variations of elderly, seed 0", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return crowd


def figures(stylizer: Stylizer, folder: Path) -> dict:
    """Filmstrips of a timeline (proud, then exhausted from 3.5 s) and of 4 variations of
    elderly on a held-out walk, the landings of 20 variations (their figures returned),
    and the acceleration curve through the blend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from model.training.data import clip_bytes

    content = pipeline.read_motion(clip_bytes(FIGURE_CLIP))
    folder.mkdir(parents=True, exist_ok=True)
    proud, tired = (pipeline.library_style(stylizer, n) for n in ("proud", "exhausted"))
    change = 3.5
    out, _ = pipeline.transfer(
        stylizer, content, [pipeline.TimedStyle(0.0, proud), pipeline.TimedStyle(change, tired)]
    )
    plain_a, _ = pipeline.transfer(stylizer, content, proud)
    plain_b, _ = pipeline.transfer(stylizer, content, tired)
    ticks = [int(f) for f in np.linspace(0, out.num_frames - 1, 10)]
    filmstrip(
        folder / "timeline-filmstrip.png",
        [content, plain_a, out, plain_b],
        ["content", "proud", f"proud -> exhausted\nat {change:g} s", "exhausted"],
        ticks,
        f"{FIGURE_CLIP} (held out): a style timeline against the constant transfers",
    )
    elderly = pipeline.library_style(stylizer, "elderly")
    plain, _ = pipeline.transfer(stylizer, content, elderly)
    variations = pipeline.variations(stylizer, content, elderly, count=4, seed=0)
    filmstrip(
        folder / "variations-filmstrip.png",
        [plain] + [m for m, _ in variations],
        ["elderly"] + [f"variation {i + 1}" for i in range(4)],
        ticks,
        f"{FIGURE_CLIP} (held out): 4 variations of elderly (seed 0, the defaults)",
    )
    crowd = landings_figure(stylizer, content, elderly, folder / "variations-landings.png")
    # The acceleration through the blend: the largest over joints of acceleration / the
    # joint's own 99th percentile, for the timeline and for the two transfers cut together.
    from model.runtime.timeline import acceleration

    cut = int(change * out.fps)
    p = forward_kinematics(out)[0]
    spliced = np.concatenate(
        [forward_kinematics(plain_a)[0][:cut], forward_kinematics(plain_b)[0][cut:]]
    )
    t = np.arange(out.num_frames) / out.fps
    fig, ax = plt.subplots(figsize=(9, 3))
    for name, positions in (
        ("timeline (0.5 s blend)", p),
        ("the two transfers cut at 3.5 s", spliced),
    ):
        acc = acceleration(positions, out.fps)
        moving = np.percentile(acc, 99, axis=0) > 1e-6  # not the static joint_Root
        ratio = acc[:, moving] / np.percentile(acc[:, moving], 99, axis=0)
        ax.plot(t, ratio.max(axis=1), label=name, lw=1)
    ax.axvspan(change - 0.25, change + 0.25, color="0.85", label="blend")
    ax.axhline(1.5, color="k", ls="--", lw=0.8, label="1.5x the joint's own 99th percentile")
    ax.set_xlabel("s")
    ax.set_ylabel("max over joints of\nacceleration / own p99")
    ax.set_ylim(0, 4)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(folder / "timeline-acceleration.png", dpi=90)
    plt.close(fig)
    return {"crowd_of_20": crowd}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cache", default="cache/bandai.npz")
    parser.add_argument("--classifiers", help="evaluate's classifier cache (.pt)")
    parser.add_argument("--clips", type=int, default=12)
    parser.add_argument("--json", help="also write the figures as JSON here")
    parser.add_argument("--figures", help="write the filmstrips and curves into this folder")
    parser.add_argument(
        "--amount", type=float, default=1.0, help="variations' amount (default 1: the spread)"
    )
    parser.add_argument("--only-figures", action="store_true", help="draw the figures only")
    args = parser.parse_args()
    if args.only_figures:
        figures(Stylizer.load(threads=2), Path(args.figures or "docs"))
        return

    started = time.time()
    predict, styles, real = style_classifier(
        Path(args.cache), Path(args.classifiers) if args.classifiers else None
    )
    print(
        f"style classifier: accuracy {real:.3f} on real test windows "
        f"({time.time() - started:.0f} s)"
    )
    stylizer = Stylizer.load(threads=2)
    rng = np.random.default_rng(0)
    clips = held_out_clips(args.clips)
    label = {name: k for k, name in enumerate(styles)}
    rows = []
    for stem, content in clips:
        a, b = rng.choice(stylizer.styles, size=2, replace=False)
        sa, sb = (pipeline.library_style(stylizer, n) for n in (a, b))
        middle = round(content.duration / 2, 2)
        timeline = [pipeline.TimedStyle(0.0, sa), pipeline.TimedStyle(middle, sb, BLEND)]
        out, _ = pipeline.transfer(stylizer, content, timeline)
        plain_a, _ = pipeline.transfer(stylizer, content, sa)
        plain_b, _ = pipeline.transfer(stylizer, content, sb)
        fps = stylizer.fps
        frames = stylizer.canonical(content).num_frames
        edge = int(round((middle - BLEND / 2) * fps)), int(round((middle + BLEND / 2) * fps))
        seg = {a: windows_inside(0, edge[0]), b: windows_inside(edge[1] + 1, frames)}
        row = {"clip": stem, "A": str(a), "B": str(b)}
        for name, plain in ((a, plain_a), (b, plain_b)):
            starts = seg[name]
            got = predict(window_positions(stylizer, out, starts))
            ref = predict(window_positions(stylizer, plain, starts))
            row[f"timeline_{'A' if name == a else 'B'}"] = float(np.mean(got == label[name]))
            row[f"constant_{'A' if name == a else 'B'}"] = float(np.mean(ref == label[name]))
        mask = Timeline((Segment(0.0, sa.code), Segment(middle, sb.code, BLEND))).blend_mask(
            out.num_frames, out.fps
        )
        positions = forward_kinematics(out)[0]
        row["blend_acceleration_ratio"] = blend_acceleration_ratio(positions, mask, out.fps)
        # What the motion does in those frames without a blend: each constant transfer's
        # peak there against its own 99th percentile (the larger of the two).
        row["constant_blend_ratio"] = max(
            blend_acceleration_ratio(forward_kinematics(plain)[0], mask, out.fps)
            for plain in (plain_a, plain_b)
        )
        # The network alone: the per-frame mix of F's outputs against per-frame AdaIN codes.
        tl = Timeline((Segment(0.0, sa.code), Segment(middle, sb.code, BLEND)))
        for per_frame in (False, True):
            net = network_timeline(stylizer, content, tl, per_frame)
            consts = [
                network_timeline(stylizer, content, Timeline((Segment(0.0, s.code),)), False)
                for s in (sa, sb)
            ]
            p, pa, pb = (forward_kinematics(m)[0] for m in (net, *consts))
            between = np.linalg.norm(pa - pb, axis=-1).mean()
            inside = slice(0, edge[0]), slice(edge[1] + 1, None)
            leak = np.mean(
                [
                    np.linalg.norm(p[inside[0]] - pa[inside[0]], axis=-1).mean(),
                    np.linalg.norm(p[inside[1]] - pb[inside[1]], axis=-1).mean(),
                ]
            )
            key = "per_frame_adain" if per_frame else "output_mix"
            row[f"network_{key}_leak"] = float(leak / between)
            row[f"network_{key}_blend_ratio"] = blend_acceleration_ratio(
                p, tl.blend_mask(net.num_frames, fps), fps
            )

        # Variations of style A: the three ways side by side (VARIATION_KINDS).
        row.update(
            variation_figures(
                stylizer, content, sa, (plain_a, plain_b), predict, label[a], args.amount
            )
        )
        rows.append(row)
        print(
            f"{stem:38s} {a:>13s} -> {b:13s} segment acc {row['timeline_A']:.2f}/"
            f"{row['constant_A']:.2f} {row['timeline_B']:.2f}/{row['constant_B']:.2f}  blend "
            f"acc ratio {row['blend_acceleration_ratio']:.2f}  variations (default) "
            f"{row['default_pairwise_h']:.4f} h (pose {row['default_pose_pairwise_h']:.4f}) vs "
            f"styles {row['between_styles_h']:.4f} h, acc {row['default_accuracy']:.2f}/"
            f"{row['plain_accuracy']:.2f}, landing lag {row['default_landing_lag']:.1f} f "
            f"(constant {row['constant_landing_lag']:.1f} f)"
        )

    def mean(key):
        return float(np.mean([r[key] for r in rows]))

    tl = (mean("timeline_A") + mean("timeline_B")) / 2
    const = (mean("constant_A") + mean("constant_B")) / 2
    summary = {
        "clips": len(rows),
        "timeline_segment_accuracy": tl,
        "constant_accuracy_same_windows": const,
        "timeline_vs_constant": tl / max(const, 1e-9),
        "blend_acceleration_ratio_max": max(r["blend_acceleration_ratio"] for r in rows),
        "blend_acceleration_ratio_median": float(
            np.median([r["blend_acceleration_ratio"] for r in rows])
        ),
        "constant_blend_ratio_max": max(r["constant_blend_ratio"] for r in rows),
        "constant_blend_ratio_median": float(np.median([r["constant_blend_ratio"] for r in rows])),
        "clips_over_1_5": [
            {
                k: r[k]
                for k in ("clip", "A", "B", "blend_acceleration_ratio", "constant_blend_ratio")
            }
            for r in rows
            if r["blend_acceleration_ratio"] > 1.5
        ],
        "network_output_mix_leak": mean("network_output_mix_leak"),
        "network_output_mix_blend_ratio_max": max(
            r["network_output_mix_blend_ratio"] for r in rows
        ),
        "network_per_frame_adain_leak": mean("network_per_frame_adain_leak"),
        "network_per_frame_adain_blend_ratio_max": max(
            r["network_per_frame_adain_blend_ratio"] for r in rows
        ),
        "between_styles_h": mean("between_styles_h"),
        "plain_accuracy": mean("plain_accuracy"),
        "plain_skating": mean("plain_skating"),
        "variations": {kind: variation_summary(rows, kind) for kind in VARIATION_KINDS},
        "classifier_real_test_accuracy": real,
        "seconds": round(time.time() - started, 1),
    }
    if args.figures:
        summary.update(figures(stylizer, Path(args.figures)))
    print(json.dumps(summary, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "clips": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
