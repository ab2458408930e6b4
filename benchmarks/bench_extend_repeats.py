"""How alike the repeats of an extended walk are (issue 16, `extend`): the mean distance of
each frame's body pose from the same frame one loop later, in body heights; and, so that a
drifting pace alone cannot make repeats look different, from the nearest pose of the next
repeat within +-8 frames of it ("aligned").

    .venv/bin/python benchmarks/bench_extend_repeats.py [--seconds 20] [--styles elderly sad]
        [--figure PNG] [--amounts 0.1 0.15 0.3] [--other-walks] [--json OUT]

The held-out walk dataset-1_walk_happy_001 (7.1 s) prolonged with `pipeline.extended`, with
its chain of variations (variation_spread 1, the default) and with none (spread 0: every
repeat the same code, so the repeats differ only where the crossfades and the foot cleanup
make them), with its drifting pace (variation_timing 1, the default) and without (0), with
its content noise (variation_noise, default 0.2) and without (0): RUNS; against the distance
between two styles' extends of the same frames (content's pace, no noise). A repeat a
viewer can spot is one whose poses come back alike: a ratio of 0 is an exact repeat; 1 is
as different as another style.

The natural reference: the captured walk itself, and its plain transfer in each style (not
prolonged), measured the same way at the same period, from the loop's first frame: how much a real
walker's own performance differs one loop later. Repeats that differ at least that much are
no more alike than the captured walk's own cycles are.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from model.runtime.variations import DEFAULT_NOISE
from motion import cycles
from motion.paths import REPO_ROOT


def held_out_walk():
    from model.training.data import clip_bytes
    from motion import bvh

    return bvh.loads(clip_bytes("dataset-1_walk_happy_001"))


def repeat_distance(motion, first: int, period: int, slack: int = 0) -> float:
    """Mean body-pose distance (body heights) of frames t >= first from frame t + period,
    or from the nearest pose of frames t + period +- slack."""
    from motion import metrics as M

    local = M.motion_local(motion, rate=motion.fps)[:, cycles.body_joints(motion.skeleton)]
    t = np.arange(first, len(local) - period - slack)
    shifts = [
        np.linalg.norm(local[t] - local[t + period + k], axis=-1).mean(axis=-1)
        for k in range(-slack, slack + 1)
    ]
    return float(np.min(shifts, axis=0).mean())


# (variation_spread, variation_timing, variation_noise) of each run: the defaults first
RUNS = (
    (1.0, 1.0, DEFAULT_NOISE),
    (1.0, 1.0, 0.0),
    (1.0, 0.0, DEFAULT_NOISE),
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 0.0),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--styles", nargs="+", default=["elderly", "sad"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", help="also draw the repeats' curves overlaid into this PNG")
    ap.add_argument(
        "--amounts",
        nargs="*",
        type=float,
        default=[],
        help="also the defaults with these variation_noise amounts (the choice of the default)",
    )
    ap.add_argument(
        "--other-walks",
        action="store_true",
        help="also every held-out walk of dataset 1 of at least 6 s, at the content's pace, "
        "with and without the noise, and the captured walk where it lasts a second period",
    )
    ap.add_argument("--json", help="also write the report here")
    args = ap.parse_args()

    from model import pipeline
    from model.runtime.inference import Stylizer

    stylizer = Stylizer.load()
    walk = held_out_walk()
    rows, aligned, outs = {}, {}, {}
    for style in args.styles:
        chosen = pipeline.library_style(stylizer, style)
        for spread, timing, noise in RUNS:
            out, info = extend(
                stylizer, walk, chosen, args, amount=spread, timing=timing, noise=noise
            )
            i, j = info["extend"]["loop_frames"]
            name = f"{style}, spread {spread:g}, timing {timing:g}, noise {noise:g}"
            rows[name] = repeat_distance(out, j, j - i)
            aligned[name] = repeat_distance(out, j, j - i, slack=8)
            outs[(style, spread, timing, noise)] = out
    # (i, j: the loop, the same for every run above: the content's)
    natural = {"content": repeat_distance(walk, i, j - i, slack=8)}
    for style in args.styles:
        plain, _ = pipeline.transfer(stylizer, walk, pipeline.library_style(stylizer, style))
        natural[f"{style}, plain transfer"] = repeat_distance(plain, i, j - i, slack=8)
    # the unit: two styles' extends of the same frames (content's pace, no noise)
    between = body_distance(*(outs[(s, 1.0, 0.0, 0.0)] for s in args.styles[:2]))
    report = {
        "loop_frames": [i, j],
        "loop_seconds": (j - i) / walk.fps,
        "repeat_distance_h": rows,
        "between_styles_h": between,
        "ratio_to_between_styles": {k: v / between for k, v in rows.items()},
        "aligned_repeat_distance_h": aligned,
        "aligned_ratio_to_between_styles": {k: v / between for k, v in aligned.items()},
        "natural_aligned_distance_h": natural,
        "natural_aligned_ratio_to_between_styles": {k: v / between for k, v in natural.items()},
    }
    if args.amounts:
        report["noise_sweep_aligned_ratio"] = noise_sweep(stylizer, walk, args, between)
    if args.other_walks:
        report["held_out_walks"] = other_walks(stylizer, args)
    print(json.dumps(report, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    if args.figure:
        style = args.styles[0]
        figure(
            args.figure,
            walk,
            {
                "no noise": outs[(style, 1.0, 0.0, 0.0)],
                f"noise {DEFAULT_NOISE:g} (the default)": outs[(style, 1.0, 0.0, DEFAULT_NOISE)],
            },
            (i, j),
            style,
        )


def extend(stylizer, walk, style, args, **variation):
    """pipeline.extended of the walk to --seconds with --seed (variation: amount, timing,
    noise; the defaults otherwise)."""
    from model import pipeline

    return pipeline.extended(
        stylizer, walk, style, None, seconds=args.seconds, seed=args.seed, **variation
    )


def body_distance(a, b) -> float:
    """Mean distance of the body's joints (body heights) between two motions, frame by frame:
    the unit, two styles' extends of the same frames."""
    from motion import metrics as M

    la, lb = (M.motion_local(m, rate=m.fps)[:, cycles.body_joints(m.skeleton)] for m in (a, b))
    return float(np.linalg.norm(la - lb, axis=-1).mean())


def aligned_ratio(out, info, between: float) -> float:
    i, j = info["extend"]["loop_frames"]
    return repeat_distance(out, j, j - i, slack=8) / between


def noise_sweep(stylizer, walk, args, between: float) -> dict:
    """{amount: {style: aligned ratio}} of the defaults with other noise amounts."""
    from model import pipeline

    sweep = {}
    for amount in args.amounts:
        sweep[f"{amount:g}"] = {
            style: aligned_ratio(
                *extend(
                    stylizer, walk, pipeline.library_style(stylizer, style), args, noise=amount
                ),
                between,
            )
            for style in args.styles
        }
    return sweep


def other_walks(stylizer, args) -> dict:
    """Per held-out walk of dataset 1 (>= 6 s): aligned ratios at the content's pace without
    and with the default noise, in units of that walk's two styles' extends (no noise), and
    the captured walk's own where it lasts a loop period past the loop's start (else None)."""
    from model import pipeline
    from model.training.data import clip_bytes
    from motion import bvh

    split = json.loads((REPO_ROOT / "model" / "training" / "split.json").read_text())
    names = sorted(n for n in split["test"] if n.startswith("dataset-1_walk_"))
    found = {}
    for name in names:
        walk = bvh.loads(clip_bytes(name))
        if walk.num_frames / walk.fps < 6.0:
            continue
        runs = {}
        for style in args.styles[:2]:
            chosen = pipeline.library_style(stylizer, style)
            for noise in (0.0, DEFAULT_NOISE):
                runs[(style, noise)] = extend(stylizer, walk, chosen, args, timing=0.0, noise=noise)
        between = body_distance(*(runs[(s, 0.0)][0] for s in args.styles[:2]))
        i, j = runs[(args.styles[0], 0.0)][1]["extend"]["loop_frames"]
        long_enough = walk.num_frames > j + 20  # at least 20 frames of a second period
        found[name] = {
            "seconds": walk.num_frames / walk.fps,
            "loop_frames": [i, j],
            "captured": repeat_distance(walk, i, j - i, slack=8) / between if long_enough else None,
            **{
                f"{style}, noise {noise:g}": aligned_ratio(*runs[(style, noise)], between)
                for style, noise in runs
            },
        }
    return found


def figure(path: str, walk, extends: dict, loop: tuple[int, int], style: str) -> None:
    """Two body curves of each loop period overlaid, repeat after repeat: the captured walk
    (from the loop's start: one period and the 2.5 s the clip has after it) and the style's
    extends at the content's pace (variation_timing 0, so every repeat lines up with the
    last without any shift)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motion import metrics as M

    i, j = loop
    period = j - i
    names = walk.skeleton.names
    hand, head = names.index("Hand_R"), names.index("Head")
    clips = {"captured walk": (walk, i), **{f"{style}, {k}": (m, j) for k, m in extends.items()}}
    fig, axes = plt.subplots(2, len(clips), figsize=(5 * len(clips), 6), sharey="row")
    for col, (title, (motion, first)) in enumerate(clips.items()):
        local = M.motion_local(motion, rate=motion.fps)
        for k, a in enumerate(range(first, len(local) - 1, period)):
            part = local[a : a + period]  # (the last one as far as the clip goes)
            seconds = np.arange(len(part)) / motion.fps
            axes[0, col].plot(seconds, part[:, hand, 2], lw=1, label=f"period {k}")
            axes[1, col].plot(seconds, part[:, head, 1], lw=1)
        axes[0, col].set_title(title)
        axes[1, col].set_xlabel(f"seconds into the loop period ({period / walk.fps:.1f} s)")
    axes[0, 0].set_ylabel("right hand ahead of the hips (H)")
    axes[1, 0].set_ylabel("head above the hips (H)")
    axes[0, 0].legend(fontsize=7)
    axes[0, -1].legend(fontsize=7)
    fig.suptitle(
        "Repeats of a loop period overlaid: a real walker's strides differ; an exact repeat "
        "draws one line"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)


if __name__ == "__main__":
    main()
