"""docs/foot-cleanup.png: one foot's horizontal speed and height around a contact's start and
end, the network's output without the cleanup, with the cleanup of commit 4ef81f6 (pins that
take hold in one frame) and with today's (eased pins), on the Xia neutral sample in the
elderly library style.

    .venv/bin/python scripts/foot_cleanup_plot.py [--out docs/foot-cleanup.png]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import types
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
from motion.floor import body_height  # noqa: E402
from motion.kinematics import forward_kinematics  # noqa: E402
from motion.paths import samples_dir  # noqa: E402

BEFORE = "4ef81f6"


def old_cleanup():
    source = subprocess.run(
        ["git", "show", f"{BEFORE}:motion/foot_cleanup.py"], cwd=ROOT, check=True,
        capture_output=True, text=True,
    ).stdout  # fmt: skip
    module = types.ModuleType("old_foot_cleanup")
    exec(compile(source, "old_foot_cleanup.py", "exec"), module.__dict__)
    return module.fix_foot_contacts


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "foot-cleanup.png")
    args = ap.parse_args()
    stylizer = Stylizer.load(threads=1)
    content = bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    style = pipeline.library_style(stylizer, "elderly")
    runs = {
        "no cleanup": pipeline.transfer(stylizer, content, style, TransferOptions(foot_fix=False))[
            0
        ]
    }
    new = pipeline.fix_foot_contacts
    old = old_cleanup()
    pipeline.fix_foot_contacts = transfer_steps.fix_foot_contacts = old
    try:
        runs[f"cleanup before ({BEFORE})"] = pipeline.transfer(stylizer, content, style)[0]
    finally:
        pipeline.fix_foot_contacts = transfer_steps.fix_foot_contacts = new
    runs["cleanup now (eased pins)"] = pipeline.transfer(stylizer, content, style)[0]
    found = rigs.joint_map(content.skeleton)
    ankle = found["Foot_L"]
    height = body_height(forward_kinematics(content)[0])
    planted = foot_contacts(content)[:, 0]
    edges = np.flatnonzero(np.diff(planted.astype(int))) + 1
    t = np.arange(content.num_frames) * content.frame_time
    lo, hi = max(edges[0] - 40, 0), min(edges[-1] + 40, content.num_frames)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for (name, motion), style_ in zip(runs.items(), ("-", "--", "-"), strict=True):
        p = forward_kinematics(motion)[0][:, ankle] / height
        speed = np.linalg.norm(np.gradient(p[:, [0, 2]], content.frame_time, axis=0), axis=-1)
        axes[0].plot(t[lo:hi], speed[lo:hi], style_, label=name)
        axes[1].plot(t[lo:hi], p[lo:hi, 1], style_, label=name)
    for ax in axes:
        ax.fill_between(
            t[lo:hi],
            0,
            1,
            where=planted[lo:hi],
            color="0.9",
            transform=ax.get_xaxis_transform(),
            label="content's contact",
        )
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("left ankle horizontal speed (H/s)")
    axes[1].set_ylabel("left ankle height (H)")
    axes[1].set_xlabel("time (s), xia_neutral_16_000 in the elderly style, 120 fps")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
