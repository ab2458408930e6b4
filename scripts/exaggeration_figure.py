"""Trunk lean over time at strengths 0, 1, 1.5 and 2 (docs/strength.md): a Bandai normal
walk (the training actor) and a Xia sample (another actor and rig) in `sad`, through the
project's pipeline at its defaults, with the lean of motion/metrics.py (the neck over the
hips, facing +Z, the definition of ../shared/tools/motion_metrics.py) on every frame.

    .venv/bin/python scripts/exaggeration_figure.py [--out docs/exaggeration.png] [--shared]

Prints the mean lean and the lean added to the content per strength; --shared also
writes each output as BVH and prints the independent script's lean of it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from model import api  # noqa: E402
from motion import bvh, metrics  # noqa: E402
from motion.paths import shared_dir  # noqa: E402
from tests.motion.motion_data import bandai, xia  # noqa: E402

STYLE = "sad"
STRENGTHS = (0.0, 1.0, 1.5, 2.0)
CLIPS = {
    "Bandai dataset-1_walk_normal_001": lambda: bandai("walk_normal_001"),
    "Xia xia_neutral_16_000": lambda: xia("xia_neutral_16_000.bvh"),
}


def lean_per_frame(motion) -> np.ndarray:
    """(T at 30 fps,) forward lean of the neck over the hips, degrees (metrics.lean_deg's
    mean is the mean of this)."""
    loc = metrics.motion_local(motion)
    names = motion.skeleton.names
    d = loc[:, metrics.find_joint(names, "neck")] - loc[:, metrics.find_joint(names, "hips")]
    return np.degrees(np.arctan2(d[:, 2], d[:, 1]))


def shared_lean(motion, folder: Path, name: str) -> float:
    path = folder / f"{name}.bvh"
    path.write_text(bvh.dumps(motion))
    tool = shared_dir() / "tools" / "motion_metrics.py"
    row = subprocess.run(
        [sys.executable, str(tool), str(path)], capture_output=True, text=True, check=True
    ).stdout
    return float(row.split(" lean ")[1].split()[0])  # "...: HF h  accel a H/s^2  lean x deg"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "exaggeration.png"))
    parser.add_argument("--shared", action="store_true", help="also the independent lean")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stylizer = api.load()
    fig, axes = plt.subplots(1, len(CLIPS), figsize=(11, 3.8), sharey=False)
    tmp_dir = tempfile.TemporaryDirectory()
    tmp = Path(tmp_dir.name)
    for ax, (title, load) in zip(axes, CLIPS.items(), strict=True):
        content = load()
        base = lean_per_frame(content)
        t = np.arange(len(base)) / metrics.FPS
        ax.plot(t, base, color="black", lw=2.2, label=f"content ({base.mean():.1f} deg)")
        print(f"{title}: content lean {base.mean():.2f} deg")
        colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(STRENGTHS)))
        for s, colour in zip(STRENGTHS, colours, strict=True):
            out, _ = api.stylize(content, STYLE, stylizer=stylizer, strength=s)
            lean = lean_per_frame(out)
            added = lean.mean() - base.mean()
            line = f"  strength {s:g}: lean {lean.mean():6.2f}, added {added:+6.2f} deg"
            if args.shared:
                line += f"; shared script's lean {shared_lean(out, tmp, f'{title[:5]}_{s:g}')}"
            print(line)
            ax.plot(t[: len(lean)], lean, color=colour, lw=1.4,
                    ls="--" if s == 0 else "-",
                    label=f"{STYLE} at {s:g} ({added:+.1f} deg)")  # fmt: skip
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("trunk lean, neck over hips (deg, + forward)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(f"Trunk lean at strengths 0-2, style '{STYLE}' (defaults: keep_posture 0.5)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
