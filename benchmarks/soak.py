"""Soak test: a real server under mixed traffic, 10 % hostile, killed with SIGKILL now and then.

    python benchmarks/soak.py --minutes 30 [--clients 4] [--kill-every 90]

Starts `stylize serve` on a fresh data dir with two API keys (two tenants), runs clients
that upload motions, transfer them (library styles, stored codes, jobs), read and delete
them, and send hostile inputs (absurd BVH headers, garbage zips and videos, wrong keys,
path tricks, a partial request head). Every kill-every seconds the server is killed with
SIGKILL and started again on the same data dir. At the end, every record the server
acknowledged (201) and nobody deleted must still be there, byte for byte, and visible to
its own tenant only; every job acknowledged (202) must have finished or be finishing.

Reports requests served, answers by class, restarts survived, records verified. Not part
of the test suite (it runs for minutes).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motion.paths import samples_dir  # noqa: E402

SAMPLES = samples_dir()
BVHS = [p.read_bytes() for p in sorted((SAMPLES / "bvh").glob("*.bvh"))]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path, port: int, env: dict):
        self.data_dir, self.port, self.env = data_dir, port, env
        self.proc: subprocess.Popen | None = None
        self.log = open(data_dir.parent / "server.log", "ab")  # noqa: SIM115

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "service.cli",
                "serve",
                "--port",
                str(self.port),
                "--data-dir",
                str(self.data_dir),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            env=self.env,
            stdout=self.log,
            stderr=self.log,
        )
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                if httpx.get(f"http://127.0.0.1:{self.port}/readyz", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError("the server did not become ready")

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(60)


class Ledger:
    """What the server acknowledged, per tenant: id -> (kind, bytes or None)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.records: dict[str, dict[str, tuple[str, bytes | None]]] = collections.defaultdict(dict)
        self.jobs: dict[str, list[str]] = collections.defaultdict(list)
        self.answers: collections.Counter = collections.Counter()
        self.served = 0

    def count(self, label: str) -> None:
        with self.lock:
            self.answers[label] += 1
            self.served += 1


def hostile_request(client: httpx.Client, rng: random.Random, keys: list[str]) -> str:
    """One hostile input; returns its label. A 5xx or an accepted hostile input is wrong."""
    bvh = rng.choice(BVHS)
    kind = rng.choice(
        [
            "frame_time",
            "offset",
            "garbage_zip",
            "garbage_video",
            "no_key",
            "bad_key",
            "path_id",
            "truncated",
            "nan",
            "partial_head",
        ]
    )
    headers = {"X-API-Key": rng.choice(keys)}
    if kind == "frame_time":
        data = re.sub(rb"Frame Time:\s*\S+", b"Frame Time: 33.3", bvh, count=1)
        r = client.post(
            "/transfer", files={"bvh": ("a.bvh", data)}, data={"style": "proud"}, headers=headers
        )
    elif kind == "offset":
        data = bvh.replace(b"OFFSET", b"OFFSET 1e300 0 0 #", 2).replace(b"#", b"", 2)
        r = client.post("/motions", files={"bvh": ("a.bvh", data)}, headers=headers)
    elif kind == "garbage_zip":
        data = b"PK\x03\x04" + os.urandom(4000)
        r = client.post("/style-code", files={"keypoints": ("k.zip", data)}, headers=headers)
    elif kind == "garbage_video":
        data = b"\x00\x00\x00\x18ftypmp42" + os.urandom(20000)
        r = client.post("/style-code", files={"video": ("v.mp4", data)}, headers=headers)
    elif kind == "no_key":
        r = client.post("/motions", files={"bvh": ("a.bvh", bvh)})
    elif kind == "bad_key":
        r = client.get("/motions", headers={"X-API-Key": "sk_k0000_" + "x" * 40})
    elif kind == "path_id":
        r = client.get("/motions/..%2f..%2fstore.sqlite3", headers=headers)
    elif kind == "truncated":
        r = client.post("/motions", files={"bvh": ("a.bvh", bvh[: len(bvh) // 3])}, headers=headers)
    elif kind == "nan":
        data = bvh.replace(b"OFFSET 0", b"OFFSET nan", 1)
        r = client.post("/motions", files={"bvh": ("a.bvh", data)}, headers=headers)
    else:  # a request head that never completes: the server must close it
        with socket.create_connection(("127.0.0.1", client.base_url.port), timeout=30) as s:
            s.sendall(b"POST /transfer HTTP/1.1\r\nHost: x\r\n")
            try:
                closed = s.recv(1) == b""
            except (TimeoutError, ConnectionResetError):
                closed = False
        return "hostile partial_head " + ("closed" if closed else "NOT closed")
    expected = 401 if kind in ("no_key", "bad_key") else None
    ok = 400 <= r.status_code < 500 and (expected is None or r.status_code == expected)
    return f"hostile {kind} {'4xx' if ok else 'WRONG ' + str(r.status_code)}"


def normal_request(client, rng, ledger: Ledger, tenant: str, key: str) -> str:
    headers = {"X-API-Key": key}
    mine = ledger.records[tenant]
    action = rng.choices(
        ["upload", "transfer", "transfer_id", "code", "job", "read", "delete", "list", "poll"],
        [3, 2, 2, 1, 1, 3, 1, 1, 2],
    )[0]
    if action == "upload" or (action in ("transfer_id", "read", "delete") and not mine):
        data = rng.choice(BVHS)
        r = client.post(
            "/motions", files={"bvh": (f"m{rng.randrange(99)}.bvh", data)}, headers=headers
        )
        if r.status_code == 201:
            with ledger.lock:
                mine[r.json()["id"]] = ("motion", data)
        return f"upload {r.status_code}"
    if action == "transfer":
        r = client.post(
            "/transfer",
            files={"bvh": ("a.bvh", rng.choice(BVHS))},
            data={"style": "proud", "strength": "0.7"},
            headers=headers,
        )
        return f"transfer {r.status_code}"
    if action == "transfer_id":
        motion_id = rng.choice([i for i, (k, _) in list(mine.items()) if k == "motion"] or ["x"])
        r = client.post("/transfer", data={"motion_id": motion_id, "style": "sad"}, headers=headers)
        return f"transfer_id {r.status_code}"
    if action == "code":
        r = client.post(
            "/style-code", files={"style_bvh": ("s.bvh", rng.choice(BVHS))}, headers=headers
        )
        if r.status_code == 201:
            with ledger.lock:
                mine[r.json()["id"]] = ("style_code", None)
        return f"code {r.status_code}"
    if action == "job":
        r = client.post(
            "/jobs/transfer",
            files={"bvh": ("a.bvh", rng.choice(BVHS))},
            data={"style": "proud"},
            headers=headers,
        )
        if r.status_code == 202:
            with ledger.lock:
                ledger.jobs[tenant].append(r.json()["id"])
        return f"job {r.status_code}"
    if action == "poll" and ledger.jobs[tenant]:
        r = client.get(f"/jobs/{rng.choice(ledger.jobs[tenant])}", headers=headers)
        return f"poll {r.status_code}"
    if action == "read":
        record_id, (kind, data) = rng.choice(list(mine.items()))
        if kind == "motion":
            r = client.get(f"/motions/{record_id}", headers=headers)
            intact = r.status_code == 200 and r.content == data
        else:
            r = client.get("/style-code", params={"id": record_id}, headers=headers)
            intact = r.status_code == 200
        return f"read {'intact' if intact else 'LOST ' + str(r.status_code)}"
    if action == "delete":
        record_id, (kind, _) = rng.choice(list(mine.items()))
        if kind != "motion":
            return "delete skipped"
        with ledger.lock:
            del mine[record_id]
        r = client.delete(f"/motions/{record_id}", headers=headers)
        return f"delete {r.status_code}"
    r = client.get("/motions", headers=headers)
    return f"list {r.status_code}"


def classify(label: str) -> str:
    return label.split(" ")[0] + " " + label.split(" ")[-1]


def client_loop(port, rng, ledger, tenants, stop: threading.Event, restarting: threading.Event):
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120)
    keys = [key for _, key in tenants]
    while not stop.is_set():
        if restarting.is_set():
            time.sleep(0.1)
            continue
        tenant, key = rng.choice(tenants)
        try:
            if rng.random() < 0.10:
                label = hostile_request(client, rng, keys)
            else:
                label = normal_request(client, rng, ledger, tenant, key)
        except (httpx.HTTPError, OSError) as exc:  # the server was killed under this request
            label = f"connection {type(exc).__name__}"
        ledger.count(classify(label) if not label.startswith("hostile") else label)


def verify(port: int, ledger: Ledger, tenants) -> dict:
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120)
    report = collections.Counter()
    other = {tenants[0][0]: tenants[1][1], tenants[1][0]: tenants[0][1]}
    for tenant, key in tenants:
        for record_id, (kind, data) in ledger.records[tenant].items():
            if kind == "motion":
                r = client.get(f"/motions/{record_id}", headers={"X-API-Key": key})
                report["motion intact" if r.content == data else "motion LOST"] += 1
                leak = client.get(f"/motions/{record_id}", headers={"X-API-Key": other[tenant]})
                report["motion private" if leak.status_code == 404 else "motion LEAKED"] += 1
            else:
                r = client.get("/style-code", params={"id": record_id}, headers={"X-API-Key": key})
                report["code intact" if r.status_code == 200 else "code LOST"] += 1
        for job_id in ledger.jobs[tenant]:
            deadline = time.time() + 300
            while True:
                state = client.get(f"/jobs/{job_id}", headers={"X-API-Key": key})
                doc = state.json()
                if state.status_code != 200 or doc["state"] in ("done", "failed"):
                    break
                if time.time() > deadline:
                    break
                time.sleep(1)
            report[f"job {doc.get('state', state.status_code)}"] += 1
    return dict(report)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=30)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--kill-every", type=float, default=90, help="seconds between SIGKILLs")
    parser.add_argument("--seed", type=int, default=14)
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix="stylize-soak-"))
    data_dir = work / "data"
    env = {
        **os.environ,
        "STYLIZE_WORKERS": "2",
        "STYLIZE_QUEUE_LENGTH": "8",
        "STYLIZE_ONNX_THREADS": "1",
        "STYLIZE_HEADER_TIMEOUT_SECONDS": "5",
    }
    tenants = []
    for name in ("alice", "bob"):
        out = subprocess.run(
            [sys.executable, "-m", "service.cli", "keys", "--data-dir", str(data_dir), "add", name],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        tenants.append((out.split()[1].rstrip(";"), out.strip().splitlines()[-1]))

    port = free_port()
    server = Server(data_dir, port, env)
    server.start()
    ledger, stop, restarting = Ledger(), threading.Event(), threading.Event()
    rng = random.Random(args.seed)
    threads = [
        threading.Thread(
            target=client_loop,
            args=(port, random.Random(rng.random()), ledger, tenants, stop, restarting),
            daemon=True,
        )
        for _ in range(args.clients)
    ]
    for t in threads:
        t.start()
    end = time.time() + args.minutes * 60
    restarts = 0
    next_kill = time.time() + args.kill_every
    try:
        while time.time() < end:
            time.sleep(1)
            if time.time() >= next_kill:
                server.kill()  # with requests in flight: uploads, transfers, jobs
                restarting.set()
                server.start()
                restarting.clear()
                restarts += 1
                next_kill = time.time() + args.kill_every
                print(
                    f"[{time.strftime('%H:%M:%S')}] restart {restarts}; served {ledger.served}",
                    flush=True,
                )
    finally:
        stop.set()
        for t in threads:
            t.join(180)
    verified = verify(port, ledger, tenants)
    server.stop()
    leftovers = [p.name for p in (data_dir / "tmp").iterdir()]
    bad = {k: v for k, v in ledger.answers.items() if re.search(r"WRONG|LOST|NOT| 5\d\d$", k)}
    report = {
        "minutes": args.minutes,
        "requests_served": ledger.served,
        "restarts_survived": restarts,
        "answers": dict(sorted(ledger.answers.items())),
        "errors_by_class": bad,
        "verified_at_end": verified,
        "tmp_leftovers_after_clean_stop": leftovers,
        "log": str(work / "server.log"),
    }
    print(json.dumps(report, indent=2))
    problems = bad or any(re.search("LOST|LEAKED", k) for k in verified)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
