"""Does a model decode a leaning take, coded by its own style code, at its lean?

    python scripts/pitch_probe.py --model EVAL/model [--model OTHER/model] [--degrees 0 15 30]
        [--plot docs/pitch_probe.png]

The direct probe of the trunk pitch offsets (Config.posture_pitch_range_deg): held-out
normal walks of the Bandai data are turned forward at the spine (about the axis the lean
changes most on), coded by their own style code, and decoded by the network alone (no
content residual, no foot cleanup). A model that takes its posture from the style code
gives back the added lean; one that returns the training styles' postures does not. Prints,
per model and angle, the content's lean change and the output's (the neck over the hips,
motion/metrics.py, which agrees with ../shared/tools/motion_metrics.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from style_diagnosis import lean_axis, spine_turned  # noqa: E402  (the diagnosis's spine turn)

from model.runtime import transfer as steps  # noqa: E402
from model.runtime.inference import Stylizer  # noqa: E402
from model.training.data import load  # noqa: E402
from model.training.evaluate import held_out_clips  # noqa: E402
from motion import metrics as M  # noqa: E402
from motion.skeleton import Motion  # noqa: E402


def probe(model: Path | None, walks: list[Motion], angles: list[float]) -> dict[float, tuple]:
    """angle -> (mean content lean change, mean output lean change) over the walks."""
    st = Stylizer.load(model, threads=1)
    out: dict[float, list] = {a: [] for a in angles}
    for motion in walks:
        axis, sign = lean_axis(motion)
        lean0 = None
        for a in angles:
            turned = spine_turned(motion, axis, sign * a)
            code = steps.encode_content(st, st.canonical(turned)).own_code
            decoded, _ = st.transfer(turned, code, residual=0.0, foot_fix=False)
            content, output = M.figures(turned).lean_deg, M.figures(decoded).lean_deg
            if lean0 is None:
                lean0 = (content, output)
            out[a].append((content - lean0[0], output - lean0[1]))
    return {a: tuple(np.mean(v, axis=0)) for a, v in out.items()}


def _name(model: Path | None) -> str:
    """A model folder's name for a legend (its parent's where it is called `model`)."""
    if model is None:
        return "bundled"
    return model.parent.name if model.name == "model" else model.name


def lean_curve(motion: Motion) -> np.ndarray:
    """Per-frame lean (degrees) of the neck over the hips at 30 fps (motion/metrics.py)."""
    loc = M.motion_local(motion)
    names = motion.skeleton.names
    d = loc[:, M.find_joint(names, "neck")] - loc[:, M.find_joint(names, "hips")]
    return np.degrees(np.arctan2(d[:, 2], d[:, 1]))


def plot(models: list[Path | None], walk: Motion, degrees: float, out: Path) -> None:
    """The lean of one walk over time: as it is, turned, and each model's own-code decoding
    of the turned walk."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axis, sign = lean_axis(walk)
    turned = spine_turned(walk, axis, sign * degrees)
    fig, ax = plt.subplots(figsize=(9, 3.6))

    def line(motion: Motion, **style) -> None:
        y = lean_curve(motion)
        ax.plot(np.arange(len(y)) / M.FPS, y, **style)

    line(walk, color="0.6", lw=1, label="content")
    line(turned, color="k", lw=1.5, label=f"content, spine +{degrees:g} deg")
    for model in models:
        st = Stylizer.load(model, threads=1)
        code = steps.encode_content(st, st.canonical(turned)).own_code
        decoded, _ = st.transfer(turned, code, residual=0.0, foot_fix=False)
        line(decoded, lw=1.2, label=f"{_name(model)}: own code, network alone")
    ax.set_xlabel("s")
    ax.set_ylabel("lean of the neck over the hips (deg)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", type=Path, help="model folder (repeatable)")
    ap.add_argument("--data", type=Path, default=Path("cache/bandai.npz"), help="prepared cache")
    ap.add_argument("--degrees", type=float, nargs="+", default=[0.0, 15.0, 30.0])
    ap.add_argument("--walks", type=int, default=12, help="held-out clips read for the walks")
    ap.add_argument("--plot", type=Path, help="PNG: the first walk's lean over time, turned 30")
    args = ap.parse_args(argv)
    prepared = load(args.data)
    clips = held_out_clips(prepared, args.walks, upright_walks=True)
    walks = [m for _, m in clips]
    print(f"{len(walks)} held-out normal walks; spine turned forward by {args.degrees} deg")
    for model in args.model or [None]:
        rows = probe(model, walks, args.degrees)
        print(f"model {model or 'bundled'}")
        for a, (content, output) in rows.items():
            share = output / content if abs(content) > 1e-6 else float("nan")
            print(f"  turn {a:5.1f}: content lean +{content:5.1f}, output lean {output:+5.1f} "
                  f"({share:.2f} of it)")  # fmt: skip
    if args.plot:
        plot(args.model or [None], walks[0], 30.0, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
