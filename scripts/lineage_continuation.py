"""Does a lineage stopped and continued follow the curve of one that was not stopped?

    python scripts/lineage_continuation.py UNSTOPPED CONTINUED -o docs/lineage_continuation.png

UNSTOPPED_DIR is a lineage that trained on through iteration N; CONTINUED_DIR a copy of its
folder taken when its state was at iteration N, continued elsewhere (a fresh clone, a new
process: the float16 state, Adam's moments re-estimated, new random draws). Over the
iterations both logged after N, this prints, per loss, the mean of each curve over blocks of
`--block` iterations, their difference, and the noise of such a block mean: the spread of
the unstopped curve's logged rows around its own running mean, over the square root of the
rows per block. A continuation that follows the curve has differences of about that size.
The figure shows both curves over the overlap.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.training.lineage import read_log  # noqa: E402

LOSSES = ("total", "con", "adv", "reg", "trip", "dis")


def _curve(folder: Path, after: int) -> dict[int, dict[str, float]]:
    return {
        int(r["iteration"]): {k: float(r[k]) for k in LOSSES}
        for r in read_log(folder)
        if r["kind"] == "train" and int(r["iteration"]) > after
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("unstopped", type=Path)
    ap.add_argument("continued", type=Path)
    ap.add_argument("-o", "--output", type=Path, help="PNG of both curves")
    ap.add_argument("--block", type=int, default=500, help="iterations per block (default 500)")
    args = ap.parse_args(argv)

    starts = [r for r in read_log(args.continued) if r["kind"] == "start"]
    resumed_at = int(starts[-1]["iteration"])
    a, b = _curve(args.unstopped, resumed_at), _curve(args.continued, resumed_at)
    its = sorted(set(a) & set(b))
    if len(its) < 4:
        print(f"only {len(its)} logged iterations in common after {resumed_at}", file=sys.stderr)
        return 1
    step = its[1] - its[0]
    per_block = max(1, args.block // step)
    print(f"continued from iteration {resumed_at}; {len(its)} rows in common, "
          f"{its[0]}..{its[-1]}, blocks of {per_block * step} iterations")  # fmt: skip
    print(f"{'loss':6} {'unstopped':>10} {'continued':>10} {'diff':>8} {'noise':>7}  per block")
    for k in LOSSES:
        ya = np.array([a[i][k] for i in its])
        yb = np.array([b[i][k] for i in its])
        # noise of one logged row: its spread around a running mean of 5 rows
        smooth = np.convolve(ya, np.ones(5) / 5, mode="same")
        row_sd = float(np.std((ya - smooth)[2:-2])) if len(ya) > 6 else float(np.std(ya))
        noise = row_sd / np.sqrt(per_block)
        blocks = [slice(s, s + per_block) for s in range(0, len(its) - per_block + 1, per_block)]
        diffs = [float(yb[s].mean() - ya[s].mean()) for s in blocks]
        cells = " ".join(f"{d:+.3f}" for d in diffs)
        print(f"{k:6} {ya.mean():10.4f} {yb.mean():10.4f} {yb.mean() - ya.mean():+8.4f} "
              f"{noise:7.4f}  {cells}")  # fmt: skip
    if args.output:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
        for ax, k in zip(axes.flat, LOSSES, strict=True):
            ax.plot(its, [a[i][k] for i in its], lw=1, label="not stopped")
            ax.plot(its, [b[i][k] for i in its], lw=1, label=f"stopped at {resumed_at}, continued")
            ax.set_title(k)
            ax.set_xlabel("iteration")
        axes.flat[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.output, dpi=90)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
