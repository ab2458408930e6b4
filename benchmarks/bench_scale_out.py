"""Benchmark of the scale-out path against the embedded one, in one run on this machine.

    python benchmarks/bench_scale_out.py [--jobs 12] [--latency-runs 5] [--rounds 2]
        [--blob-store s3|folder] [--json out.json]

Four set-ups, each as real processes on loopback, each with the same transfer job (the
sample BVH in a library style; POST /jobs/transfer, then GET /jobs/{id} until done):
- embedded, 1 and 2 job threads: `stylize serve` alone (SQLite, files, its thread pool);
- queued, 1 and 2 workers: one `stylize serve` and `stylize worker` processes (one job thread
  each) sharing PostgreSQL, an S3-compatible server (moto's, on loopback) and Redis.
For each: jobs per second for --jobs jobs submitted at once (from submitting the first to
the last one done), and the latency of one job alone (submit to done, median of
--latency-runs). The four set-ups run in turn, --rounds times, and each figure is the
median over the rounds (the machine is shared: interleaving spreads its noise over all
four). Printed as ratios: 2 against 1 worker, queued against embedded.
Needs the servers of scripts/start-servers.sh. Every process uses one onnxruntime thread.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from motion.paths import samples_dir  # noqa: E402

XIA = (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
POSTGRES = os.environ.get("STYLIZE_TEST_POSTGRES", "postgresql://postgres@127.0.0.1:5432/postgres")
REDIS = os.environ.get("STYLIZE_TEST_REDIS", "redis://127.0.0.1:6379/0")
S3_ENV = {
    "AWS_ACCESS_KEY_ID": "bench",
    "AWS_SECRET_ACCESS_KEY": "bench-secret",
    "AWS_DEFAULT_REGION": "us-east-1",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stylize() -> list[str]:
    script = Path(sys.executable).with_name("stylize")
    return [str(script)] if script.exists() else [sys.executable, "-m", "service.cli"]


class Proc:
    def __init__(self, kind: str, data_dir: Path, env: dict):
        self.kind = kind
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = data_dir.with_suffix(".log")
        args = ["--data-dir", str(data_dir)]
        if kind == "serve":
            args += ["--port", str(self.port), "--log-level", "warning"]
        with open(self.log, "wb") as out:
            self.proc = subprocess.Popen(
                [*stylize(), kind, *args],
                cwd=REPO,
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, **env},
            )

    def wait_ready(self, timeout: float = 180) -> None:
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"stylize {self.kind} exited:\n{self.log.read_text()[-2000:]}")
            if self.kind == "worker":
                if "worker ready" in self.log.read_text():
                    return
            else:
                try:
                    if httpx.get(self.url + "/readyz", timeout=1).status_code == 200:
                        return
                except httpx.TransportError:
                    pass
            time.sleep(0.1)
        raise SystemExit(f"stylize {self.kind} not ready after {timeout} s")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def submit(http: httpx.Client, style: str) -> str:
    r = http.post(
        "/jobs/transfer", files={"bvh": ("walk.bvh", XIA)}, data={"style": style}, timeout=60
    )
    r.raise_for_status()
    return r.json()["id"]


def wait_done(http: httpx.Client, job_ids: list[str]) -> None:
    """Poll the oldest unfinished job only (they finish about in order), every 20 ms: the
    polling costs the same few requests per second in every set-up."""
    pending = list(job_ids)
    while pending:
        state = http.get(f"/jobs/{pending[0]}").json()["state"]
        if state == "done":
            pending.pop(0)
            continue
        if state not in ("queued", "running"):
            raise SystemExit(f"job {pending[0]}: {state}")
        time.sleep(0.02)


def measure(api_url: str, jobs: int, latency_runs: int) -> dict:
    with httpx.Client(base_url=api_url, timeout=30) as http:
        style = http.get("/styles").json()["styles"][0]["name"]
        wait_done(http, [submit(http, style)])  # warm-up: first-call costs out of the figures
        latencies = []
        for _ in range(latency_runs):
            start = time.perf_counter()
            wait_done(http, [submit(http, style)])
            latencies.append(time.perf_counter() - start)
        start = time.perf_counter()
        ids = [submit(http, style) for _ in range(jobs)]
        wait_done(http, ids)
        seconds = time.perf_counter() - start
    return {"jobs_per_s": jobs / seconds, "latency_s": statistics.median(latencies)}


def embedded(tmp: Path, threads: int, args) -> dict:
    # A queue long enough for every job at once (the default 8 would answer 503).
    env = {
        "STYLIZE_WORKERS": str(threads),
        "STYLIZE_ONNX_THREADS": "1",
        "STYLIZE_QUEUE_LENGTH": "64",
    }
    api = Proc("serve", tmp / f"embedded-{threads}", env)
    try:
        api.wait_ready()
        return measure(api.url, args.jobs, args.latency_runs)
    finally:
        api.stop()


def queued(tmp: Path, workers: int, args, s3_endpoint: str) -> dict:
    """One API and `workers` workers; blobs in the S3 test server, or with --blob-store
    folder in a folder they share (which leaves the S3 server's own cost out)."""
    import boto3
    import psycopg

    name = "stylize_bench_" + uuid.uuid4().hex[:10]
    with psycopg.connect(POSTGRES, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    bucket = name.replace("_", "-")
    boto3.client("s3", endpoint_url=s3_endpoint, **_creds()).create_bucket(Bucket=bucket)
    env = {
        **S3_ENV,
        "STYLIZE_DATABASE_URL": POSTGRES.rsplit("/", 1)[0] + "/" + name,
        "STYLIZE_BLOB_URL": f"s3://{bucket}/blobs"
        if args.blob_store == "s3"
        else str(tmp / f"{name}-blobs"),
        "STYLIZE_S3_ENDPOINT_URL": s3_endpoint,
        "STYLIZE_QUEUE_URL": REDIS,
        "STYLIZE_QUEUE_NAME": name,
        "STYLIZE_WORKERS": "1",
        "STYLIZE_ONNX_THREADS": "1",
    }
    procs = [Proc("serve", tmp / f"{name}-api", env)]
    procs += [Proc("worker", tmp / f"{name}-w{i}", env) for i in range(workers)]
    try:
        for p in procs:
            p.wait_ready()
        return measure(procs[0].url, args.jobs, args.latency_runs)
    finally:
        for p in procs:
            p.stop()
        with psycopg.connect(POSTGRES, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def _creds() -> dict:
    return {
        "aws_access_key_id": S3_ENV["AWS_ACCESS_KEY_ID"],
        "aws_secret_access_key": S3_ENV["AWS_SECRET_ACCESS_KEY"],
        "region_name": S3_ENV["AWS_DEFAULT_REGION"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=12)
    parser.add_argument("--latency-runs", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--blob-store", choices=["s3", "folder"], default="s3")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()

    port = free_port()
    moto = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, **S3_ENV},
    )
    s3_endpoint = f"http://127.0.0.1:{port}"
    try:
        for _ in range(100):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.1)
        rounds: dict[str, list[dict]] = {}
        for round_ in range(args.rounds):
            with tempfile.TemporaryDirectory() as tmp_name:
                tmp = Path(tmp_name)
                runs = {
                    "embedded_1": (embedded, tmp, 1, args),
                    "embedded_2": (embedded, tmp, 2, args),
                    "queued_1": (queued, tmp, 1, args, s3_endpoint),
                    "queued_2": (queued, tmp, 2, args, s3_endpoint),
                }
                for name, (run, *run_args) in runs.items():
                    rounds.setdefault(name, []).append(run(*run_args))
                    print(f"round {round_ + 1} {name}: {rounds[name][-1]}", flush=True)
        results = {
            name: {key: statistics.median(r[key] for r in runs_) for key in runs_[0]}
            for name, runs_ in rounds.items()
        }
    finally:
        moto.terminate()
        moto.wait()

    print(f"{'set-up':<28} {'jobs/s':>8} {'latency s':>10}")
    for name, r in results.items():
        print(f"{name:<28} {r['jobs_per_s']:>8.2f} {r['latency_s']:>10.3f}")
    ratios = {
        "queued: 2 workers / 1 worker (jobs/s)": results["queued_2"]["jobs_per_s"]
        / results["queued_1"]["jobs_per_s"],
        "embedded: 2 threads / 1 thread (jobs/s)": results["embedded_2"]["jobs_per_s"]
        / results["embedded_1"]["jobs_per_s"],
        "queued / embedded, 1 worker (jobs/s)": results["queued_1"]["jobs_per_s"]
        / results["embedded_1"]["jobs_per_s"],
        "queued / embedded, 2 workers (jobs/s)": results["queued_2"]["jobs_per_s"]
        / results["embedded_2"]["jobs_per_s"],
        "queued / embedded, one job's latency": results["queued_1"]["latency_s"]
        / results["embedded_1"]["latency_s"],
    }
    overhead = results["queued_1"]["latency_s"] - results["embedded_1"]["latency_s"]
    for name, value in ratios.items():
        print(f"{name:<44} {value:6.2f}x")
    print(f"queue + object store overhead per job (latency): {overhead * 1000:+.0f} ms")
    if args.json:
        args.json.write_text(
            json.dumps({"results": results, "rounds": rounds, "ratios": ratios}, indent=2)
        )


if __name__ == "__main__":
    main()
