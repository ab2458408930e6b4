"""Jobs through a real broker (Redis and RabbitMQ), with the database on PostgreSQL and
the inputs and results in S3: acknowledged after completion, redelivered when their worker
is killed, and run once however often their message arrives.

The workers here are real `stylize worker` processes (service.worker_cli.run_worker) with
a small runner instead of the models, so the test is about the queue, not the transfer
(tests/service/test_scale_out.py runs the real thing)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import sqlalchemy as sa

from service.db import JOBS
from service.jobs import JobManager, QueueUnavailable
from service.queue import JobQueue
from service.storage import open_store

from .conftest import S3_ENV

REPO = Path(__file__).resolve().parents[2]

WORKER = textwrap.dedent("""
    import json, os, sys, time
    from service.settings import Settings
    from service.worker_cli import run_worker

    def runner(spec, folder, progress, checkpoint):
        if "mark" in spec:  # who runs it, for the test to kill
            with open(spec["mark"], "a") as fh:
                fh.write(f"{os.getpid()}\\n")
        progress("work", 0.5)
        time.sleep(spec.get("seconds", 0))
        return (folder / "input.txt").read_bytes()[::-1], {"pid": os.getpid()}

    sys.exit(run_worker(Settings(**json.loads(sys.argv[1])), runner=runner))
""")


def start_worker(settings: dict) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER, json.dumps(settings)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **S3_ENV},
    )
    deadline = time.time() + 60
    said = []
    for line in proc.stdout:  # type: ignore[union-attr]
        if "worker ready" in line:
            return proc
        said.append(line)
        assert time.time() < deadline, "the worker did not start"
    pytest.fail(f"the worker exited ({proc.wait()}) before it was ready:\n" + "".join(said))


def wait_for(predicate, seconds: float, what: str):
    deadline = time.time() + seconds
    while not (value := predicate()):
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)
    return value


def attempts(jobs: JobManager, job_id: str) -> int:
    with jobs.db.connect() as conn:
        return conn.execute(sa.select(JOBS.c.attempts).where(JOBS.c.id == job_id)).scalar_one()


@pytest.mark.slow
@pytest.mark.parametrize("broker", ["redis", "amqp"])
def test_a_killed_workers_job_is_redelivered_and_runs_once(
    broker, request, tmp_path, postgres_url, s3_blob_url, s3_endpoint, queue_name
):
    queue_url = request.getfixturevalue(f"{broker}_url")
    shared = {
        "database_url": postgres_url,
        "blob_url": s3_blob_url,
        "s3_endpoint_url": s3_endpoint,
        "queue_url": queue_url,
        "queue_name": queue_name,
        "queue_heartbeat_seconds": 5.0,
        "workers": 1,
    }
    store = open_store(
        tmp_path / "api",
        database_url=postgres_url,
        blob_url=s3_blob_url,
        s3_endpoint_url=s3_endpoint,
    )
    queue = JobQueue(queue_url, 5.0, queue_name)
    jobs = JobManager(None, store, 3600, tmp_path / "api", queue=queue)
    workers = []
    try:
        for name in ("w1", "w2"):
            workers.append(start_worker({**shared, "data_dir": str(tmp_path / name)}))
        mark = tmp_path / "ran-by"
        long_job = jobs.submit(
            {"seconds": 4, "mark": str(mark)}, {"input.txt": b"long job"}, owner="kA"
        )
        runs = wait_for(lambda: mark.exists() and mark.read_text().split(), 30, "the job to run")
        first, second = sorted(workers, key=lambda p: p.pid != int(runs[0]))
        quick = [jobs.submit({}, {"input.txt": f"job {i}".encode()}) for i in range(4)]
        os.kill(first.pid, signal.SIGKILL)  # mid-job: its message was not acknowledged
        first.wait()

        def done(job_id, owner=""):
            job = jobs.get(job_id, owner)
            assert job.state in ("queued", "running", "done"), job.error
            return job.state == "done"

        wait_for(lambda: done(long_job.id, "kA"), 60, "the killed worker's job")
        for job in quick:
            wait_for(lambda job=job: done(job.id), 30, "the other jobs")
        result = store.get("result", long_job.id, owner="kA")
        assert store.read(result) == b"boj gnol"
        assert result.meta["pid"] == second.pid  # the survivor ran it again
        assert mark.read_text().split() == [str(first.pid), str(second.pid)]
        assert attempts(jobs, long_job.id) == 2  # started by both, finished once
        for i, job in enumerate(quick):
            assert store.read(store.get("result", job.id)) == f"job {i}".encode()[::-1]
        # Inputs are gone from the blob store once their job is done.
        assert [n for n in store.blobs.names("jobs/")] == []

        # The same message again (a redelivery that raced the first run): nothing more runs.
        queue.send(long_job.id)
        marker = jobs.submit({}, {"input.txt": b"marker"})
        wait_for(lambda: done(marker.id), 30, "the marker job")
        assert attempts(jobs, long_job.id) == 2
        assert store.count("result", owner="kA") == 1
    finally:
        for proc in workers:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)
        queue.close()
        store.close()


def test_a_job_the_broker_does_not_take_is_not_kept(
    tmp_path, postgres_url, s3_blob_url, s3_endpoint
):
    store = open_store(
        tmp_path, database_url=postgres_url, blob_url=s3_blob_url, s3_endpoint_url=s3_endpoint
    )
    queue = JobQueue("redis://127.0.0.1:1/0", 2.0, "nowhere")  # nothing listens on port 1
    jobs = JobManager(None, store, 3600, tmp_path, queue=queue)
    try:
        with pytest.raises(QueueUnavailable):
            jobs.submit({}, {"input.txt": b"x"})
        with jobs.db.connect() as conn:
            assert conn.execute(sa.select(sa.func.count()).select_from(JOBS)).scalar_one() == 0
        assert list(store.blobs.names("jobs/")) == []
    finally:
        store.close()


def test_worker_without_a_broker_exits_2_with_the_error_on_stderr(tmp_path, capsys, monkeypatch):
    from service.cli import main

    monkeypatch.delenv("STYLIZE_QUEUE_URL", raising=False)
    assert main(["worker", "--data-dir", str(tmp_path)]) == 2
    printed = capsys.readouterr()
    assert "needs STYLIZE_QUEUE_URL" in printed.err and printed.out == ""
