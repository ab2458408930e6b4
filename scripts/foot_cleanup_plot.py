"""docs/foot-cleanup.png: one foot's horizontal speed and height around a contact, for the
network's output without the foot cleanup, with the cleanup (motion/foot_cleanup.py), and
optionally with another version of motion/foot_cleanup.py given as a file (--variant), on
the Xia neutral sample in a library style, through the bundled model.

    .venv/bin/python scripts/foot_cleanup_plot.py [--variant FILE.py] [--style elderly]
        [--out docs/foot-cleanup.png]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model import pipeline  # noqa: E402
from model.options import TransferOptions  # noqa: E402
from model.runtime import transfer as transfer_steps  # noqa: E402
from model.runtime.inference import Stylizer  # noqa: E402
from motion import bvh, rigs  # noqa: E402
from motion.contacts import foot_contacts  # noqa: E402
from motion.kinematics import forward_kinematics  # noqa: E402
from motion.paths import samples_dir  # noqa: E402


def variant_cleanup(path: Path):
    spec = importlib.util.spec_from_file_location("foot_cleanup_variant", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.fix_foot_contacts


def transfer_with(stylizer, content, style, cleanup):
    """The transfer with `cleanup` in both of the pipeline's passes."""
    saved = pipeline.fix_foot_contacts, transfer_steps.fix_foot_contacts
    pipeline.fix_foot_contacts = transfer_steps.fix_foot_contacts = cleanup
    try:
        return pipeline.transfer(stylizer, content, style)[0]
    finally:
        pipeline.fix_foot_contacts, transfer_steps.fix_foot_contacts = saved


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", type=Path, help="another motion/foot_cleanup.py to compare")
    ap.add_argument("--style", default="elderly")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "foot-cleanup.png")
    args = ap.parse_args()
    stylizer = Stylizer.load(threads=1)
    content = bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    style = pipeline.library_style(stylizer, args.style)
    runs = {
        "no cleanup": pipeline.transfer(stylizer, content, style, TransferOptions(foot_fix=False))[
            0
        ],
        "cleanup (motion/foot_cleanup.py)": pipeline.transfer(stylizer, content, style)[0],
    }
    if args.variant:
        runs[f"variant ({args.variant.name})"] = transfer_with(
            stylizer, content, style, variant_cleanup(args.variant)
        )
    positions = forward_kinematics(content)[0]
    height = float(np.median(np.ptp(positions[..., 1], axis=1)))
    ankle = rigs.joint_map(content.skeleton)["Foot_L"]
    planted = foot_contacts(content)[:, 0]
    t = np.arange(content.num_frames) * content.frame_time
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, motion in runs.items():
        p = forward_kinematics(motion)[0][:, ankle] / height
        speed = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=-1) / content.frame_time
        top.plot(t[1:], speed, label=label, lw=1.2)
        bottom.plot(t, p[:, 1], label=label, lw=1.2)
    for ax in (top, bottom):
        lo, hi = ax.get_ylim()
        ax.fill_between(t, lo, hi, where=planted, color="0.9", step="mid", label="contact")
        ax.set_ylim(lo, hi)
    top.set_ylabel("left ankle horizontal speed (H/s)")
    bottom.set_ylabel("left ankle height (H)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8, loc="upper right")
    top.set_title(f"xia_neutral_16_000 in the library style {args.style!r}, bundled model")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
