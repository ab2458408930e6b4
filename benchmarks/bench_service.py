"""Benchmark of the service as users run it: `stylize serve` as a process, over HTTP.

    python benchmarks/bench_service.py [--requests 20] [--clients 4] [--json out.json]

Measures, on the sample video (90 frames, 720x720) and a 4-second BVH (a Bandai Namco clip
cut to 120 frames at 30 fps):
- time from process start to listening and to ready (GET /readyz answers 200);
- POST /transfer latency, p50 and p95 over --requests sequential requests, and the same per
  stage from the Server-Timing header (parse, pose2d, style, transfer and its sub-stages,
  write);
- throughput with --clients concurrent clients (requests per second, and their latency);
- the server's peak resident memory (VmHWM).
Targets on the 2-core development machine: p50 <= 2.5 s, ready <= 3 s, RSS <= 1 GiB.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from motion import bvh  # noqa: E402
from motion.paths import bandai_dir, samples_dir  # noqa: E402

VIDEO = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"
CLIP = "dataset-1_walk_normal_001.bvh"


def four_second_bvh() -> bytes:
    """A real 30 fps Bandai clip, cut to 4 s (120 frames)."""
    with tarfile.open(bandai_dir() / "dataset-1.tar.xz", "r:xz") as tar:
        member = next(m for m in tar if m.name.endswith(CLIP))
        motion = bvh.loads(tar.extractfile(member).read())
    frames = round(4.0 / motion.frame_time)
    if motion.num_frames < frames:
        raise SystemExit(f"{CLIP} has only {motion.num_frames} frames")
    cut = motion.copy(
        rotations=motion.rotations[:frames],
        root_translation=motion.root_translation[:frames],
        translations=None if motion.translations is None else motion.translations[:frames],
    )
    return bvh.dumps(cut).encode()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(data_dir: Path, log) -> tuple[subprocess.Popen, str, dict]:
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    script = Path(sys.executable).with_name("stylize")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "service.cli"]
    start = time.perf_counter()
    proc = subprocess.Popen(
        [
            *command,
            "serve",
            "--port",
            str(port),
            "--data-dir",
            str(data_dir),
            "--log-level",
            "warning",
        ],
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    listening = None
    while time.perf_counter() - start < 120:
        if proc.poll() is not None:
            raise SystemExit("stylize serve exited; see its log")
        try:
            r = httpx.get(url + "/readyz", timeout=1)
            listening = listening or time.perf_counter() - start
            if r.status_code == 200:
                ready = time.perf_counter() - start
                return (
                    proc,
                    url,
                    {
                        "listening_s": round(listening, 3),
                        "ready_s": round(ready, 3),
                        "models_loaded_s": r.json().get("ready_seconds"),
                    },
                )
        except httpx.TransportError:
            pass
        time.sleep(0.01)
    raise SystemExit("not ready after 120 s")


def server_timing(header: str) -> dict[str, float]:
    stages = {}
    for part in header.split(","):
        name, _, dur = part.strip().partition(";dur=")
        if dur:
            stages[name] = float(dur) / 1000.0
    return stages


def transfer(http: httpx.Client, content: bytes, video: bytes) -> tuple[float, dict]:
    start = time.perf_counter()
    r = http.post("/transfer", files={"bvh": ("walk.bvh", content), "video": ("clip.mp4", video)})
    elapsed = time.perf_counter() - start
    if r.status_code != 200:
        raise SystemExit(f"POST /transfer answered {r.status_code}: {r.text[:500]}")
    return elapsed, server_timing(r.headers.get("server-timing", ""))


def percentiles(values: list[float]) -> dict:
    a = np.asarray(values)
    return {
        "p50": round(float(np.percentile(a, 50)), 3),
        "p95": round(float(np.percentile(a, 95)), 3),
        "mean": round(float(a.mean()), 3),
    }


def peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=20)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()

    content, video = four_second_bvh(), VIDEO.read_bytes()
    results: dict = {
        "machine": f"{os.cpu_count()} CPUs",
        "requests": args.requests,
        "clients": args.clients,
    }
    with tempfile.TemporaryDirectory() as tmp:
        log = open(Path(tmp) / "serve.log", "wb")  # noqa: SIM115
        proc, url, startup = start_server(Path(tmp) / "data", log)
        results["startup"] = startup
        try:
            with httpx.Client(base_url=url, timeout=300) as http:
                transfer(http, content, video)  # warm-up: first-run allocations
                latencies, stages = [], {}
                for _ in range(args.requests):
                    elapsed, timing = transfer(http, content, video)
                    latencies.append(elapsed)
                    for name, seconds in timing.items():
                        stages.setdefault(name, []).append(seconds)
                results["sequential"] = {
                    "latency_s": percentiles(latencies),
                    "stages_s": {k: percentiles(v) for k, v in stages.items()},
                }

            per_client = max(1, args.requests // args.clients)
            concurrent_latencies, lock = [], threading.Lock()

            def client() -> None:
                with httpx.Client(base_url=url, timeout=300) as http:
                    for _ in range(per_client):
                        elapsed, _ = transfer(http, content, video)
                        with lock:
                            concurrent_latencies.append(elapsed)

            threads = [threading.Thread(target=client) for _ in range(args.clients)]
            start = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - start
            results["concurrent"] = {
                "requests": len(concurrent_latencies),
                "wall_s": round(wall, 3),
                "throughput_rps": round(len(concurrent_latencies) / wall, 3),
                "latency_s": percentiles(concurrent_latencies),
            }
            results["peak_rss_mib"] = peak_rss_mib(proc.pid)
        finally:
            proc.terminate()
            proc.wait(timeout=30)
            log.close()

    seq = results["sequential"]
    print(f"machine: {results['machine']}")
    print(f"start -> listening {startup['listening_s']} s, -> ready {startup['ready_s']} s")
    print(
        f"POST /transfer x{args.requests}: p50 {seq['latency_s']['p50']} s, "
        f"p95 {seq['latency_s']['p95']} s"
    )
    for name, p in seq["stages_s"].items():
        print(f"  {name:28s} p50 {p['p50']:.3f} s  p95 {p['p95']:.3f} s")
    conc = results["concurrent"]
    print(
        f"{args.clients} clients: {conc['throughput_rps']} req/s over {conc['requests']} "
        f"requests, latency p50 {conc['latency_s']['p50']} s, p95 {conc['latency_s']['p95']} s"
    )
    print(f"peak RSS: {results['peak_rss_mib']} MiB")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
