"""Bounded work, auth before the body, clients that hang up, tenants, jobs across restarts,
leftovers and file modes (issue 14). Real app, real models, real sample inputs."""

from __future__ import annotations

import asyncio
import json
import math
import os
import re
import socket
import stat
import threading
import time

import cv2
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motion.paths import samples_dir
from service.app import create_app
from service.jobs import Busy, Cancelled, JobManager, WorkerPool
from service.keys import KeyRing
from service.settings import Settings
from service.storage import open_store

SAMPLES = samples_dir()
XIA = (SAMPLES / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"
PROBLEM = "application/problem+json"


def make_settings(tmp_path, **overrides) -> Settings:
    return Settings(data_dir=tmp_path, load_in_background=False, **overrides)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(make_settings(tmp_path_factory.mktemp("data")))) as c:
        yield c


@pytest.fixture(scope="module")
def style(client):
    return client.get("/styles").json()["styles"][0]["name"]


def problem(response, status, field=None) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith(PROBLEM)
    doc = response.json()
    if field is not None:
        assert doc.get("field") == field, doc
    return doc


def with_frame_time(data: bytes, frame_time: str) -> bytes:
    return re.sub(rb"Frame Time:\s*\S+", b"Frame Time: " + frame_time.encode(), data, count=1)


def with_first_offset(data: bytes, values: str) -> bytes:
    """The second OFFSET (the first joint under the root) set to `values`."""
    parts = data.split(b"OFFSET", 2)
    rest = parts[2].split(b"\n", 1)[1]
    return parts[0] + b"OFFSET" + parts[1] + b"OFFSET " + values.encode() + b"\n" + rest


# ------------------------------------------------------------------ 1. bounded work


@pytest.mark.parametrize(
    "mutate, setting",
    [
        (lambda d: with_frame_time(d, "33.3"), "STYLIZE_MAX_BVH_FRAME_TIME"),
        (lambda d: with_frame_time(d, "10"), "STYLIZE_MAX_BVH_FRAME_TIME"),
        (lambda d: with_frame_time(d, "1e300"), "STYLIZE_MAX_BVH_FRAME_TIME"),
        (lambda d: with_frame_time(d, "1e-9"), "STYLIZE_MIN_BVH_FRAME_TIME"),
        (lambda d: with_first_offset(d, "1e300 0 0"), "STYLIZE_MAX_BVH_OFFSET"),
        (lambda d: with_first_offset(d, "0 -20000 0"), "STYLIZE_MAX_BVH_OFFSET"),
    ],
)
def test_absurd_bvh_is_refused_before_the_work(client, style, mutate, setting):
    data = mutate(XIA)
    start = time.perf_counter()
    r = client.post("/transfer", files={"bvh": ("w.bvh", data)}, data={"style": style})
    assert time.perf_counter() - start < 5
    doc = problem(r, 422, "bvh")
    assert setting in doc["detail"], doc
    # The same limits hold for a style example and a stored motion.
    r = client.post("/style-code", files={"style_bvh": ("s.bvh", data)})
    assert setting in problem(r, 422, "style_bvh")["detail"]
    assert (
        setting in problem(client.post("/motions", files={"bvh": ("w.bvh", data)}), 422)["detail"]
    )


def test_huge_position_values_are_refused(client, style):
    lines = XIA.split(b"\n")
    first = lines.index(next(line for line in lines if line.startswith(b"Frame Time"))) + 1
    values = lines[first].split()
    values[0] = b"1e300"
    lines[first] = b" ".join(values)
    r = client.post("/transfer", files={"bvh": ("w.bvh", b"\n".join(lines))}, data={"style": style})
    assert "STYLIZE_MAX_BVH_POSITION" in problem(r, 422, "bvh")["detail"]


def test_limits_are_settings(tmp_path, style):
    settings = make_settings(tmp_path, max_bvh_seconds=0.5)
    with TestClient(create_app(settings)) as c:
        r = c.post("/transfer", files={"bvh": ("w.bvh", XIA)}, data={"style": style})
        detail = problem(r, 422, "bvh")["detail"]
        assert "over the limit of 0.5 s (STYLIZE_MAX_BVH_SECONDS)" in detail


def test_video_pixel_limit(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, max_video_pixels=100_000))) as c:
        r = c.post("/pose2d", files={"video": ("v.mp4", VIDEO.read_bytes())})
        assert "pixels a frame, over the limit of 100000" in problem(r, 422, "video")["detail"]


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["", "-", "1e", "0x10", "nan", "1e309", "--1", "1,5"]),
)


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    frames=st.one_of(st.integers(-5, 10**7).map(str), NUMBERS),
    frame_time=NUMBERS,
    offset=st.tuples(NUMBERS, NUMBERS, NUMBERS).map(" ".join),
    joint=st.sampled_from([b"Hips", b"LeftUpLeg", b"Spine"]),
)
def test_mutated_bvh_headers_never_reach_a_5xx(client, style, frames, frame_time, offset, joint):
    data = re.sub(rb"Frames:\s*\S+", b"Frames: " + frames.encode(), XIA, count=1)
    data = with_frame_time(data, frame_time)
    data = with_first_offset(data, offset)
    data = data.replace(b"JOINT " + joint, b"JOINT " + joint + b"X", 1)
    r = client.post("/transfer", files={"bvh": ("w.bvh", data)}, data={"style": style})
    assert r.status_code in (200, 400, 404, 413, 415, 422), r.text


@pytest.fixture(scope="module")
def short_video(tmp_path_factory) -> bytes:
    """The first 12 frames of the sample video, re-encoded small: a real clip to mutate."""
    path = tmp_path_factory.mktemp("video") / "short.mp4"
    capture = cv2.VideoCapture(str(VIDEO))
    writer = None
    for _ in range(12):
        ok, frame = capture.read()
        assert ok
        frame = cv2.resize(frame, (160, 160))
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 24, (160, 160))
        writer.write(frame)
    writer.release()
    capture.release()
    return path.read_bytes()


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(edits=st.lists(st.tuples(st.integers(0, 2047), st.integers(0, 255)), min_size=1, max_size=8))
def test_mutated_video_headers_never_reach_a_5xx(client, style, short_video, edits):
    data = bytearray(short_video)
    for at, value in edits:
        data[at % len(data)] = value
    r = client.post(
        "/transfer",
        files={"bvh": ("w.bvh", XIA), "video": ("v.mp4", bytes(data))},
    )
    assert r.status_code in (200, 400, 413, 415, 422), r.text


# ------------------------------------------------------------------ 2. cancellation


async def call_asgi(app, method, path, headers=(), body=b"", receive_more=None):
    """Send one request straight to the ASGI app; returns (status, headers, body, calls to
    receive). receive_more() supplies the messages after the body (default: wait)."""
    calls = 0
    sent_body = False
    out = {"status": None, "body": b""}

    async def receive():
        nonlocal calls, sent_body
        calls += 1
        if not sent_body:
            sent_body = True
            return {"type": "http.request", "body": body, "more_body": False}
        if receive_more is not None:
            return await receive_more()
        await asyncio.sleep(3600)

    async def send(message):
        if message["type"] == "http.response.start":
            out["status"] = message["status"]
        elif message["type"] == "http.response.body":
            out["body"] += message.get("body", b"")

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": method,
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "headers": [(k.lower().encode(), v.encode()) for k, v in headers],
        "client": ("127.0.0.1", 1),
        "server": ("127.0.0.1", 80),
        "scheme": "http",
        "root_path": "",
        "state": {},
    }
    await app(scope, receive, send)
    return out["status"], out["body"], calls


def multipart(fields: dict[str, tuple[str, bytes] | str]) -> tuple[str, bytes]:
    boundary = "stylizeboundary"
    parts = []
    for name, value in fields.items():
        if isinstance(value, tuple):
            head = f'Content-Disposition: form-data; name="{name}"; filename="{value[0]}"'
            parts.append(f"--{boundary}\r\n{head}\r\n\r\n".encode() + value[1] + b"\r\n")
        else:
            head = f'Content-Disposition: form-data; name="{name}"'
            parts.append(f"--{boundary}\r\n{head}\r\n\r\n{value}\r\n".encode())
    body = b"".join(parts) + f"--{boundary}--\r\n".encode()
    return f"multipart/form-data; boundary={boundary}", body


def test_a_client_that_hangs_up_stops_its_work(client):
    """The client goes right after sending a 58 s-long job's worth of video: the work stops
    at its next checkpoint instead of tracking every frame."""
    app = client.app
    state = app.state.stylize
    content_type, body = multipart({"bvh": ("w.bvh", XIA), "video": ("v.mp4", VIDEO.read_bytes())})
    gone = threading.Event()  # set on a worker thread

    async def disconnect():
        while not gone.is_set():
            await asyncio.sleep(0.01)
        return {"type": "http.disconnect"}

    tracked, frames_seen = [], []
    original = state.engine.track

    def track(video, progress, checkpoint=None, each_frame=None):
        tracked.append(1)
        gone.set()  # the client hangs up once the tracking has started

        def count(frame):
            frames_seen.append(1)
            if each_frame is not None:
                each_frame(frame)

        return original(video, progress, checkpoint, count)

    state.engine.track = track
    before = state.metrics.cancelled._value.get()
    try:
        status, _, _ = client.portal.call(
            call_asgi,
            app,
            "POST",
            "/transfer",
            [("content-type", content_type)],
            body,
            disconnect,
        )
    finally:
        state.engine.track = original
    assert status == 499 and tracked
    assert state.metrics.cancelled._value.get() == before + 1
    # The tracking stopped at one of its first checkpoints (every CHECKPOINT_FRAMES frames),
    # far from the sample's last frame, however fast this machine tracks.
    capture = cv2.VideoCapture(str(VIDEO))
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    capture.release()
    assert len(frames_seen) < total / 2, (len(frames_seen), total)
    assert state.pool.depth == 0


def test_pose2d_checks_between_frame_batches(sample_tracks):
    from pose2d import track_video
    from pose2d.tracking import CHECKPOINT_FRAMES

    calls = []

    def checkpoint():
        calls.append(1)
        if len(calls) == 3:
            raise Cancelled("stop")

    with pytest.raises(Cancelled):
        track_video(VIDEO, checkpoint=checkpoint)
    assert len(calls) == 3 and len(sample_tracks) > 3 * CHECKPOINT_FRAMES


@pytest.mark.slow
def test_retry_after_follows_the_measured_drain_rate():
    pool = WorkerPool(1, 1)
    release = threading.Event()
    try:
        for _ in range(3):  # three tasks of 1 s: one slot frees per second
            pool.submit(time.sleep, 1.0).result()
        assert pool.drain_rate() == pytest.approx(1.0, rel=0.3)
        pool.submit(release.wait)
        pool.submit(release.wait)
        with pytest.raises(Busy) as busy:
            pool.submit(time.sleep, 0)
        assert busy.value.retry_after in (1, 2)
        time.sleep(4)  # nothing finishes: the measured rate falls, the wait grows
        assert pool.retry_after() >= 3
    finally:
        release.set()
        pool.shutdown()


@pytest.mark.slow
def test_a_full_queue_answers_503_with_retry_after_from_the_drain_rate(tmp_path):
    """One worker, a queue of one. Two transfers finish GAP seconds apart, so the pool has
    measured one completion per ~GAP s; two jobs whose tracking is held until the test lets
    go then fill the worker and the queue. The next request is answered 503 with
    Retry-After = the one task ahead over that rate, and, as nothing drains, a later one is
    told to wait longer."""
    gap = 6.0
    settings = make_settings(tmp_path, workers=1, queue_length=1)
    release = threading.Event()

    def held_track(*args, **kwargs):
        # Held rather than a long video: how long tracking takes depends on the machine.
        release.wait(120)
        raise Cancelled("released by the test")

    with TestClient(create_app(settings)) as c:
        state = c.app.state.stylize
        style = c.get("/styles").json()["styles"][0]["name"]
        pool = state.pool
        request = {"files": {"bvh": ("w.bvh", XIA)}, "data": {"style": style}}
        assert c.post("/transfer", **request).status_code == 200
        first_done = time.monotonic()
        time.sleep(gap)
        assert c.post("/transfer", **request).status_code == 200
        state.engine.track = held_track
        try:
            for _ in range(2):
                r = c.post(
                    "/jobs/transfer",
                    files={"bvh": ("w.bvh", XIA), "video": ("v.mp4", VIDEO.read_bytes())},
                )
                assert r.status_code == 202, r.text
            assert pool.depth == pool.capacity == 2

            busy = c.post("/transfer", **request)
            since_first = time.monotonic() - first_done
            doc = problem(busy, 503)
            retry_after = int(busy.headers["Retry-After"])
            # 1 completion over `since_first` s (the drain rate), 1 task ahead of this one.
            assert math.ceil(since_first) - 1 <= retry_after <= math.ceil(since_first) + 1
            assert retry_after >= gap  # not the fallback guess from the mean task time
            assert f"retry in {retry_after} s" in doc["detail"]

            time.sleep(3)
            later = c.post("/transfer", **request)
            problem(later, 503)
            assert pool.depth == 2  # still nothing drained
            assert int(later.headers["Retry-After"]) >= retry_after + 2
            # /metrics counts both refusals
            assert "stylize_rejected_busy_total 2.0" in c.get("/metrics").text
        finally:
            release.set()


# ------------------------------------------------------------------ 3. timeouts


def test_a_body_that_stops_arriving_gets_408(tmp_path):
    app = create_app(make_settings(tmp_path, body_timeout_seconds=0.5))
    content_type, body = multipart({"bvh": ("w.bvh", XIA)})

    with TestClient(app) as c:
        sent = False

        async def receive_partial():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body[:1000], "more_body": True}
            await asyncio.sleep(3600)

        async def run():
            out = {}

            async def send(message):
                if message["type"] == "http.response.start":
                    out["status"] = message["status"]

            scope = {
                "type": "http",
                "asgi": {"version": "3.0"},
                "http_version": "1.1",
                "method": "POST",
                "path": "/motions",
                "raw_path": b"/motions",
                "query_string": b"",
                "headers": [(b"content-type", content_type.encode())],
                "client": ("127.0.0.1", 1),
                "server": ("127.0.0.1", 80),
                "scheme": "http",
                "root_path": "",
                "state": {},
            }
            await app(scope, receive_partial, send)
            return out["status"]

        start = time.perf_counter()
        assert c.portal.call(run) == 408
        assert time.perf_counter() - start < 3


@pytest.fixture()
def live_server(tmp_path):
    """A real uvicorn on a free port with service/server.py's protocol (low limits)."""
    import uvicorn

    from service.server import protocol

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = create_app(make_settings(tmp_path))
    config = uvicorn.Config(
        app, host="127.0.0.1", port=port, log_level="warning", http=protocol(2.0, 20)
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.time() + 60
    while not server.started and time.time() < deadline:
        time.sleep(0.05)
    assert server.started
    yield port
    server.should_exit = True
    thread.join(30)


def closed_within(sock: socket.socket, seconds: float) -> bool:
    sock.settimeout(seconds)
    try:
        return sock.recv(1) == b""
    except TimeoutError:
        return False
    except ConnectionResetError:
        return True


def test_partial_request_heads_time_out_and_connections_are_capped(live_server):
    port = live_server
    slow = socket.create_connection(("127.0.0.1", port))
    slow.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # and never the blank line
    assert not closed_within(slow, 1.0)
    assert closed_within(slow, 3.0)  # by the header timeout of 2 s
    slow.close()
    # At the cap of 20, a new connection closes the oldest one still waiting for its head
    # and is served; a flood of half-sent heads does not lock out a whole request.
    held = [socket.create_connection(("127.0.0.1", port)) for _ in range(20)]
    time.sleep(0.2)
    extra = socket.create_connection(("127.0.0.1", port))
    try:
        assert closed_within(held[0], 0.5)  # at once, long before its header timeout
        extra.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        extra.settimeout(5)
        assert extra.recv(100).startswith(b"HTTP/1.1 200")
        assert not closed_within(held[1], 0.3)
    finally:
        for s in [*held, extra]:
            s.close()
    time.sleep(0.2)
    # When every open connection has sent its head (uploads under way), a new one is closed.
    busy = []
    for _ in range(20):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(b"POST /motions HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n")
        busy.append(s)
    time.sleep(0.3)
    extra = socket.create_connection(("127.0.0.1", port))
    try:
        assert closed_within(extra, 2.0)
    finally:
        for s in [*busy, extra]:
            s.close()
    time.sleep(0.2)
    ok = socket.create_connection(("127.0.0.1", port))
    ok.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    ok.settimeout(5)
    assert ok.recv(100).startswith(b"HTTP/1.1 200")
    ok.close()


# ------------------------------------------------------------------ 4. auth before the body


def test_auth_is_checked_before_the_body(tmp_path):
    with TestClient(create_app(make_settings(tmp_path, api_key="s3cret"))) as c:
        content_type, body = multipart({"bvh": ("w.bvh", XIA)})
        status, _, calls = c.portal.call(
            call_asgi, c.app, "POST", "/motions", [("content-type", content_type)], body
        )
        assert status == 401 and calls == 0  # the body was never read
        for path in ("/metrics", "/version", "/styles", "/jobs/jx", "/nosuchpath"):
            problem(c.get(path), 401)
        for path in ("/", "/healthz", "/readyz", "/docs", "/openapi.json"):
            assert c.get(path).status_code == 200, path
        assert c.get("/metrics", headers={"X-API-Key": "s3cret"}).status_code == 200


def test_metrics_can_be_opened_by_a_setting(tmp_path):
    settings = make_settings(tmp_path, api_key="s3cret", metrics_open=True)
    with TestClient(create_app(settings)) as c:
        assert c.get("/metrics").status_code == 200
        problem(c.get("/version"), 401)


# ------------------------------------------------------------------ 5. tenants


def test_each_key_sees_only_its_own(tmp_path, style):
    ring = KeyRing(tmp_path)
    id_a, key_a = ring.add("alice")
    _, key_b = ring.add("bob")
    stored = ring.hash_of(id_a)
    assert key_a not in stored and len(stored) == 64  # stored hashed
    ring.close()
    with TestClient(create_app(make_settings(tmp_path, api_key="single"))) as c:
        a, b = {"X-API-Key": key_a}, {"X-API-Key": key_b}
        single = {"X-API-Key": "single"}
        motion = c.post("/motions", files={"bvh": ("a.bvh", XIA)}, headers=a).json()
        same_bytes = c.post("/motions", files={"bvh": ("b.bvh", XIA)}, headers=b).json()
        assert same_bytes["id"] != motion["id"] and same_bytes["name"] == "b.bvh"
        problem(c.get(f"/motions/{motion['id']}", headers=b), 404)
        problem(c.delete(f"/motions/{motion['id']}", headers=b), 404)
        problem(c.get(f"/motions/{motion['id']}", headers=single), 404)
        assert [m["id"] for m in c.get("/motions", headers=b).json()["motions"]] == [
            same_bytes["id"]
        ]
        assert c.get("/motions", headers=single).json()["total"] == 0
        # Transfers and codes: B cannot use A's motion or code.
        r = c.post("/transfer", data={"motion_id": motion["id"], "style": style}, headers=b)
        problem(r, 404, "motion_id")
        code = c.post("/style-code", files={"style_bvh": ("s.bvh", XIA)}, headers=a).json()
        problem(c.get("/style-code", params={"id": code["id"]}, headers=b), 404)
        assert c.get("/style-codes", headers=b).json()["total"] == 0
        job = c.post("/jobs/transfer", data={"motion_id": motion["id"], "style": style}, headers=a)
        job_id = job.json()["id"]
        problem(c.get(f"/jobs/{job_id}", headers=b), 404)
        problem(c.get(f"/jobs/{job_id}/result", headers=b), 404)
        # B deleting its record leaves A's (the same bytes) whole.
        assert c.delete(f"/motions/{same_bytes['id']}", headers=b).status_code == 204
        assert c.get(f"/motions/{motion['id']}", headers=a).content == XIA
        # A revoked key stops working at once.
        ring = KeyRing(tmp_path)
        assert ring.revoke(id_a)
        ring.close()
        problem(c.get("/motions", headers=a), 401)
        assert c.get("/motions", headers=b).status_code == 200


def test_keys_command(tmp_path, capsys):
    from service.cli import main

    assert main(["keys", "--data-dir", str(tmp_path), "add", "carol"]) == 0
    out = capsys.readouterr().out
    key = out.strip().splitlines()[-1]
    key_id = out.split()[1].rstrip(";")
    assert key.startswith("sk_" + key_id + "_")
    assert main(["keys", "--data-dir", str(tmp_path), "list"]) == 0
    assert f"{key_id}\tactive" in capsys.readouterr().out
    assert key not in (tmp_path / "store.sqlite3").read_bytes().decode("latin-1")
    assert main(["keys", "--data-dir", str(tmp_path), "revoke", key_id]) == 0
    assert main(["keys", "--data-dir", str(tmp_path), "revoke", key_id]) == 2


def test_revoking_the_last_key_leaves_the_server_closed(tmp_path, caplog, capsys):
    from service.cli import main

    ring = KeyRing(tmp_path)
    key_id, key = ring.add("only")
    ring.close()
    settings = make_settings(tmp_path)  # no STYLIZE_API_KEY: the tenant key alone closes it
    with TestClient(create_app(settings)) as c:
        assert c.get("/motions", headers={"X-API-Key": key}).status_code == 200
        problem(c.get("/motions"), 401)
        assert main(["keys", "--data-dir", str(tmp_path), "revoke", key_id]) == 0
        assert "no active API key is left" in capsys.readouterr().out
        # No active key: still closed, to requests without a key and with the revoked one.
        problem(c.get("/motions"), 401)
        problem(c.get("/motions", headers={"X-API-Key": key}), 401)
        problem(c.post("/motions", files={"bvh": ("a.bvh", XIA)}), 401)
        assert c.get("/healthz").status_code == 200
    # A restart keeps it closed, and says why in its log.
    with caplog.at_level("WARNING", logger="service.app"), TestClient(create_app(settings)) as c:
        problem(c.get("/motions"), 401)
        problem(c.get("/motions", headers={"X-API-Key": key}), 401)
    assert any("no active API key is left" in r.getMessage() for r in caplog.records)
    # Opening it again is deliberate: an explicit command, which a running server ignores
    # until it restarts, and which refuses while a key is active.
    with TestClient(create_app(settings)) as c:
        assert main(["keys", "--data-dir", str(tmp_path), "reopen"]) == 2
        assert main(["keys", "--data-dir", str(tmp_path), "reopen", "--yes"]) == 0
        problem(c.get("/motions"), 401)
    with TestClient(create_app(settings)) as c:
        assert c.get("/motions").status_code == 200
    ring = KeyRing(tmp_path)
    ring.add("again")
    ring.close()
    assert main(["keys", "--data-dir", str(tmp_path), "reopen", "--yes"]) == 2
    assert "still active" in capsys.readouterr().out


def test_keys_emptied_under_a_running_server_do_not_open_it(tmp_path):
    ring = KeyRing(tmp_path)
    ring.add("only")
    with TestClient(create_app(make_settings(tmp_path))) as c:
        problem(c.get("/motions"), 401)
        with ring._conn().begin() as conn:  # the table emptied behind the server's back
            conn.exec_driver_sql("DELETE FROM keys")
        problem(c.get("/motions"), 401)
    ring.close()


@pytest.mark.parametrize("value", ["", "   "])
def test_an_empty_api_key_setting_is_refused_at_start(tmp_path, value):
    with pytest.raises(ValueError, match="STYLIZE_API_KEY is set but empty"):
        make_settings(tmp_path, api_key=value)
    with pytest.raises(ValueError, match="STYLIZE_API_KEY"):
        KeyRing(tmp_path, value)
    # `stylize serve` with it in the environment stops at once, naming the setting.
    import subprocess
    import sys

    env = {**os.environ, "STYLIZE_API_KEY": value, "STYLIZE_DATA_DIR": str(tmp_path)}
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    run = subprocess.run(
        [sys.executable, "-m", "service.cli", "serve", "--port", str(port)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert "stylize: error: STYLIZE_API_KEY is set but empty" in run.stderr
    assert "Traceback" not in run.stderr


# ------------------------------------------------------------------ 6. jobs across restarts


def test_jobs_survive_a_restart(tmp_path):
    store = open_store(tmp_path)
    pool = WorkerPool(1, 4)
    jobs = JobManager(pool, store, 3600, tmp_path)  # no runner yet: the job stays queued
    job = jobs.submit({"n": 1}, {"content.bvh": XIA}, owner="kA")
    deadline = time.time() + 10
    while jobs.get(job.id, "kA").state != "queued" or job.id in jobs._live:
        assert time.time() < deadline
        time.sleep(0.01)
    pool.shutdown()
    jobs.close()
    store.close()

    # "Restart": new objects on the same data dir; the job runs from its stored inputs.
    store, pool = open_store(tmp_path), WorkerPool(1, 4)
    jobs = JobManager(pool, store, 3600, tmp_path)
    seen = {}

    def runner(spec, folder, progress, checkpoint):
        seen["spec"], seen["content"] = spec, (folder / "content.bvh").read_bytes()
        return b"RESULT", {"headers": {}}

    jobs.runner = runner
    try:
        assert jobs.resume() == 1
        while jobs.get(job.id, "kA").state != "done":
            assert time.time() < deadline + 10
            time.sleep(0.01)
        assert seen == {"spec": {"n": 1}, "content": XIA}
        assert store.read(store.get("result", job.id, owner="kA")) == b"RESULT"
        assert jobs.get(job.id, "kB") is None
        # Its inputs are removed once it is done (just after the state is written).
        while (tmp_path / "jobs" / job.id).exists():
            assert time.time() < deadline + 10
            time.sleep(0.01)
    finally:
        pool.shutdown()
        jobs.close()
        store.close()


def test_expired_and_unknown_jobs_answer_differently(tmp_path, style):
    settings = make_settings(tmp_path, job_result_ttl_seconds=0.3)
    with TestClient(create_app(settings)) as c:
        job = c.post("/jobs/transfer", files={"bvh": ("w.bvh", XIA)}, data={"style": style})
        job_id = job.json()["id"]
        deadline = time.time() + 60
        while c.get(f"/jobs/{job_id}").json().get("state") not in ("done", None):
            assert time.time() < deadline
            time.sleep(0.05)
        time.sleep(0.4)
        c.app.state.stylize.jobs.purge()
        assert "expired" in problem(c.get(f"/jobs/{job_id}"), 410)["detail"]
        problem(c.get(f"/jobs/{job_id}/result"), 410)
        assert "expired" not in problem(c.get("/jobs/jnosuchjob"), 404)["detail"]


def test_a_restarted_server_resumes_its_queued_jobs(tmp_path, style):
    """Through the app: a job left queued (as a SIGTERM leaves it) is done after a restart."""
    first = create_app(make_settings(tmp_path))
    with TestClient(first) as c:
        jobs = c.app.state.stylize.jobs
        jobs.runner = None  # as if the models were not loaded yet: the job cannot start
        job_id = c.post("/jobs/transfer", files={"bvh": ("w.bvh", XIA)}, data={"style": style})
        job_id = job_id.json()["id"]
        deadline = time.time() + 10
        while job_id in jobs._live:
            assert time.time() < deadline
            time.sleep(0.01)
        assert c.get(f"/jobs/{job_id}").json()["state"] == "queued"
    with TestClient(create_app(make_settings(tmp_path))) as c:
        deadline = time.time() + 60
        while (state := c.get(f"/jobs/{job_id}").json()["state"]) != "done":
            assert state in ("queued", "running") and time.time() < deadline
            time.sleep(0.05)
        assert c.get(f"/jobs/{job_id}/result").text.startswith("HIERARCHY")


# ------------------------------------------------------------------ 7. leftovers and modes


def test_start_up_sweeps_leftovers_and_everything_is_private(tmp_path, style):
    (tmp_path / "tmp" / "upload-abc").mkdir(parents=True)
    (tmp_path / "tmp" / "upload-abc" / "uploaded-video").write_bytes(b"x")
    (tmp_path / "tmp" / "x.part").write_bytes(b"x")
    (tmp_path / "jobs" / "jdead").mkdir(parents=True)
    (tmp_path / "jobs" / "jdead" / "content.bvh").write_bytes(b"x")
    os.chmod(tmp_path, 0o755)
    with TestClient(create_app(make_settings(tmp_path))) as c:
        assert list((tmp_path / "tmp").iterdir()) == []
        assert list((tmp_path / "jobs").iterdir()) == []
        assert c.post("/motions", files={"bvh": ("w.bvh", XIA)}).status_code == 201
        c.post("/style-code", files={"style_bvh": ("s.bvh", XIA)})
        c.post("/jobs/transfer", files={"bvh": ("w.bvh", XIA)}, data={"style": style})
        c.get("/motions", headers={"X-API-Key": "x"})
        time.sleep(0.5)
        found = [tmp_path, *tmp_path.rglob("*")]
        assert len(found) > 8
        for path in found:
            mode = stat.S_IMODE(path.stat().st_mode)
            assert mode & 0o077 == 0, (path, oct(mode))


def test_an_old_store_is_migrated_to_the_default_tenant(tmp_path):
    import sqlite3

    db = sqlite3.connect(tmp_path / "store.sqlite3")
    db.executescript(
        "CREATE TABLE records (kind TEXT NOT NULL, id TEXT NOT NULL, digest TEXT NOT NULL, "
        "size INTEGER NOT NULL, created REAL NOT NULL, expires REAL, meta TEXT NOT NULL, "
        "PRIMARY KEY (kind, id));"
    )
    db.execute(
        "INSERT INTO records VALUES ('motion', 'm1', 'ab', 1, 1.0, NULL, ?)",
        (json.dumps({"name": "old.bvh"}),),
    )
    db.commit()
    db.close()
    store = open_store(tmp_path)
    try:
        assert store.get("motion", "m1").meta["name"] == "old.bvh"
        assert store.get("motion", "m1", owner="kX") is None
    finally:
        store.close()


def test_keypoint_zip_file_count_is_read_from_its_end_record(tmp_path):
    import io
    import zipfile

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        for k in range(50):
            z.writestr(f"f{k:04d}_keypoints.json", b"{}")
    with TestClient(create_app(make_settings(tmp_path, max_keypoint_files=10))) as c:
        r = c.post("/style-code", files={"keypoints": ("k.zip", buffer.getvalue())})
        detail = problem(r, 422, "keypoints")["detail"]
        assert "holds 50 files, over the limit of 10 (STYLIZE_MAX_KEYPOINT_FILES" in detail
        r = c.post("/style-code", files={"keypoints": ("k.zip", b"PK\x03\x04" + b"x" * 500)})
        assert "not a readable zip" in problem(r, 422, "keypoints")["detail"]
