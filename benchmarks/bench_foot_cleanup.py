"""What the foot cleanup costs in smoothness and buys in skating, on whole held-out clips.

Usage: python benchmarks/bench_foot_cleanup.py [--model model/bundled] [--cache cache/bandai.npz]

The 16 whole held-out clips of `stylize evaluate`'s part 6 (12 of any content, 4 upright
walks; model/training/evaluate.py held_out_clips) and the three Xia samples, each through the
whole transfer (Stylizer.transfer, the service's defaults, no velocity warp) in 3 library
styles (random, seed 0; sad / elderly / exhausted for the Xia samples), once without and once
with the foot cleanup. Printed per set: the HF share of the outputs over that of their
contents (motion.metrics, 30 fps: the baseline is the cleanup switched off in the same run),
mean acceleration (H/s^2), and foot skating (mean horizontal speed of the ankles and toes
over the content's contact frames, in the clip's units per second: cm on the Bandai rig;
the Xia rig's unit is about 5 cm, its legs 16.7 units long).

--figure PATH draws the right knee of one held-out upright walk in "elderly" over time:
its bend and its acceleration without the cleanup, with the cleanup's IK at a hard reach
limit (SOFT_REACH 0) and as it is (model/README.md, "Motion quality").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.runtime.inference import BUNDLED_DIR, Stylizer  # noqa: E402
from model.training.data import load  # noqa: E402
from model.training.evaluate import held_out_clips  # noqa: E402
from motion import metrics as M  # noqa: E402
from motion.bvh import load as load_bvh  # noqa: E402
from motion.contacts import foot_contacts, skating  # noqa: E402
from motion.gaps import runs as runs_of  # noqa: E402
from motion.kinematics import forward_kinematics  # noqa: E402
from motion.paths import samples_dir  # noqa: E402
from motion.rigs import FOOT_JOINTS, joint_map  # noqa: E402

LEANING = ["sad", "elderly", "exhausted"]


def measure(stylizer, clips, styles_of) -> dict[bool, np.ndarray]:
    """{foot_fix: rows of (output HF, content HF, output accel, skating)}."""
    rows: dict[bool, list] = {False: [], True: []}
    for _, motion in clips:
        roles = joint_map(motion.skeleton)
        feet = [roles[n] for n in FOOT_JOINTS]
        contacts = foot_contacts(motion)
        hf_in = M.figures(motion).hf
        for style in styles_of():
            code = stylizer.library_code(style)
            for fix in (False, True):
                out, _ = stylizer.transfer(motion, code, foot_fix=fix, velocity_warp=False)
                pos, _ = forward_kinematics(out)
                fig = M.figures(out)
                rows[fix].append(
                    (fig.hf, hf_in, fig.accel, skating(pos[:, feet], contacts, out.frame_time))
                )
    return {k: np.array(v) for k, v in rows.items()}


def knee_figure(stylizer, clip, path: Path, style: str = "elderly") -> None:
    """The right knee's bend (degrees) and acceleration (cm/s^2) over time: no cleanup, the
    cleanup with a hard reach limit, the cleanup as it is; the content's contacts shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motion import foot_cleanup

    name, motion = clip
    code = stylizer.library_code(style)
    soft = foot_cleanup.SOFT_REACH
    runs = {}
    for label, fix, share in (
        ("no cleanup", False, soft),
        ("cleanup, hard reach limit", True, 0.0),
        (f"cleanup, soft reach {soft:g} (now)", True, soft),
    ):
        foot_cleanup.SOFT_REACH = share
        try:
            out, _ = stylizer.transfer(motion, code, foot_fix=fix, velocity_warp=False)
        finally:
            foot_cleanup.SOFT_REACH = soft
        runs[label] = forward_kinematics(out)[0]
    roles = joint_map(motion.skeleton)
    hip, knee, ankle = (roles[n] for n in ("UpperLeg_R", "LowerLeg_R", "Foot_R"))
    contacts = foot_contacts(motion)[:, 2:].any(axis=1)
    t = np.arange(motion.num_frames) * motion.frame_time
    fig, axes = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    for label, pos in runs.items():
        upper, lower = pos[:, knee] - pos[:, hip], pos[:, ankle] - pos[:, knee]
        cos = np.sum(upper * lower, -1) / np.linalg.norm(upper, axis=-1)
        bend = np.degrees(np.arccos(np.clip(cos / np.linalg.norm(lower, axis=-1), -1, 1)))
        acc = np.linalg.norm(np.gradient(np.gradient(pos[:, knee], axis=0), axis=0), axis=-1)
        axes[0].plot(t, bend, label=label, lw=1.2)
        axes[1].plot(t, acc / motion.frame_time**2, label=label, lw=1.0)
    for ax in axes:
        for start, stop in runs_of(contacts):
            ax.axvspan(t[start], t[stop - 1], color="0.9", lw=0)
    axes[0].set_ylabel("right knee bend (deg)")
    axes[1].set_ylabel("knee acceleration (cm/s^2)")
    axes[1].set_xlabel(f"s ({name}, {style}; shaded: the content's right-foot contacts)")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    print(f"wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=str(BUNDLED_DIR))
    ap.add_argument("--cache", default="cache/bandai.npz")
    ap.add_argument("--figure", help="also draw the knee curves of one walk into this PNG")
    args = ap.parse_args(argv)
    stylizer = Stylizer.load(args.model, threads=1)
    prepared = load(Path(args.cache))
    walks = held_out_clips(prepared, 4, upright_walks=True)
    held_out = held_out_clips(prepared, 12) + walks
    if args.figure:
        knee_figure(stylizer, walks[0], Path(args.figure))
    xia = [(f.stem, load_bvh(f)) for f in sorted((samples_dir() / "bvh").glob("xia_*.bvh"))]
    rng = np.random.default_rng(0)
    library = list(stylizer.styles)
    sets = {
        "held-out": (held_out, lambda: list(rng.choice(library, 3, replace=False))),
        "xia": (xia, lambda: [s for s in LEANING if s in library] or library[:3]),
    }
    print(f"{'set':9s} {'cleanup':8s} {'HF ratio':>9s} {'accel':>7s} {'skating':>8s}  transfers")
    for name, (clips, styles_of) in sets.items():
        for fix, r in measure(stylizer, clips, styles_of).items():
            ratio = r[:, 0].mean() / r[:, 1].mean()
            print(
                f"{name:9s} {'on' if fix else 'off':8s} {ratio:9.3f} {r[:, 2].mean():7.3f}"
                f" {r[:, 3].mean():8.2f}  {len(r)}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
