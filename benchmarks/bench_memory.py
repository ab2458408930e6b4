"""Peak memory (RSS) of a long transfer: plain, with variations, with a many-segment timeline.

Usage: python benchmarks/bench_memory.py [--frames 3000] [--variations 4] [--segments 64]
           [--repo PATH] [--json out.json]

The content is the sample walk (xia_neutral_16_000.bvh) resampled to 30 fps and its cycle
prolonged to `--frames` frames (motion/cycles.py), in the 'elderly' library style, with the
service's defaults. Each case runs in a fresh Python process, which reports its peak RSS
(resource.getrusage: ru_maxrss) after loading the models and building the content, and
again after the work; the work's own cost is the difference. The cases, in one run of this
script: `plain` (one code), `variations` (N variations written one after the other into a
zip, as service/engine.py does) and `timeline` (a timeline of `--segments` segments cycling
through the library's styles). The ratio of each case's work to the plain one's is printed:
it should not grow with the number of variations or segments.

--repo runs the cases on the code of another checkout (say, an older commit made with
`git archive`), for a before/after on the same machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
import numpy as np
from model import pipeline
from model.runtime.inference import Stylizer
from motion import cycles
from motion.paths import samples_dir
from motion.resample import resample

case, frames, count, segments = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])


def peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


stylizer = Stylizer.load()
walk = pipeline.load_motion(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
content = cycles.prolong(resample(walk, 30.0), frames)
style = pipeline.library_style(stylizer, "elderly")
target = pipeline.Style(style.code, style.velocity)
before = peak_mb()
start = time.perf_counter()
if case == "plain":
    out, info = pipeline.transfer(stylizer, content, target)
    size = len(pipeline.output_bytes(out, "bvh", info["up_axis"]))
elif case == "variations":
    kwargs = dict(count=count, seed=0)
    name = pipeline.variation_name
    if hasattr(pipeline, "iter_variations"):  # one at a time into the zip (engine.py)
        archive = pipeline.ZipOutput()
        each = pipeline.iter_variations(stylizer, content, target, **kwargs)
        for i, (out, info) in enumerate(each):
            archive.add(name(i, "bvh"), pipeline.output_bytes(out, "bvh", info["up_axis"]))
            del out
        size = len(archive.getvalue())
    else:  # the code before: every variation made, then written
        outs = pipeline.variations(stylizer, content, target, **kwargs)
        files = [(name(i, "bvh"), pipeline.output_bytes(m, "bvh", info["up_axis"]))
                 for i, (m, info) in enumerate(outs)]
        size = len(pipeline.zip_bytes(files))
        info = outs[0][1]
elif case == "timeline":
    names = sorted(stylizer.styles)
    seconds = content.duration
    styles = [pipeline.library_style(stylizer, names[k % len(names)]) for k in range(segments)]
    timed = [pipeline.TimedStyle(k * seconds / segments, s, 0.5) for k, s in enumerate(styles)]
    out, info = pipeline.transfer(stylizer, content, timed)
    size = len(pipeline.output_bytes(out, "bvh", info["up_axis"]))
else:
    raise SystemExit(f"unknown case {case}")
print(json.dumps({
    "case": case, "frames": frames, "seconds": round(time.perf_counter() - start, 1),
    "setup_peak_mb": round(before, 1), "peak_mb": round(peak_mb(), 1),
    "work_mb": round(peak_mb() - before, 1), "output_bytes": size,
    "knots": info.get("knots"),
}))
"""


def run_case(repo: Path, case: str, frames: int, count: int, segments: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(repo)}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, case, str(frames), str(count), str(segments)],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{case} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000, help="content frames at 30 fps")
    parser.add_argument("--variations", type=int, default=4)
    parser.add_argument("--segments", type=int, default=64, help="0: no timeline case")
    parser.add_argument("--repo", type=Path, default=REPO, help="the checkout to measure")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    cases = ["plain", "variations"] + (["timeline"] if args.segments else [])
    results = [
        run_case(args.repo, case, args.frames, args.variations, args.segments) for case in cases
    ]
    plain = results[0]["work_mb"]
    print(f"{args.frames} frames at 30 fps ({args.frames / 30:.0f} s), code of {args.repo}")
    print(f"{'case':<22}{'peak RSS MB':>12}{'work MB':>10}{'x plain':>9}{'s':>8}")
    for r in results:
        label = r["case"]
        if label == "variations":
            label = f"variations={args.variations} ({r['knots']} knots)"
        elif label == "timeline":
            label = f"timeline ({args.segments} segm.)"
        ratio = r["work_mb"] / max(plain, 1e-9)
        print(
            f"{label:<22}{r['peak_mb']:>12.0f}{r['work_mb']:>10.0f}{ratio:>9.2f}{r['seconds']:>8}"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
