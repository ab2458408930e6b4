"""What splitting the content residual costs: one transfer at keep_posture 0.5 (the single
turn by the whole residual, the default) against 0 and 1 (the residual split into its slow
part and the rest, model/runtime/transfer.py posture_part), in one process.

Usage: python benchmarks/bench_keep_posture.py [--model model/bundled] [--repeats 20]

Each of the three Xia samples through the whole transfer (the service's defaults otherwise, no
velocity warp, style "sad"); printed: the median ms of the decode stage and of the whole
transfer per setting, and their ratio to keep_posture 0.5 measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.runtime.inference import BUNDLED_DIR, Stylizer  # noqa: E402
from motion.bvh import load as load_bvh  # noqa: E402
from motion.paths import samples_dir  # noqa: E402

SETTINGS = (0.5, 0.0, 1.0)  # the first is the baseline


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(BUNDLED_DIR), help="model folder")
    parser.add_argument("--repeats", type=int, default=20, help="transfers per clip and setting")
    args = parser.parse_args()
    stylizer = Stylizer.load(Path(args.model))
    code = stylizer.library_code("sad")
    clips = [load_bvh(f) for f in sorted((samples_dir() / "bvh").glob("xia_*.bvh"))]
    times: dict[float, dict[str, list[float]]] = {p: {"decode": [], "total": []} for p in SETTINGS}
    for _ in range(args.repeats):
        for clip in clips:
            for posture in SETTINGS:  # interleaved, so that drift in the machine hits all alike
                _, info = stylizer.transfer(clip, code, velocity_warp=False, posture=posture)
                for stage in ("decode", "total"):
                    times[posture][stage].append(info["timings_ms"][stage])
    base = {stage: float(np.median(times[SETTINGS[0]][stage])) for stage in ("decode", "total")}
    print(f"{len(clips)} clips x {args.repeats} repeats per setting; median ms (ratio to 0.5)")
    for posture in SETTINGS:
        cells = []
        for stage in ("decode", "total"):
            ms = float(np.median(times[posture][stage]))
            cells.append(f"{stage} {ms:7.1f} ({ms / base[stage]:.2f}x)")
        print(f"keep_posture {posture:g}: " + "   ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
