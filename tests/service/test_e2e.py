"""The service as users run it: `stylize serve` as a real process on a free loopback port.

End to end with the real models and the sample video; stored data surviving a restart;
kill -9 in the middle of uploads losing nothing acknowledged; no torch at serve time.
"""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import httpx
import pytest

from motion import bvh
from motion.paths import samples_dir
from service.storage.local import LocalStore

pytestmark = [pytest.mark.video, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SAMPLES = samples_dir()
XIA = SAMPLES / "bvh" / "xia_neutral_16_000.bvh"
VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"


def stylize_command() -> list[str]:
    script = Path(sys.executable).with_name("stylize")
    return [str(script)] if script.exists() else [sys.executable, "-m", "service.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path, log: Path):
        self.data_dir, self.log_path = data_dir, log
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(log, "ab")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [
                *stylize_command(),
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--data-dir",
                str(data_dir),
            ],
            cwd=REPO,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        self.started = time.perf_counter()

    def wait_ready(self, timeout: float = 60.0) -> float:
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"stylize serve exited: {self.log_path.read_text()[-3000:]}")
            try:
                if httpx.get(self.url + "/readyz", timeout=1).status_code == 200:
                    return time.perf_counter() - self.started
            except httpx.TransportError:
                pass
            time.sleep(0.05)
        pytest.fail(f"not ready after {timeout} s: {self.log_path.read_text()[-3000:]}")

    def stop(self, sig=signal.SIGTERM) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


@pytest.fixture
def start(tmp_path):
    servers = []

    def _start(data_dir: Path | None = None) -> Server:
        server = Server(data_dir or tmp_path / "data", tmp_path / "serve.log")
        servers.append(server)
        server.wait_ready()
        return server

    yield _start
    for server in servers:
        server.stop()


def test_transfer_of_the_sample_video_over_http(start):
    server = start()
    with httpx.Client(base_url=server.url, timeout=120) as http:
        assert http.get("/healthz").json() == {"status": "ok"}
        r = http.post(
            "/transfer",
            files={
                "bvh": ("walk.bvh", XIA.read_bytes()),
                "video": ("clip.mp4", VIDEO.read_bytes()),
            },
        )
        assert r.status_code == 200, r.text
        out = bvh.loads(r.content)
        content = bvh.load(XIA)
        assert out.skeleton.names == content.skeleton.names
        assert out.frame_time == pytest.approx(content.frame_time, abs=1e-6)
        assert out.num_frames > 0
        assert "pose2d;dur=" in r.headers["server-timing"]
        code = http.get("/style-code", params={"id": r.headers["x-style-code-id"]})
        assert code.status_code == 200 and len(code.json()["code"]) == 144
        style = http.get("/styles").json()["styles"][0]["name"]
        bad = http.post(
            "/transfer", files={"bvh": ("walk.bvh", VIDEO.read_bytes())}, data={"style": style}
        )
        assert bad.status_code == 415
        assert bad.headers["content-type"].startswith("application/problem+json")


def variant(base: bytes, i: int) -> bytes:
    """The sample BVH with one value changed: distinct content, still a valid file."""
    head, sep, rest = base.partition(b"Frame Time:")
    time_line, nl, rows = rest.partition(b"\n")
    first, nl2, others = rows.partition(b"\n")
    values = first.split()
    values[0] = str(float(values[0]) + i * 0.001).encode()
    return head + sep + time_line + nl + b" ".join(values) + nl2 + others


def test_kill_9_during_uploads_loses_nothing_stored(start):
    """Also the restart test of a real process: what was stored before, a motion and a style
    code, is served again by the next process on the same data directory."""
    server = start()
    base = XIA.read_bytes()
    with httpx.Client(base_url=server.url, timeout=60) as http:
        angry = (SAMPLES / "bvh" / "xia_angry_13_000.bvh").read_bytes()
        code = http.post("/style-code", files={"style_bvh": ("a.bvh", angry)}).json()
    acknowledged: dict[str, bytes] = {}
    lock = threading.Lock()
    stop = threading.Event()

    def uploader(worker: int) -> None:
        i = worker
        with httpx.Client(base_url=server.url, timeout=30) as http:
            while not stop.is_set():
                data = variant(base, i)
                i += 4
                try:
                    r = http.post("/motions", files={"bvh": ("w.bvh", data)})
                except httpx.TransportError:
                    return  # the server is gone
                if r.status_code == 201:
                    with lock:
                        acknowledged[r.json()["id"]] = data

    threads = [threading.Thread(target=uploader, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    deadline = time.time() + 60
    while len(acknowledged) < 12 and time.time() < deadline:
        time.sleep(0.02)
    server.proc.send_signal(signal.SIGKILL)  # mid-stream: uploads are in flight
    server.proc.wait()
    stop.set()
    for t in threads:
        t.join()
    assert len(acknowledged) >= 12

    again = start(server.data_dir)
    with httpx.Client(base_url=again.url, timeout=30) as http:
        for motion_id, data in acknowledged.items():
            r = http.get(f"/motions/{motion_id}")
            assert r.status_code == 200 and r.content == data
        listed = http.get("/motions", params={"limit": 1000}).json()
        assert set(acknowledged) <= {m["id"] for m in listed["motions"]}
        assert http.get("/style-code", params={"id": code["id"]}).json()["code"] == code["code"]
    again.stop()
    store = LocalStore(server.data_dir)
    try:
        assert store.verify() == []
        assert list((server.data_dir / "tmp").iterdir()) == []
    finally:
        store.close()


NO_TORCH = textwrap.dedent("""
    import sys, tempfile
    from fastapi.testclient import TestClient
    from motion.paths import samples_dir
    from service import cli
    from service.app import create_app
    from service.settings import Settings

    cli.build_parser()  # what `stylize serve` imports before serving

    xia = (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
    app = create_app(Settings(data_dir=tempfile.mkdtemp(), load_in_background=False))
    with TestClient(app) as c:
        style = c.get("/styles").json()["styles"][0]["name"]
        assert c.post("/transfer", files={"bvh": ("w.bvh", xia)},
                      data={"style": style}).status_code == 200
        assert c.post("/style-code", files={"style_bvh": ("w.bvh", xia)}).status_code == 201
    loaded = sorted(m for m in sys.modules if m == "torch" or m.startswith("torch."))
    print("TORCH:", loaded)
    sys.exit(1 if loaded else 0)
""")


def test_the_service_never_imports_torch():
    result = subprocess.run(
        [sys.executable, "-c", NO_TORCH],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ},
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    assert "TORCH: []" in result.stdout
