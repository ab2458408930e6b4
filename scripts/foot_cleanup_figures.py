"""What the foot cleanup does to smoothness and to the floor: each content x style with the
cleanup off and on, through the project's pipeline, and for each pair

- HF added: HF share (energy of joint velocity above 5 Hz) with the cleanup minus without,
  computed by the independent data/tools/motion_metrics.py (the copy of
  ../shared/tools/motion_metrics.py) on the written BVH files (its own parser, FK, facing
  and body height);
- edge acceleration: at each of the content's contact starts and ends, the largest
  acceleration (H/s^2, at 30 fps, world space) of the pinned joint within 2 frames of the
  edge, p90 over the edges; the same figure for the content itself;
- below floor: the lowest joint of the output under the content's lowest joint height, in
  H (the content's body height), and the share of frames below floor - 1 % H.

    .venv/bin/python scripts/foot_cleanup_figures.py [--out FILE.json] [--bandai BVH ...]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model import pipeline  # noqa: E402
from model.options import TransferOptions  # noqa: E402
from model.runtime.inference import Stylizer  # noqa: E402
from motion import bvh, rigs  # noqa: E402
from motion.contacts import foot_contacts, skating  # noqa: E402
from motion.kinematics import forward_kinematics  # noqa: E402
from motion.paths import samples_dir  # noqa: E402

FPS = 30.0


def metrics_module():
    for base in (ROOT / "data" / "tools", ROOT.parent / "shared" / "tools"):
        path = base / "motion_metrics.py"
        if path.exists():
            spec = importlib.util.spec_from_file_location("motion_metrics", path)
            assert spec and spec.loader
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
    raise SystemExit("motion_metrics.py not found")


def height_of(positions: np.ndarray) -> float:
    """Body height as motion_metrics has it: median over frames of the vertical extent."""
    return float(np.median(positions[..., 1].max(1) - positions[..., 1].min(1)))


def at_30fps(x: np.ndarray, fps: float) -> np.ndarray:
    t = np.arange(len(x)) / fps
    tn = np.arange(0, t[-1] + 1e-9, 1.0 / FPS)
    flat = x.reshape(len(x), -1)
    out = np.stack([np.interp(tn, t, flat[:, k]) for k in range(flat.shape[1])], 1)
    return out.reshape(len(tn), *x.shape[1:])


def edge_acceleration(motion, contacts, height: float) -> float:
    """p90 over contact edges of the pinned joint's peak acceleration near the edge (H/s^2)."""
    found = rigs.joint_map(motion.skeleton)
    joints = []
    for ankle, toes in (("Foot_L", "Toes_L"), ("Foot_R", "Toes_R")):
        joints += [found[ankle], found.get(toes, found[ankle])]
    pos = at_30fps(forward_kinematics(motion)[0][:, joints], motion.fps) / height
    c = at_30fps(contacts.astype(float), motion.fps) > 0.5
    acc = np.linalg.norm(np.diff(pos, 2, axis=0), axis=-1) * FPS**2  # (T-2, 4), frame t+1
    peaks = []
    for k in range(4):
        edges = np.flatnonzero(np.diff(c[:, k].astype(int))) + 1
        for e in edges:
            if 7 <= e <= len(c) - 7:
                peaks.append(acc[e - 7 : e + 6, k].max())
    return float(np.percentile(peaks, 90)) if peaks else 0.0


def skating_h(motion, contacts, height: float) -> float:
    """Mean horizontal speed of the foot joints over their contact frames, H/s."""
    found = rigs.joint_map(motion.skeleton)
    joints = [found.get(n, found[n.replace("Toes", "Foot")]) for n in rigs.FOOT_JOINTS]
    pos = forward_kinematics(motion)[0][:, joints] / height
    return skating(pos, contacts, motion.frame_time)


def below_floor(out, content, height: float) -> tuple[float, float]:
    floor = forward_kinematics(content)[0][..., 1].min()
    low = forward_kinematics(out)[0][..., 1].min(axis=1)
    depth = (floor - low) / height
    return float(max(depth.max(), 0.0)), float(np.mean(depth > 0.01))


def row(stylizer, mm, name, content, style, strength, tmp: Path) -> dict:
    files = {}
    outs = {}
    for fix in (False, True):
        options = TransferOptions(strength=strength, foot_fix=fix)
        out, _ = pipeline.transfer(stylizer, content, style, options)
        path = tmp / f"{name}_{int(fix)}.bvh"
        pipeline.save_bvh(out, path)
        files[fix], outs[fix] = path, out
    cpos = forward_kinematics(content)[0]
    height = height_of(cpos)
    contacts = foot_contacts(content)
    raw, fixed = (mm.figures(str(files[f]))["hf"] for f in (False, True))
    depth, share = below_floor(outs[True], content, height)
    return {
        "pair": name,
        "strength": strength,
        "hf_raw": round(raw, 4),
        "hf_fixed": round(fixed, 4),
        "hf_added": round(fixed - raw, 4),
        "edge_acc_content": round(edge_acceleration(content, contacts, height), 1),
        "edge_acc_raw": round(edge_acceleration(outs[False], contacts, height), 1),
        "edge_acc_fixed": round(edge_acceleration(outs[True], contacts, height), 1),
        "skating_raw": round(skating_h(outs[False], contacts, height), 3),
        "skating_fixed": round(skating_h(outs[True], contacts, height), 3),
        "below_floor_h": round(depth, 4),
        "frames_below_1pct": round(share, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--bandai", nargs="*", type=Path, default=[])
    ap.add_argument("--strengths", nargs="*", type=float, default=[1.0])
    args = ap.parse_args()
    stylizer = Stylizer.load(threads=1)
    mm = metrics_module()
    xia = {
        n: bvh.load(samples_dir() / "bvh" / f"{n}.bvh")
        for n in ("xia_neutral_16_000", "xia_angry_13_000", "xia_old_13_000")
    }
    pairs = [("xia_neutral_16_000+xia_angry_13_000", xia["xia_neutral_16_000"],
              pipeline.style_from_motion(stylizer, xia["xia_angry_13_000"]))]  # fmt: skip
    for n, clip in xia.items():
        for s in ("sad", "elderly"):
            pairs.append((f"{n}+{s}", clip, pipeline.library_style(stylizer, s)))
    for path in args.bandai:
        clip = bvh.load(path)
        for s in ("sad", "elderly"):
            pairs.append((f"{path.stem}+{s}", clip, pipeline.library_style(stylizer, s)))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for strength in args.strengths:
            for name, clip, style in pairs:
                r = row(stylizer, mm, name, clip, style, strength, Path(tmp))
                print(json.dumps(r), flush=True)
                rows.append(r)
        official = samples_dir() / "official" / "demo_3d_2"
        raw, fixed = (mm.figures(str(official / f"{k}.bvh"))["hf"] for k in ("raw", "fixed"))
        authors = {"pair": "authors demo_3d_2", "hf_raw": round(raw, 4),
                   "hf_fixed": round(fixed, 4), "hf_added": round(fixed - raw, 4)}  # fmt: skip
        print(json.dumps(authors))
        rows.append(authors)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
