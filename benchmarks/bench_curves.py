"""Cost curves: time and peak memory against video length, BVH length and concurrent clients.

    .venv/bin/python benchmarks/bench_curves.py [--videos 3 15 45 90 180] [--bvhs 4 60 180 600]
        [--clients 1 2 4 8] [--out docs] [--only video bvh clients]

- video: the sample clip (90 frames, 720x720) looped into an mp4 of each length (written
  under a temporary folder), then `track_video` on it in a fresh process (model loaded and
  imports done first, as in a running service): wall time, CPU
  time and peak RSS (VmHWM). The baseline is decoding alone (the same decoder, same file,
  same process), whose time is plotted alongside; the ratio pose2d / decode is printed.
- bvh: a 4 s Bandai clip (benchmarks/bench_service.py) looped to each length, one transfer
  (library style, foot cleanup on) in a fresh process, after a warm-up transfer of its
  first 4 s: wall time and peak RSS; the baseline
  is reading the same BVH (parse) in that process.
- clients: `stylize serve` once, then N clients each sending the sample video and the 4 s
  BVH to POST /transfer: requests per second, latency and the server's peak RSS over each
  level (VmHWM, reset between levels through /proc/PID/clear_refs). Baseline: one client.
Each curve gets a least-squares line (slope printed, drawn) and is saved as
docs/cost_{video,bvh,clients}.png.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from motion.paths import samples_dir  # noqa: E402

VIDEO = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"


def looped_video(seconds: float, path: Path) -> int:
    """The sample played forwards then backwards, repeated to `seconds`; frames written."""
    import cv2

    capture = cv2.VideoCapture(str(VIDEO))
    fps = capture.get(cv2.CAP_PROP_FPS)
    clip = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        clip.append(frame)
    capture.release()
    cycle = clip + clip[-2:0:-1]  # no jump at the seams: the tracker keeps its person
    count = int(round(seconds * fps))
    height, width = clip[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for i in range(count):
        writer.write(cycle[i % len(cycle)])
    writer.release()
    return count


def peak_rss_mib(pid: int | str = "self") -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def video_worker(path: str) -> dict:
    from pose2d import keypoint_models, track_video
    from pose2d.video import frames, probe
    from service.app import import_deferred

    import_deferred()  # as the service does once ready: the imports of the first request
    model = keypoint_models.create()  # loaded once, as in the service
    info = probe(path, max_seconds=3600)
    start = time.perf_counter()
    decoded = sum(1 for _ in frames(info, max_seconds=3600))
    decode_s = time.perf_counter() - start
    base_rss = peak_rss_mib()
    start, cpu = time.perf_counter(), time.process_time()
    tracks = track_video(path, max_seconds=3600, model=model)
    return {
        "frames": decoded,
        "found": int(tracks.person_found.sum()),
        "decode_s": decode_s,
        "pose2d_s": time.perf_counter() - start,
        "pose2d_cpu_s": time.process_time() - cpu,
        "rss_after_decode_mib": base_rss,
        "peak_rss_mib": peak_rss_mib(),
    }


def bvh_worker(path: str) -> dict:
    from model.runtime.inference import Stylizer
    from motion import bvh

    stylizer = Stylizer.load()
    code = stylizer.library_code("elderly")
    text = Path(path).read_text()
    start = time.perf_counter()
    content = bvh.loads(text)
    parse_s = time.perf_counter() - start
    # Warm-up on the first 4 s: imports, and the rig posed once (as in a running service).
    head = content.copy(
        rotations=content.rotations[:120],
        root_translation=content.root_translation[:120],
        translations=None if content.translations is None else content.translations[:120],
    )
    stylizer.transfer(head, code)
    base_rss = peak_rss_mib()
    start = time.perf_counter()
    out, _ = stylizer.transfer(content, code)
    transfer_s = time.perf_counter() - start
    start = time.perf_counter()
    bvh.dumps(out)
    return {
        "frames": content.num_frames,
        "parse_s": parse_s,
        "transfer_s": transfer_s,
        "write_s": time.perf_counter() - start,
        "rss_before_transfer_mib": base_rss,
        "peak_rss_mib": peak_rss_mib(),
    }


def in_fresh_process(function: str, path: Path) -> dict:
    code = (
        f"import json, sys; sys.path[:0] = {[str(REPO), str(REPO / 'benchmarks')]!r}; "
        f"from bench_curves import {function}; print(json.dumps({function}(sys.argv[1])))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path)], cwd=REPO, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise SystemExit(f"{function} failed on {path}:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def fit(x, y) -> tuple[float, float]:
    slope, intercept = np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)
    return float(slope), float(intercept)


def plot(path: Path, title: str, xlabel: str, x, panels: list[tuple[str, dict[str, list]]]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4))
    for ax, (ylabel, series) in zip(np.atleast_1d(axes), panels, strict=True):
        for name, y in series.items():
            slope, intercept = fit(x, y)
            (line,) = ax.plot(x, y, "o", label=f"{name}: slope {slope:.3g}")
            xs = np.linspace(min(x), max(x), 50)
            ax.plot(xs, slope * xs + intercept, "-", color=line.get_color(), alpha=0.6)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def video_curve(lengths, out: Path, tmp: Path) -> None:
    rows = []
    for seconds in lengths:
        path = tmp / f"video_{seconds:g}s.mp4"
        looped_video(seconds, path)
        row = in_fresh_process("video_worker", path) | {"seconds": seconds}
        path.unlink()
        rows.append(row)
        print(
            f"video {seconds:6g} s ({row['frames']} frames, person in {row['found']}): "
            f"pose2d {row['pose2d_s']:.2f} s ({row['pose2d_cpu_s']:.2f} s CPU), decode alone "
            f"{row['decode_s']:.2f} s, ratio decode/pose2d {row['decode_s'] / row['pose2d_s']:.3f}"
            f"; peak RSS {row['peak_rss_mib']:.0f} MiB",
            flush=True,
        )
    x = [r["seconds"] for r in rows]
    series_t = {
        "pose2d": [r["pose2d_s"] for r in rows],
        "decode alone": [r["decode_s"] for r in rows],
    }
    series_m = {"peak RSS": [r["peak_rss_mib"] for r in rows]}
    for name, y in {**series_t, **series_m}.items():
        print(f"  fit {name}: {fit(x, y)[0]:.4g} per second of video, intercept {fit(x, y)[1]:.3g}")
    plot(
        out / "cost_video.png",
        "pose2d on the 720x720 sample looped (same run: decoding alone as the baseline)",
        "video length (s)",
        x,
        [("time (s)", series_t), ("peak RSS (MiB)", series_m)],
    )


def bvh_curve(lengths, out: Path, tmp: Path) -> None:
    from bench_service import four_second_bvh

    from motion import bvh

    four = bvh.loads(four_second_bvh().decode())
    rows = []
    for seconds in lengths:
        frames = int(round(seconds / four.frame_time))
        idx = np.arange(frames) % four.num_frames
        loop = four.copy(
            rotations=four.rotations[idx],
            root_translation=four.root_translation[idx],
            translations=None if four.translations is None else four.translations[idx],
        )
        path = tmp / f"bvh_{seconds:g}s.bvh"
        path.write_text(bvh.dumps(loop))
        row = in_fresh_process("bvh_worker", path) | {"seconds": seconds}
        path.unlink()
        rows.append(row)
        print(
            f"bvh {seconds:6g} s ({row['frames']} frames): transfer {row['transfer_s']:.2f} s, "
            f"parse {row['parse_s']:.2f} s, write {row['write_s']:.2f} s; peak RSS "
            f"{row['peak_rss_mib']:.0f} MiB (before the transfer "
            f"{row['rss_before_transfer_mib']:.0f})",
            flush=True,
        )
    x = [r["seconds"] for r in rows]
    series_t = {
        "transfer": [r["transfer_s"] for r in rows],
        "parse (baseline)": [r["parse_s"] for r in rows],
    }
    series_m = {"peak RSS": [r["peak_rss_mib"] for r in rows]}
    for name, y in {**series_t, **series_m}.items():
        print(f"  fit {name}: {fit(x, y)[0]:.4g} per second of BVH, intercept {fit(x, y)[1]:.3g}")
    plot(
        out / "cost_bvh.png",
        "one transfer of a 30 fps Bandai clip looped to each length",
        "BVH length (s)",
        x,
        [("time (s)", series_t), ("peak RSS (MiB)", series_m)],
    )


def clients_curve(levels, out: Path, tmp: Path, per_client: int) -> None:
    import httpx
    from bench_service import four_second_bvh, start_server, transfer

    content, video = four_second_bvh(), VIDEO.read_bytes()
    log = open(tmp / "serve.log", "wb")  # noqa: SIM115
    proc, url, _ = start_server(tmp / "data", log)
    rows = []
    try:
        with httpx.Client(base_url=url, timeout=600) as http:
            transfer(http, content, video)
        for n in levels:
            Path(f"/proc/{proc.pid}/clear_refs").write_text("5")  # reset VmHWM
            latencies: list[float] = []
            lock = threading.Lock()

            def client(latencies=latencies, lock=lock) -> None:
                with httpx.Client(base_url=url, timeout=600) as http:
                    for _ in range(per_client):
                        elapsed, _ = transfer(http, content, video)
                        with lock:
                            latencies.append(elapsed)

            threads = [threading.Thread(target=client) for _ in range(n)]
            start = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - start
            rows.append(
                {
                    "clients": n,
                    "rps": len(latencies) / wall,
                    "p50_s": float(np.median(latencies)),
                    "peak_rss_mib": peak_rss_mib(proc.pid),
                }
            )
            r = rows[-1]
            print(
                f"clients {n}: {r['rps']:.3f} req/s ({r['rps'] / rows[0]['rps']:.2f} x one "
                f"client), latency p50 {r['p50_s']:.2f} s, server peak RSS "
                f"{r['peak_rss_mib']:.0f} MiB",
                flush=True,
            )
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
    x = [r["clients"] for r in rows]
    series_t = {"latency p50": [r["p50_s"] for r in rows]}
    series_r = {"requests/s": [r["rps"] for r in rows]}
    series_m = {"server peak RSS": [r["peak_rss_mib"] for r in rows]}
    for name, y in {**series_t, **series_r, **series_m}.items():
        print(f"  fit {name}: {fit(x, y)[0]:.4g} per client, intercept {fit(x, y)[1]:.3g}")
    plot(
        out / "cost_clients.png",
        "POST /transfer (sample video + 4 s BVH) with N concurrent clients",
        "concurrent clients",
        x,
        [("latency (s)", series_t), ("throughput (req/s)", series_r), ("MiB", series_m)],
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=float, nargs="+", default=[3, 15, 45, 90, 180])
    parser.add_argument("--bvhs", type=float, nargs="+", default=[4, 60, 180, 600])
    parser.add_argument("--clients", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--per-client", type=int, default=3, help="requests each client sends")
    parser.add_argument("--out", type=Path, default=REPO / "docs")
    parser.add_argument("--only", nargs="+", choices=["video", "bvh", "clients"])
    args = parser.parse_args()
    parts = args.only or ["video", "bvh", "clients"]
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        if "video" in parts:
            video_curve(args.videos, args.out, Path(tmp))
        if "bvh" in parts:
            bvh_curve(args.bvhs, args.out, Path(tmp))
        if "clients" in parts:
            clients_curve(args.clients, args.out, Path(tmp), args.per_client)
    print(f"load average after: {os.getloadavg()[0]:.2f} (other processes share these cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
