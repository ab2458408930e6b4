"""Scale-out end to end: two `stylize serve` and two `stylize worker` processes on
loopback, sharing PostgreSQL, an S3 bucket and a Redis queue, running the real models.

Jobs go to both APIs; the worker running a video job is killed with SIGKILL mid-job and
both APIs are restarted; every job still completes, once (one result each, one style code per
video job although a video job ran twice), and every result reads the same from either API.
The synchronous endpoints go through the workers too, and a worker's result equals what
the embedded path computes for the same request.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient

from motion.paths import samples_dir
from service.app import create_app
from service.db import JOBS
from service.settings import Settings

from .conftest import S3_ENV
from .test_e2e import REPO, free_port, stylize_command

pytestmark = [pytest.mark.video, pytest.mark.slow]

SAMPLES = samples_dir()
XIA = (SAMPLES / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
VIDEO = (SAMPLES / "video" / "27_Tennage_Hooligan.mp4").read_bytes()


class Process:
    """`stylize serve` or `stylize worker` with the scale-out settings in its environment."""

    def __init__(self, kind: str, data_dir: Path, env: dict, log: Path):
        self.kind, self.log_path = kind, log
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        args = ["--data-dir", str(data_dir)]
        if kind == "serve":
            args += ["--host", "127.0.0.1", "--port", str(self.port)]
        self.log = open(log, "ab")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [*stylize_command(), kind, *args],
            cwd=REPO,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env={**os.environ, **env},
        )

    def ready(self) -> bool:
        if self.proc.poll() is not None:
            pytest.fail(f"stylize {self.kind} exited: {self.log_path.read_text()[-3000:]}")
        if self.kind == "worker":
            return "worker ready" in self.log_path.read_text()
        try:
            return httpx.get(self.url + "/readyz", timeout=1).status_code == 200
        except httpx.TransportError:
            return False

    def stop(self, sig=signal.SIGTERM) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=40)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def wait_for(predicate, seconds: float, what: str):
    deadline = time.time() + seconds
    while not (value := predicate()):
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)
    return value


def test_two_apis_two_workers_a_sigkill_and_restarts(
    tmp_path, postgres_url, s3_blob_url, s3_endpoint, redis_url, queue_name
):
    env = {
        **S3_ENV,
        "STYLIZE_DATABASE_URL": postgres_url,
        "STYLIZE_BLOB_URL": s3_blob_url,
        "STYLIZE_S3_ENDPOINT_URL": s3_endpoint,
        "STYLIZE_QUEUE_URL": redis_url,
        "STYLIZE_QUEUE_NAME": queue_name,
        "STYLIZE_QUEUE_HEARTBEAT_SECONDS": "5",
        "STYLIZE_WORKERS": "1",
        "STYLIZE_ONNX_THREADS": "1",
    }

    def start(kind: str, name: str) -> Process:
        return Process(kind, tmp_path / name, env, tmp_path / f"{name}.log")

    apis = [start("serve", "api1"), start("serve", "api2")]
    workers = [start("worker", "w1"), start("worker", "w2")]
    db = sa.create_engine(postgres_url.replace("postgresql://", "postgresql+psycopg://"))
    try:
        for p in apis + workers:
            wait_for(p.ready, 120, f"stylize {p.kind} to be ready")
        style = httpx.get(apis[0].url + "/styles").json()["styles"][0]["name"]

        def submit(api: Process, **fields) -> str:
            files = {"bvh": ("walk.bvh", XIA)}
            if fields.pop("video", False):
                files["video"] = ("clip.mp4", VIDEO)
            r = httpx.post(api.url + "/jobs/transfer", files=files, data=fields, timeout=60)
            assert r.status_code == 202, r.text
            return r.json()["id"]

        video_jobs = [submit(apis[0], video=True), submit(apis[1], video=True)]
        library_jobs = [submit(apis[i % 2], style=style, strength="0.8") for i in range(4)]
        jobs = video_jobs + library_jobs

        def running_video_job():
            with db.connect() as conn:
                return conn.execute(
                    sa.select(JOBS.c.id, JOBS.c.worker).where(
                        JOBS.c.id.in_(video_jobs), JOBS.c.state == "running"
                    )
                ).first()

        killed_job, worker_id = wait_for(running_video_job, 120, "a video job to run")
        victim = next(w for w in workers if worker_id.endswith(f":{w.proc.pid}"))
        victim.stop(signal.SIGKILL)  # mid-job: the message is not acknowledged

        for i, name in enumerate(("api1", "api2")):  # every API process restarts in turn
            apis[i].stop()
            apis[i] = start("serve", name)
            wait_for(apis[i].ready, 120, "the restarted API")

        def finished(job_id: str) -> bool:
            job = httpx.get(f"{apis[1].url}/jobs/{job_id}").json()
            assert job["state"] in ("queued", "running", "done"), job
            return job["state"] == "done"

        for job_id in jobs:
            wait_for(lambda job_id=job_id: finished(job_id), 240, f"job {job_id}")

        results = {}
        for job_id in jobs:
            answers = [httpx.get(f"{api.url}/jobs/{job_id}/result").content for api in apis]
            assert answers[0] == answers[1] and answers[0].startswith(b"HIERARCHY")
            results[job_id] = answers[0]
        # What the embedded path (one process, SQLite, its own threads) makes of the same.
        with TestClient(create_app(Settings(data_dir=tmp_path / "embedded"))) as embedded:
            wait_for(lambda: embedded.get("/readyz").status_code == 200, 60, "embedded")
            reference = embedded.post(
                "/transfer",
                files={"bvh": ("walk.bvh", XIA)},
                data={"style": style, "strength": "0.8"},
            )
        assert reference.status_code == 200 and reference.content == results[library_jobs[0]]
        with db.connect() as conn:
            rows = dict(conn.execute(sa.select(JOBS.c.id, JOBS.c.attempts)).fetchall())
            counts = dict(
                conn.execute(sa.text("SELECT kind, count(*) FROM records GROUP BY kind")).fetchall()
            )
        assert rows[killed_job] == 2  # run again by the other worker
        assert counts["result"] == len(jobs)  # one result per job
        assert counts["style_code"] == len(video_jobs)  # the rerun stored no second code
        # POST /transfer and POST /style-code answer at once, computed by a worker too.
        same = httpx.post(
            apis[1].url + "/transfer",
            files={"bvh": ("walk.bvh", XIA)},
            data={"style": style, "strength": "0.8"},
            timeout=60,
        )
        assert same.status_code == 200 and same.content == results[library_jobs[0]]
        assert same.headers["X-Style"] == style
        code = httpx.post(
            apis[0].url + "/style-code", files={"style_bvh": ("s.bvh", XIA)}, timeout=60
        )
        assert code.status_code == 201, code.text
        again = httpx.get(apis[1].url + "/style-code", params={"id": code.json()["id"]})
        assert again.json()["code"] == code.json()["code"]
        with db.connect() as conn:
            ran = conn.execute(sa.select(JOBS.c.worker).where(JOBS.c.id.not_in(jobs))).scalars()
            assert len([w for w in ran if w]) == 2  # both by a worker
        bad = httpx.post(
            apis[0].url + "/transfer",
            files={"bvh": ("walk.bvh", XIA[:-200])},  # cut: passes the sniff, fails the parse
            data={"style": style},
            timeout=60,
        )
        assert bad.status_code == 422 and bad.json()["field"] == "bvh", bad.text
    finally:
        db.dispose()
        for p in apis + workers:
            p.stop()
