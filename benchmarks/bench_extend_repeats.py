"""How alike the repeats of an extended walk are (issue 16, `extend`): the mean distance of
each frame's body pose from the same frame one loop later, in body heights; and, so that a
drifting pace alone cannot make repeats look different, from the nearest pose of the next
repeat within +-8 frames of it ("aligned").

    .venv/bin/python benchmarks/bench_extend_repeats.py [--seconds 20] [--styles elderly sad]

The held-out walk dataset-1_walk_happy_001 (7.1 s) prolonged with `pipeline.extended`, with
its chain of variations (variation_spread 1, the default) and with none (spread 0: every
repeat the same code, so the repeats differ only where the crossfades and the foot cleanup
make them), each with its drifting pace (variation_timing 1, the default) and without (0),
against the distance between two styles' transfers of the same frames (content's timing). A
repeat a viewer can spot is one whose poses come back alike: a ratio of 0 is an exact
repeat; 1 is as different as another style.

The natural reference: the captured walk itself, and its plain transfer in each style (not
prolonged), measured the same way at the same period, from the loop's first frame: how much a real
walker's own performance differs one loop later. Repeats that differ at least that much are
no more alike than the captured walk's own cycles are.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def held_out_walk():
    from model.training.data import clip_bytes
    from motion import bvh

    return bvh.loads(clip_bytes("dataset-1_walk_happy_001"))


def body_joints(motion) -> list[int]:
    """The hips and every joint below them: a joint above (the Bandai rig's joint_Root, a
    static anchor) says where in the room the body is, not how it moves."""
    from motion import cycles, rigs

    return cycles.joints_below(motion.skeleton.parents, rigs.joint_map(motion.skeleton)["Hips"])


def repeat_distance(motion, first: int, period: int, slack: int = 0) -> float:
    """Mean body-pose distance (body heights) of frames t >= first from frame t + period,
    or from the nearest pose of frames t + period +- slack."""
    from motion import metrics as M

    local = M.motion_local(motion, rate=motion.fps)[:, body_joints(motion)]
    t = np.arange(first, len(local) - period - slack)
    shifts = [
        np.linalg.norm(local[t] - local[t + period + k], axis=-1).mean(axis=-1)
        for k in range(-slack, slack + 1)
    ]
    return float(np.min(shifts, axis=0).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--styles", nargs="+", default=["elderly", "sad"])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from model import pipeline
    from model.runtime.inference import Stylizer
    from motion import metrics as M

    stylizer = Stylizer.load()
    walk = held_out_walk()
    rows, aligned, outs = {}, {}, {}
    for style in args.styles:
        chosen = pipeline.library_style(stylizer, style)
        for spread in (1.0, 0.0):
            for timing in (1.0, 0.0):
                out, info = pipeline.extended(
                    stylizer,
                    walk,
                    chosen,
                    None,
                    seconds=args.seconds,
                    seed=args.seed,
                    amount=spread,
                    timing=timing,
                )
                i, j = info["extend"]["loop_frames"]
                name = f"{style}, spread {spread:g}, timing {timing:g}"
                rows[name] = repeat_distance(out, j, j - i)
                aligned[name] = repeat_distance(out, j, j - i, slack=8)
                outs[(style, spread, timing)] = out
    # (i, j: the loop, the same for every run above: the content's)
    natural = {"content": repeat_distance(walk, i, j - i, slack=8)}
    for style in args.styles:
        plain, _ = pipeline.transfer(stylizer, walk, pipeline.library_style(stylizer, style))
        natural[f"{style}, plain transfer"] = repeat_distance(plain, i, j - i, slack=8)
    a, b = (outs[(s, 1.0, 0.0)] for s in args.styles[:2])
    la, lb = (M.motion_local(m, rate=m.fps)[:, body_joints(m)] for m in (a, b))
    between = float(np.linalg.norm(la - lb, axis=-1).mean())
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
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
