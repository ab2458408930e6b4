"""Where a model's posture comes from: probes on held-out Bandai walks.

1. Invariance of E_C: lean each upright walk's spine by +-25 degrees (a static turn of the
   Spine joint) and transfer it with one fixed library code, network alone. How much of the
   content's lean change reaches the output says whether posture passes through E_C.
2. Own-code reconstructions: every held-out walk of the styles normal / elderly / sad /
   exhausted at strength 0 (its own E_S^3D code), network alone: its lean against the
   content's, and the lean its code adds to the upright walks.
3. The same reconstructions' error split into its static part (each joint's mean offset over
   the clip) and the rest, in body heights H (motion/metrics.py's frame).
4. The library's codes: the lean that elderly / sad / exhausted add to the upright walks from
   the library's mean code, from the mean code of the style's training walk windows only,
   and from single training walk windows' codes (does averaging lose the posture?).

    python scripts/probe_posture_sources.py [--model DIR] [-o probe.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.runtime.inference import Stylizer  # noqa: E402
from model.training.data import load  # noqa: E402
from model.training.evaluate import held_out_clips  # noqa: E402
from model.training.library import style_codes  # noqa: E402
from motion import metrics as M  # noqa: E402
from motion import rotations as R  # noqa: E402
from motion.skeleton import Motion  # noqa: E402

STYLES = ("normal", "elderly", "sad", "exhausted")


def network_alone(st: Stylizer, content: Motion, code: np.ndarray, strength: float) -> Motion:
    """The decoder's transfer without the content residual, low-pass or time warp."""
    out, _ = st.transfer(
        content, code, strength=strength, velocity_warp=False, residual=0.0, smoothing=0.0
    )
    return out


def spine_turned(motion, axis: int, degrees: float):
    """The motion with its Spine joint turned by `degrees` about its parent's local axis."""
    j = motion.skeleton.index("Spine")
    unit = np.eye(3)[axis]
    turn = R.from_axis_angle(unit, np.array(np.radians(degrees)))
    rotations = motion.rotations.copy()
    rotations[:, j] = R.multiply(turn, rotations[:, j])
    return motion.copy(rotations=rotations)


def lean_axis(motion) -> tuple[int, float]:
    """(axis, sign) of the Spine turn that leans this rig forward."""
    base = M.figures(motion).lean_deg
    change = [M.figures(spine_turned(motion, a, 20.0)).lean_deg - base for a in range(3)]
    axis = int(np.argmax(np.abs(change)))
    return axis, float(np.sign(change[axis]))


def held_out_walks(prepared) -> list[tuple[str, str, Motion]]:
    """Every held-out walk of STYLES as (name, style, Motion)."""
    style_of = {c["name"]: c["style"] for c in prepared.meta["clips"]}
    walks = held_out_clips(
        prepared, None, keep=lambda c: c["content"].startswith("walk") and c["style"] in STYLES
    )
    return [(stem, style_of[stem], motion) for stem, motion in walks]


def added_lean(st: Stylizer, upright: list[tuple[Motion, float]], code: np.ndarray) -> float:
    """Mean lean the code adds to the upright walks (each with its own lean), network alone."""
    return float(
        np.mean([M.figures(network_alone(st, u, code, 1.0)).lean_deg - lean for u, lean in upright])
    )


def library_probe(
    st: Stylizer, prepared, upright: list[tuple[Motion, float]], singles: int = 8
) -> dict:
    """Probe 4: library mean code against walk-window codes, per leaning style."""
    rng = np.random.default_rng(0)
    train = ~prepared.window_is_test
    styles_of_windows = prepared.window_styles()
    contents = np.array(prepared.meta["contents"])[prepared.content_index[prepared.windows[:, 0]]]
    out = {}
    for style in ("elderly", "sad", "exhausted"):
        rows = np.flatnonzero(train & (styles_of_windows == prepared.styles.index(style)))
        walks = rows[np.char.startswith(contents[rows].astype(str), "walk")]
        codes = style_codes(st, prepared, walks)
        picked = rng.choice(len(walks), min(singles, len(walks)), replace=False)
        single = [added_lean(st, upright, codes[i]) for i in picked]
        out[style] = {
            "library_code_deg": added_lean(st, upright, st.library_code(style)),
            "mean_of_walk_windows_deg": added_lean(st, upright, codes.mean(0)),
            "single_walk_windows_deg": float(np.mean(single)),
            "single_walk_windows_sd_deg": float(np.std(single)),
        }
        print(style, {k: round(v, 1) for k, v in out[style].items()})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="model/bundled", help="exported model folder")
    parser.add_argument("--data", default="cache/bandai.npz", help="prepared data cache")
    parser.add_argument("-o", "--output", help="write the figures as JSON here")
    args = parser.parse_args(argv)

    prepared = load(args.data)
    st = Stylizer.load(args.model, threads=1)
    # the upright walks with their own leans, measured once
    upright = [
        (c, M.figures(c).lean_deg) for _, c in held_out_clips(prepared, 4, upright_walks=True)
    ]
    axis, sign = lean_axis(upright[0][0])
    report: dict = {"model": args.model, "invariance": {}, "walks": []}

    for style in ("normal", "sad"):
        code = st.library_code(style)
        before = [M.figures(network_alone(st, c, code, 1.0)).lean_deg for c, _ in upright]
        for degrees in (-25.0, 25.0):
            content_change, output_change = [], []
            for (c, lean), out_lean in zip(upright, before, strict=True):
                turned = spine_turned(c, axis, sign * degrees)
                after = network_alone(st, turned, code, 1.0)
                content_change.append(M.figures(turned).lean_deg - lean)
                output_change.append(M.figures(after).lean_deg - out_lean)
            key = f"{style} code, spine {degrees:+.0f} deg"
            report["invariance"][key] = {
                "content_lean_change_deg": float(np.mean(content_change)),
                "output_lean_change_deg": float(np.mean(output_change)),
            }
            change = (np.mean(content_change), np.mean(output_change))
            print(f"{key}: content lean {change[0]:+.1f} deg, output {change[1]:+.1f} deg")

    for stem, style, c in held_out_walks(prepared):
        own = network_alone(st, c, st.library_code("normal"), 0.0)
        code = st.style_from_motion(c)[0]
        added = added_lean(st, upright, code)
        a, b = M.motion_local(c), M.motion_local(own)
        n = min(len(a), len(b))
        error = b[:n] - a[:n]
        static = error.mean(0, keepdims=True)
        row = {
            "clip": stem,
            "style": style,
            "content_lean_deg": M.figures(c).lean_deg,
            "own_code_lean_deg": M.figures(own).lean_deg,
            "added_to_upright_walks_deg": added,
            "mpjpe_h": float(np.linalg.norm(error, axis=-1).mean()),
            "static_part_h": float(np.linalg.norm(static, axis=-1).mean()),
            "dynamic_part_h": float(np.linalg.norm(error - static, axis=-1).mean()),
        }
        report["walks"].append(row)
        leans = (
            row["content_lean_deg"],
            row["own_code_lean_deg"],
            row["added_to_upright_walks_deg"],
        )
        print(
            f"{stem:42s} {style:9s} lean {leans[0]:5.1f} -> {leans[1]:5.1f}, adds {leans[2]:5.1f}"
        )

    report["library"] = library_probe(st, prepared, upright)
    walks = report["walks"]
    report["summary"] = {
        "walks": len(walks),
        "mpjpe_h": float(np.mean([w["mpjpe_h"] for w in walks])),
        "static_part_h": float(np.mean([w["static_part_h"] for w in walks])),
        "dynamic_part_h": float(np.mean([w["dynamic_part_h"] for w in walks])),
        "lean_slope_own_code_on_content": float(
            np.polyfit(
                [w["content_lean_deg"] for w in walks], [w["own_code_lean_deg"] for w in walks], 1
            )[0]
        ),
    }
    print(json.dumps(report["summary"], indent=1))
    if args.output:
        Path(args.output).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
