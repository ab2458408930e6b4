"""Motion stages of a transfer (retarget, resample, contacts, foot IK, velocity warp): this
tree against a baseline revision, in the same run, same inputs, outputs compared.

    .venv/bin/python benchmarks/bench_motion.py [--baseline main] [--repeats 5]

The baseline's `motion/` and `model/` are exported with `git archive` into a temporary
folder; each side runs in its own worker process (`--worker`), the two interleaved round by
round so load changes on the machine hit both alike. Cases: a 4 s Bandai clip (the
training rig, 30 fps), the Xia neutral walk (CMU rig, 120 fps: retargeting both ways), and
a long Bandai BVH (the 4 s clip looped, --long-seconds). Each transfer runs with the foot
cleanup and the velocity warp on, style "elderly" from the library. Per case it prints the
median of each timed stage (model/runtime/transfer.py's Timings) and of the whole call,
the ratio baseline / this tree, the first call of a process (which poses each rig: cached
afterwards) and the largest difference between the two sides' outputs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
STYLE = "elderly"


def worker(cases: dict[str, str], repeats: int, out_dir: Path) -> dict:
    """Runs in the side's own process: time each case, save its output arrays."""
    import scipy.interpolate  # noqa: F401  (the baseline imports it at start, this tree on use)

    from model.runtime.inference import Stylizer
    from motion import bvh

    stylizer = Stylizer.load(threads=1)
    code = stylizer.library_code(STYLE)
    velocity = stylizer.library_velocity(STYLE)
    result = {}
    for name, path in cases.items():
        content = bvh.loads(Path(path).read_text())
        runs = []
        for _ in range(repeats + 1):  # the first call poses the rigs
            start = time.perf_counter()
            out, info = stylizer.transfer(
                content, code, velocity_warp=True, style_velocity=velocity
            )
            runs.append((time.perf_counter() - start, info["timings_ms"]))
        np.savez(out_dir / f"{name}.npz", rotations=out.rotations, root=out.root_translation)
        stages = {k: statistics.median(t[k] for _, t in runs[1:]) for k in runs[1][1]}
        result[name] = {
            "first_s": runs[0][0],
            "median_s": statistics.median(r for r, _ in runs[1:]),
            "stages_ms": stages,
        }
    return result


def export(revision: str, into: Path) -> Path:
    archive = into / "baseline.tar"
    with open(archive, "wb") as f:
        subprocess.run(
            ["git", "archive", revision, "motion", "model"], cwd=REPO, stdout=f, check=True
        )
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    # Compiled now, as this tree already is: start-up must not count compiling to bytecode.
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(into / "tree")], check=True)
    return into / "tree"


def case_files(into: Path, long_seconds: float) -> dict[str, str]:
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_service import four_second_bvh

    from motion import bvh
    from motion.paths import samples_dir

    four = bvh.loads(four_second_bvh().decode())
    frames = int(round(long_seconds / four.frame_time))
    idx = np.arange(frames) % four.num_frames
    loop = four.copy(
        rotations=four.rotations[idx],
        root_translation=four.root_translation[idx],
        translations=None if four.translations is None else four.translations[idx],
    )
    cases = {
        "bandai_4s": bvh.dumps(four),
        "xia_neutral": (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").read_text(),
        f"bandai_{long_seconds:g}s": bvh.dumps(loop),
    }
    paths = {}
    for name, text in cases.items():
        path = into / f"{name}.bvh"
        path.write_text(text)
        paths[name] = str(path)
    return paths


def run_side(tree: Path, cases: dict, repeats: int, out_dir: Path) -> dict:
    out_dir.mkdir(exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = (
        "import json, sys; from pathlib import Path; sys.path.insert(0, sys.argv[1]); "
        "from bench_motion import worker; "
        "print(json.dumps(worker(json.loads(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4]))))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(REPO / "benchmarks"), json.dumps(cases), str(repeats)]
        + [str(out_dir)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"worker in {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="main", help="git revision to compare against")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=2, help="interleaved worker runs a side")
    parser.add_argument("--long-seconds", type=float, default=180.0)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        cases = case_files(tmp_path, args.long_seconds)
        sides = {"baseline": export(args.baseline, tmp_path), "this tree": REPO}
        results: dict[str, list[dict]] = {side: [] for side in sides}
        for _ in range(args.rounds):
            for side, tree in sides.items():
                results[side].append(run_side(tree, cases, args.repeats, tmp_path / side))
        print(
            f"baseline {args.baseline} vs this tree; {os.cpu_count()} CPUs, load average "
            f"{os.getloadavg()[0]:.2f}; median of {args.repeats} calls x {args.rounds} rounds"
        )
        for case in cases:
            base = [r[case] for r in results["baseline"]]
            ours = [r[case] for r in results["this tree"]]
            a = np.load(tmp_path / "baseline" / f"{case}.npz")
            b = np.load(tmp_path / "this tree" / f"{case}.npz")
            diff = max(
                float(np.abs(a["rotations"] - b["rotations"]).max()),
                float(np.abs(a["root"] - b["root"]).max()),
            )
            print(f"\n{case}: outputs differ by at most {diff:.2e}")
            print(f"  {'stage':16} {'baseline ms':>12} {'this tree ms':>13} {'ratio':>6}")
            for stage in base[0]["stages_ms"]:
                x = statistics.median(r["stages_ms"][stage] for r in base)
                y = statistics.median(r["stages_ms"].get(stage, float("nan")) for r in ours)
                print(f"  {stage:16} {x:12.1f} {y:13.1f} {x / y:6.2f}")
            for key, label in (("first_s", "first call"), ("median_s", "later calls")):
                x = statistics.median(r[key] for r in base)
                y = statistics.median(r[key] for r in ours)
                print(f"  {label:16} {1000 * x:12.1f} {1000 * y:13.1f} {x / y:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
