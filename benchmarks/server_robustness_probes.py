"""Robustness probes of the service against a real server on loopback (2 workers, queue 8,
100 MiB): malformed BVH values, a long video, /healthz while large uploads run, half-sent
request heads, the API key, job results' lifetime, the data folder's file modes, per-key
isolation.

    python benchmarks/server_robustness_probes.py [--only 1,2,3,3h,4,5,6,8] [--rounds 3] \
        [--heads 19990]

Prints one JSON line per probe with what it measured. Probe 3 polls /healthz from another
process while curl processes upload (latencies, and the CPU the server's event-loop thread
used and waited for: on a shared machine the waits are often most of the latency); 3h
opens --heads connections that each send half a request head (the client raises its own
open-files limit to the hard limit) and reports the server's file descriptors, what it
closed, and /healthz on a kept-alive and on a new connection meanwhile.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import io
import json
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motion.paths import samples_dir  # noqa: E402

SAMPLES = samples_dir()
XIA = (SAMPLES / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path, **env):
        self.data_dir, self.port = data_dir, free_port()
        self.env = {**os.environ, "STYLIZE_ONNX_THREADS": "1", **env}
        self.url = f"http://127.0.0.1:{self.port}"

    def start(self) -> Server:
        log = open(self.data_dir.parent / f"server-{self.port}.log", "ab")  # noqa: SIM115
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
            stdout=log,
            stderr=log,
        )
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                if httpx.get(self.url + "/readyz", timeout=2).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError("server not ready")

    def rss_peak_mb(self) -> float:
        text = Path(f"/proc/{self.proc.pid}/status").read_text()
        return int(re.search(r"VmHWM:\s+(\d+)", text).group(1)) / 1024

    def loop_thread(self) -> tuple[float, float]:
        """Seconds the main thread (uvicorn's event loop) has run on a CPU and waited for one."""
        path = f"/proc/{self.proc.pid}/task/{self.proc.pid}/schedstat"
        ran, waited = Path(path).read_text().split()[:2]
        return int(ran) / 1e9, int(waited) / 1e9

    def cpu_seconds(self) -> float:
        """User and system CPU of the whole server process (all its threads)."""
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def fds(self) -> int:
        return len(os.listdir(f"/proc/{self.proc.pid}/fd"))

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(60)


def report(probe: str, **facts) -> None:
    print(json.dumps({"probe": probe, **facts}), flush=True)


def with_frame_time(value: str) -> bytes:
    return re.sub(rb"Frame Time:\s*\S+", b"Frame Time: " + value.encode(), XIA, count=1)


def probe1(work: Path) -> None:
    server = Server(work / "p1").start()
    try:
        first, second, rest = XIA.split(b"OFFSET", 2)
        offset = first + b"OFFSET" + second + b"OFFSET 1e300 0 0\n" + rest.split(b"\n", 1)[1]
        cases = {
            "Frame Time: 33.3": with_frame_time("33.3"),
            "Frame Time: 10": with_frame_time("10"),
            "Frame Time: 1e300": with_frame_time("1e300"),
            "OFFSET 1e300": offset,
        }
        for name, data in cases.items():
            start = time.perf_counter()
            r = httpx.post(
                server.url + "/transfer",
                files={"bvh": ("a.bvh", data)},
                data={"style": "proud"},
                timeout=300,
            )
            report(
                "1",
                case=name,
                status=r.status_code,
                seconds=round(time.perf_counter() - start, 3),
                rss_peak_mb=round(server.rss_peak_mb()),
                detail=r.json().get("detail"),
            )
    finally:
        server.stop()


def long_video(work: Path, seconds: float = 58) -> Path:
    import cv2

    path = work / "long.mp4"
    capture = cv2.VideoCapture(str(VIDEO))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.resize(frame, (360, 360)))
    fps = 23.976
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (360, 360))
    for k in range(int(seconds * fps)):
        writer.write(frames[k % len(frames)])
    writer.release()
    return path


def probe2(work: Path) -> None:
    video = long_video(work).read_bytes()
    server = Server(work / "p2").start()
    try:

        def dropped() -> None:
            try:
                httpx.post(
                    server.url + "/transfer",
                    files={"bvh": ("a.bvh", XIA), "video": ("v.mp4", video)},
                    timeout=2,
                )
            except httpx.TimeoutException:
                pass

        start = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(10) as pool:
            list(pool.map(lambda _: dropped(), range(10)))
        retry_after = None
        r = httpx.post(
            server.url + "/transfer",
            files={"bvh": ("a.bvh", XIA), "video": ("v.mp4", video)},
            timeout=1000,
        )
        if r.status_code == 503:
            retry_after = r.headers.get("retry-after")
        # Until the workers are idle again.
        while True:
            text = httpx.get(server.url + "/metrics", timeout=10).text
            depth = float(re.search(r"^stylize_worker_tasks (\S+)", text, re.M).group(1))
            if depth == 0:
                break
            time.sleep(0.2)
        cancelled = re.search(r"^stylize_cancelled_total (\S+)", text, re.M).group(1)
        report(
            "2",
            workers_busy_after_drops_s=round(time.perf_counter() - start, 1),
            next_request_status=r.status_code,
            retry_after=retry_after,
            cancelled=float(cancelled),
        )
    finally:
        server.stop()


# GET /healthz every 20 ms until stdin closes; prints (start, latency) pairs (s) as JSON.
POLLER = """
import http.client, json, sys, threading, time
done = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
conn = http.client.HTTPConnection("127.0.0.1", int(sys.argv[1]), timeout=30)
out = []
while not done.is_set():
    t = time.perf_counter()
    conn.request("GET", "/healthz")
    conn.getresponse().read()
    out.append((t, time.perf_counter() - t))
    time.sleep(0.02)
print(json.dumps(out))
"""


def probe3(work: Path) -> None:
    server = Server(work / "p3").start()
    try:
        big = b"\x00\x00\x00\x18ftypmp42" + os.urandom(90 * 1024 * 1024)
        big_path = work / "big.mp4"
        big_path.write_bytes(big)

        def curl(field: str, path: Path) -> int:
            # Its own process: the client's CPU is not counted against the server's loop.
            command = ["curl", "-s", "-o", "/dev/null", "-w", "%{http_code}", "-F"]
            command += [f"{field}=@{path}", server.url + "/style-code"]
            return int(subprocess.run(command, capture_output=True, text=True).stdout)

        def measure(label, fn, count, rounds=1):
            poller = subprocess.Popen(
                [sys.executable, "-c", POLLER, str(server.port)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
            time.sleep(1.0)
            loop_before, cpu_before = server.loop_thread(), server.cpu_seconds()
            start = time.perf_counter()
            statuses = []
            for _ in range(rounds):
                with concurrent.futures.ThreadPoolExecutor(count) as pool:
                    statuses += pool.map(lambda _: fn(), range(count))
            took = time.perf_counter() - start
            loop_after, cpu_after = server.loop_thread(), server.cpu_seconds()
            out, _ = poller.communicate(b"")
            samples = json.loads(out)
            latencies = [latency for _, latency in samples]
            q = statistics.quantiles(latencies, n=100, method="inclusive")
            slowest = sorted(samples, key=lambda s: -s[1])[:3]
            report(
                "3",
                case=label + (f" x {rounds} rounds" if rounds > 1 else ""),
                uploads_s=round(took, 1),
                statuses=sorted(set(statuses)),
                healthz_n=len(latencies),
                p50_ms=round(q[49] * 1000, 1),
                p99_ms=round(q[98] * 1000, 1),
                max_ms=round(max(latencies) * 1000, 1),
                # when the slowest answers came (s after the uploads started)
                slowest_at_s=[round(t - start, 2) for t, _ in slowest],
                # CPU of the server's event-loop thread and of the whole process during the
                # uploads, and how long the loop thread waited for a CPU (a shared machine)
                loop_thread_cpu_s=round(loop_after[0] - loop_before[0], 2),
                process_cpu_s=round(cpu_after - cpu_before, 2),
                loop_thread_cpu_wait_s=round(loop_after[1] - loop_before[1], 2),
            )

        measure("one 90 MB upload", lambda: curl("video", big_path), 1)
        measure("eight 90 MB uploads", lambda: curl("video", big_path), 8, ARGS.rounds)
        if ARGS.uploads_only:
            return
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as z:
            for k in range(300_000):
                z.writestr(f"f{k:06d}_keypoints.json", b"{}")
        zip_path = work / "k.zip"
        zip_path.write_bytes(buffer.getvalue())
        measure("300k-entry keypoints zip", lambda: curl("keypoints", zip_path), 1)
    finally:
        server.stop()


def probe3_heads(work: Path, heads: int) -> None:
    """Partial request heads: the server keeps at most STYLIZE_MAX_CONNECTIONS, closes the
    rest at once and the kept ones after the header timeout; /healthz answers throughout
    on a connection opened before (a new one may meet the cap while it is full)."""
    import resource

    server = Server(work / "p3h").start()
    try:
        server_limit = re.search(
            r"Max open files\s+(\d+)", Path(f"/proc/{server.proc.pid}/limits").read_text()
        ).group(1)
        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))  # the client's side
        poller = subprocess.Popen(
            [sys.executable, "-c", POLLER, str(server.port)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        time.sleep(1.0)
        before = server.fds()
        socks = []
        failures: dict[str, int] = {}
        start = time.perf_counter()
        for _ in range(heads):
            try:
                s = socket.create_connection(("127.0.0.1", server.port), timeout=5)
                s.sendall(b"POST /transfer HTTP/1.1\r\nHost: x\r\n")
                socks.append(s)
            except OSError as exc:
                name = type(exc).__name__ + (f" {exc.errno}" if exc.errno else "")
                failures[name] = failures.get(name, 0) + 1
        opened_s = time.perf_counter() - start
        during = server.fds()
        # A new connection while they are open.
        try:
            fresh = httpx.get(server.url + "/healthz", timeout=5).status_code
        except httpx.HTTPError as exc:
            fresh = type(exc).__name__
        time.sleep(12)  # the header timeout is 10 s
        after = server.fds()
        closed = 0
        for s in socks:
            s.settimeout(0.01)
            try:
                closed += s.recv(1) == b""
            except (TimeoutError, BlockingIOError):
                pass
            except ConnectionResetError:
                closed += 1
            s.close()
        out, _ = poller.communicate(b"")
        samples = json.loads(out)
        latencies = [latency for _, latency in samples]
        slowest = sorted(samples, key=lambda s: -s[1])[:3]
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
        report(
            "3",
            case=f"{heads} partial request heads",
            server_open_files_limit=int(server_limit),
            client_open_files_limit=hard,
            opened=len(socks),
            open_seconds=round(opened_s, 1),
            connect_failures=failures,
            server_fds_before=before,
            server_fds_during=during,
            server_fds_12s_after_the_last=after,
            closed_by_server=closed,
            healthz_new_connection_during=fresh,
            healthz_kept_alive_n=len(latencies),
            healthz_kept_alive_p50_ms=round(statistics.median(latencies) * 1000, 1),
            healthz_kept_alive_p99_ms=round(
                statistics.quantiles(latencies, n=100, method="inclusive")[98] * 1000, 1
            ),
            healthz_kept_alive_max_ms=round(max(latencies) * 1000, 1),
            slowest_at_s=[round(t - start, 2) for t, _ in slowest],  # after the first connect
            healthz_after=httpx.get(server.url + "/healthz", timeout=5).status_code,
        )
    finally:
        server.stop()


def probe4(work: Path) -> None:
    server = Server(work / "p4", STYLIZE_API_KEY="s3cret").start()
    try:
        sent = 0

        def body():
            nonlocal sent
            chunk = b"\x00" * (1 << 20)
            yield b"--b\r\nContent-Disposition: form-data; name=video; filename=v.mp4\r\n\r\n"
            for _ in range(90):
                sent += len(chunk)
                yield chunk

        start = time.perf_counter()
        try:
            r = httpx.post(
                server.url + "/style-code",
                content=body(),
                timeout=60,
                headers={"content-type": "multipart/form-data; boundary=b"},
            )
            status = r.status_code
        except httpx.HTTPError as exc:
            status = type(exc).__name__
        spooled = sum(f.stat().st_size for f in (work / "p4" / "tmp").rglob("*") if f.is_file())
        report(
            "4",
            case="90 MB upload without a key",
            status=status,
            seconds=round(time.perf_counter() - start, 2),
            client_bytes_sent_mb=sent >> 20,
            spooled_bytes=spooled,
        )
        for path in ("/metrics", "/version", "/styles", "/healthz", "/readyz", "/docs", "/"):
            report("4", path=path, status=httpx.get(server.url + path).status_code)
    finally:
        server.stop()


def probe5(work: Path) -> None:
    data_dir = work / "p5"
    server = Server(data_dir, STYLIZE_JOB_RESULT_TTL_SECONDS="60", STYLIZE_WORKERS="1").start()
    jobs = [
        httpx.post(
            server.url + "/jobs/transfer", files={"bvh": ("a.bvh", XIA)}, data={"style": "proud"}
        ).json()["id"]
        for _ in range(6)
    ]
    server.kill()  # with jobs queued and running
    server = Server(data_dir, STYLIZE_JOB_RESULT_TTL_SECONDS="60", STYLIZE_WORKERS="1").start()
    try:
        deadline = time.time() + 300
        states = {}
        while time.time() < deadline:
            states = {j: httpx.get(f"{server.url}/jobs/{j}").json().get("state") for j in jobs}
            if all(s == "done" for s in states.values()):
                break
            time.sleep(0.5)
        report("5", after_kill_9=sorted(states.values()))
        time.sleep(61)
        r = httpx.get(f"{server.url}/jobs/{jobs[0]}")
        # the purge runs every minute; the state is computed from the expiry anyway
        report(
            "5",
            expired_status=r.status_code,
            expired_detail=r.json()["detail"],
            unknown_status=httpx.get(f"{server.url}/jobs/jnosuchjob").status_code,
            unknown_detail=httpx.get(f"{server.url}/jobs/jnosuchjob").json()["detail"],
        )
    finally:
        server.stop()


def probe6_7(work: Path) -> None:
    import stat

    data_dir = work / "p6"
    server = Server(data_dir).start()
    video = VIDEO.read_bytes()

    def slow_upload():
        try:
            httpx.post(
                server.url + "/transfer",
                files={"bvh": ("a.bvh", XIA), "video": ("v.mp4", video)},
                timeout=60,
            )
        except httpx.HTTPError:
            pass

    for _ in range(3):  # requests in flight (their uploads copied) when killed
        threading.Thread(target=slow_upload, daemon=True).start()
    httpx.post(server.url + "/jobs/transfer", files={"bvh": ("a.bvh", XIA)}, data={"style": "x"})
    time.sleep(1.5)
    leftovers_before = [p.name for p in (data_dir / "tmp").iterdir()]
    server.kill()
    # and a job folder of a job that will never run (as a crash after its row went)
    (data_dir / "jobs" / "jstale").mkdir(parents=True, exist_ok=True)
    server = Server(data_dir).start()
    try:
        report(
            "6",
            tmp_before_restart=leftovers_before,
            tmp_after=[p.name for p in (data_dir / "tmp").iterdir()],
            jobs_after=[p.name for p in (data_dir / "jobs").iterdir()],
        )
        a = httpx.post(server.url + "/motions", files={"bvh": ("alice.bvh", XIA)}).json()
        b = httpx.post(server.url + "/motions", files={"bvh": ("bob.bvh", XIA)}).json()
        deleted = httpx.delete(f"{server.url}/motions/{b['id']}").status_code
        still = httpx.get(f"{server.url}/motions/{a['id']}")
        modes = {}
        for path in [data_dir, *data_dir.rglob("*")]:
            modes[oct(stat.S_IMODE(path.stat().st_mode))] = (
                modes.get(oct(stat.S_IMODE(path.stat().st_mode)), 0) + 1
            )
        report(
            "7",
            same_bytes_ids_differ=a["id"] != b["id"],
            names=[a["name"], b["name"]],
            delete_second=deleted,
            first_still_intact=still.content == XIA,
            modes=modes,
        )
    finally:
        server.stop()


def probe8(work: Path) -> None:
    data_dir = work / "p8"
    keys = []
    for name in ("alice", "bob"):
        out = subprocess.run(
            [sys.executable, "-m", "service.cli", "keys", "--data-dir", str(data_dir), "add", name],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        keys.append(out.strip().splitlines()[-1])
    server = Server(data_dir).start()
    try:
        a, b = ({"X-API-Key": k} for k in keys)
        m = httpx.post(server.url + "/motions", files={"bvh": ("a.bvh", XIA)}, headers=a).json()
        report(
            "8",
            b_get=httpx.get(f"{server.url}/motions/{m['id']}", headers=b).status_code,
            b_delete=httpx.delete(f"{server.url}/motions/{m['id']}", headers=b).status_code,
            b_list_total=httpx.get(f"{server.url}/motions", headers=b).json()["total"],
            a_list_total=httpx.get(f"{server.url}/motions", headers=a).json()["total"],
            no_key=httpx.get(f"{server.url}/motions").status_code,
        )
    finally:
        server.stop()


PROBES = {
    "1": probe1,
    "2": probe2,
    "3": probe3,
    "3h": lambda work: probe3_heads(work, ARGS.heads),
    "4": probe4,
    "5": probe5,
    "6": probe6_7,
    "8": probe8,
}


ARGS = argparse.Namespace(heads=19_990, uploads_only=False, rounds=3)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", default=",".join(PROBES))
    parser.add_argument("--heads", type=int, default=19_990, help="partial request heads")
    parser.add_argument("--rounds", type=int, default=3, help="probe 3: rounds of 8 uploads")
    parser.add_argument(
        "--uploads-only", action="store_true", help="probe 3: only the upload cases"
    )
    global ARGS
    args = ARGS = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="stylize-probes-"))
    for key in args.only.split(","):
        PROBES[key](work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
