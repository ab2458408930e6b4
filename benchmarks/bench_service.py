"""Benchmark of the service as users run it: `stylize serve` as a process, over HTTP.

    python benchmarks/bench_service.py [--requests 20] [--clients 4] [--json out.json]
        [--baseline main] [--startups 5]

Measures, on the sample video (90 frames, 720x720) and a 4-second BVH (a Bandai Namco clip
cut to 120 frames at 30 fps):
- time from process start to listening and to ready (GET /readyz answers 200);
- POST /transfer latency, p50 and p95 over --requests sequential requests, and the same per
  stage from the Server-Timing header (parse, pose2d, style, transfer and its sub-stages,
  write);
- throughput with --clients concurrent clients (requests per second, and their latency);
- the server's peak resident memory (VmHWM).
- CPU time of the server process per request (sequential part), and the throughput bound
  it implies: cores / CPU seconds per request; the 4-client throughput is reported as a
  share of it.
With --baseline REV the same is measured for a `git archive` of that revision (its server
run from a temporary folder), before this tree, and ratios are printed.
With --startups N each tree's server is also started N more times, the trees taking turns
(so load changes hit both alike): the first on a new data dir (the database created and
migrated), the others restarts on that same data dir; start -> ready is reported for the
new data dir and as the median of the restarts.
Targets (issue 12): p50 <= 0.6 s, ready <= 1.0 s, peak RSS <= 400 MiB, 4-client throughput
>= 80 % of cores / CPU seconds per request.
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


def start_server(data_dir: Path, log, tree: Path = REPO) -> tuple[subprocess.Popen, str, dict]:
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    command = [sys.executable, "-c", "import sys; from service.cli import main; sys.exit(main())"]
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
        cwd=tree,
        env=dict(os.environ, PYTHONPATH=str(tree)),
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
                        # the server's own CPU until then: less noisy than wall time on a
                        # shared machine
                        "ready_cpu_s": round(cpu_seconds(proc.pid), 3),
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


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (all its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def export(revision: str, into: Path) -> Path:
    archive = into / "baseline.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "archive", revision], cwd=REPO, stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    compiled(into / "tree")
    archive.unlink()
    return into / "tree"


def compiled(tree: Path) -> Path:
    """The tree's modules compiled to bytecode now (also where PYTHONDONTWRITEBYTECODE is
    set, as it is on some machines): start-up must not count compiling them."""
    packages = [str(tree / name) for name in ("model", "motion", "pose2d", "service")]
    subprocess.run([sys.executable, "-m", "compileall", "-q", *packages], check=True)
    return tree


def startup_times(trees: dict[str, Path], count: int) -> dict[str, dict]:
    """start -> ready of `count` starts per tree, taking turns: a new data dir, then restarts."""
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(count):
            for name, tree in trees.items():
                data_dir = Path(tmp) / name.replace(" ", "_")
                with open(Path(tmp) / "serve.log", "ab") as log:
                    proc, _, startup = start_server(data_dir, log, tree)
                    proc.terminate()
                    proc.wait(timeout=30)
                times[name].append((startup["ready_s"], startup["ready_cpu_s"]))
    return {
        name: {
            "new_data_dir_ready_s": values[0][0],
            "new_data_dir_ready_cpu_s": values[0][1],
            "restart_ready_s": sorted(wall for wall, _ in values[1:]),
            "restart_ready_median_s": float(np.median([wall for wall, _ in values[1:]])),
            "restart_ready_cpu_median_s": float(np.median([cpu for _, cpu in values[1:]])),
        }
        for name, values in times.items()
    }


def measure(tree: Path, args, content: bytes, video: bytes) -> dict:
    results: dict = {
        "machine": f"{os.cpu_count()} CPUs",
        "requests": args.requests,
        "clients": args.clients,
    }
    with tempfile.TemporaryDirectory() as tmp:
        log = open(Path(tmp) / "serve.log", "wb")  # noqa: SIM115
        proc, url, startup = start_server(Path(tmp) / "data", log, tree)
        results["startup"] = startup
        try:
            with httpx.Client(base_url=url, timeout=300) as http:
                first, _ = transfer(http, content, video)  # warm-up: first-run allocations
                results["first_request_s"] = round(first, 3)
                latencies, stages = [], {}
                cpu_before = cpu_seconds(proc.pid)
                for _ in range(args.requests):
                    elapsed, timing = transfer(http, content, video)
                    latencies.append(elapsed)
                    for name, seconds in timing.items():
                        stages.setdefault(name, []).append(seconds)
                cpu_per_request = (cpu_seconds(proc.pid) - cpu_before) / args.requests
                results["sequential"] = {
                    "latency_s": percentiles(latencies),
                    "stages_s": {k: percentiles(v) for k, v in stages.items()},
                    "cpu_s_per_request": round(cpu_per_request, 3),
                    "throughput_bound_rps": round((os.cpu_count() or 1) / cpu_per_request, 3),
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
            results["concurrent"]["share_of_bound"] = round(
                results["concurrent"]["throughput_rps"]
                / results["sequential"]["throughput_bound_rps"],
                3,
            )
            results["peak_rss_mib"] = peak_rss_mib(proc.pid)
        finally:
            proc.terminate()
            proc.wait(timeout=30)
            log.close()
    return results


def report(name: str, results: dict, args) -> None:
    startup, seq = results["startup"], results["sequential"]
    print(f"== {name}: {results['machine']}, load average {os.getloadavg()[0]:.2f}")
    print(
        f"start -> listening {startup['listening_s']} s, -> ready {startup['ready_s']} s "
        f"({startup['ready_cpu_s']} s of server CPU)"
    )
    if "startups" in results:
        starts = results["startups"]
        print(
            f"start -> ready over {1 + len(starts['restart_ready_s'])} more starts: new data dir "
            f"{starts['new_data_dir_ready_s']} s ({starts['new_data_dir_ready_cpu_s']} s CPU), "
            f"restarts median {starts['restart_ready_median_s']} s "
            f"({starts['restart_ready_cpu_median_s']} s CPU; all: {starts['restart_ready_s']})"
        )
    print(f"first request after ready: {results['first_request_s']} s")
    print(
        f"POST /transfer x{args.requests}: p50 {seq['latency_s']['p50']} s, "
        f"p95 {seq['latency_s']['p95']} s; server CPU {seq['cpu_s_per_request']} s a request"
    )
    for stage, p in seq["stages_s"].items():
        print(f"  {stage:28s} p50 {p['p50']:.3f} s  p95 {p['p95']:.3f} s")
    conc = results["concurrent"]
    print(
        f"{args.clients} clients: {conc['throughput_rps']} req/s over {conc['requests']} "
        f"requests ({conc['share_of_bound']:.2f} of cores / CPU per request = "
        f"{seq['throughput_bound_rps']} req/s), latency p50 {conc['latency_s']['p50']} s, "
        f"p95 {conc['latency_s']['p95']} s"
    )
    print(f"peak RSS: {results['peak_rss_mib']} MiB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=20)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--baseline", help="git revision measured first, for ratios")
    parser.add_argument(
        "--startups", type=int, default=0, help="extra starts per tree, timed (at least 2)"
    )
    args = parser.parse_args()

    content, video = four_second_bvh(), VIDEO.read_bytes()
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": compiled(REPO)}
        if args.baseline:
            trees = {f"baseline {args.baseline}": export(args.baseline, Path(tmp)), **trees}
        if args.startups == 1:
            parser.error("--startups: at least 2 (a new data dir, then restarts)")
        starts = startup_times(trees, args.startups) if args.startups else {}
        for name, tree in trees.items():
            runs[name] = measure(tree, args, content, video)
            if name in starts:
                runs[name]["startups"] = starts[name]
    for name, results in runs.items():
        report(name, results, args)
    if args.baseline:
        base, ours = runs[f"baseline {args.baseline}"], runs["this tree"]
        pairs = {
            "ready_s": (base["startup"]["ready_s"], ours["startup"]["ready_s"]),
            "p50_s": (
                base["sequential"]["latency_s"]["p50"],
                ours["sequential"]["latency_s"]["p50"],
            ),
            "cpu_s_per_request": (
                base["sequential"]["cpu_s_per_request"],
                ours["sequential"]["cpu_s_per_request"],
            ),
            "peak_rss_mib": (base["peak_rss_mib"], ours["peak_rss_mib"]),
        }
        if args.startups > 1:
            for key in ("restart_ready", "restart_ready_cpu"):
                field = f"{key}_median_s"
                pairs[f"{key}_s"] = (base["startups"][field], ours["startups"][field])
            for key in ("new_data_dir_ready", "new_data_dir_ready_cpu"):
                field = f"{key}_s"
                pairs[field] = (base["startups"][field], ours["startups"][field])
        for key, (b, o) in pairs.items():
            print(f"{key:18s} baseline {b:8.3f}  this tree {o:8.3f}  ratio {b / o:5.2f}")
        rps = base["concurrent"]["throughput_rps"], ours["concurrent"]["throughput_rps"]
        print(f"{'throughput_rps':18s} baseline {rps[0]:8.3f}  this tree {rps[1]:8.3f}")
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
