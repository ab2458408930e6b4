"""The bounded worker pool that runs all heavy work, and the jobs API on top of it.

Decoding, pose estimation and inference block for up to seconds of CPU each; they run on a
fixed number of threads, never on the event loop, so /healthz and the other light
endpoints stay fast under load. The pool admits at most `workers + queue_length` tasks;
past that, submitting raises :class:`Busy` and the caller answers 503 with Retry-After
instead of letting every request slow down.

Work can be cancelled: it receives a :class:`CancelToken` and passes its `check` to the
engine, which calls it at every stage boundary (and pose2d between frame batches), so a
request whose client hung up stops there instead of keeping a worker busy.

Jobs are kept in the database (the `jobs` table of service/db.py). Where they run:

- in this process (the default): their inputs are in the data dir's jobs/<id>/, and a job
  that was queued or running when the process stopped runs again at the next start;
- in `stylize worker` processes (STYLIZE_QUEUE_URL names a broker, service/queue.py): the
  API process writes the inputs to the blob store (jobs/<id>/...) and the job's row, then
  sends the job's id; a worker claims the row, fetches the inputs, runs the job and
  stores the result. Every step is idempotent, so a message delivered twice (its worker
  was killed, or a redelivery raced a slow worker) leaves one result: a job found done or
  failed is skipped, a result found stored is taken as the job's, and storing a result
  under an id that exists answers the existing record.

A finished job's row outlives its result by `tombstone_seconds`, so an expired id answers
"expired" (410) rather than "no such job" (404).
"""

from __future__ import annotations

import asyncio
import collections
import json
import logging
import math
import os
import shutil
import socket
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import sqlalchemy as sa

from service.db import JOBS
from service.problems import DOMAIN_ERRORS, Problem, problem_for
from service.storage import Store, StoreError
from service.storage.blobs import BlobError, private_dir, write_private

log = logging.getLogger(__name__)


class Busy(Exception):
    def __init__(self, retry_after: int):
        super().__init__(f"all workers busy; retry after {retry_after} s")
        self.retry_after = retry_after


class QueueUnavailable(Exception):
    """The broker did not take the job (down, unreachable): nothing was kept."""


class Cancelled(Exception):
    """The work was cancelled (its client hung up, or the server is stopping)."""


class CancelToken:
    def __init__(self) -> None:
        self._event = threading.Event()

    def cancel(self) -> None:
        self._event.set()

    @property
    def cancelled(self) -> bool:
        return self._event.is_set()

    def check(self) -> None:
        if self._event.is_set():
            raise Cancelled("cancelled")


DRAIN_WINDOW = 32  # completions the drain rate is measured over
DRAIN_MAX_AGE_S = 600.0  # older completions say nothing about the queue now


class WorkerPool:
    def __init__(self, workers: int, queue_length: int):
        self.workers = workers
        self.capacity = workers + queue_length
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix="stylize-worker")
        self._lock = threading.Lock()
        self._admitted = 0  # running + queued
        self._mean_seconds = 2.0  # running mean task time, before any drain is measured
        self._finished: collections.deque[float] = collections.deque(maxlen=DRAIN_WINDOW)

    @property
    def depth(self) -> int:
        return self._admitted

    def drain_rate(self, now: float | None = None) -> float | None:
        """Tasks finished per second over the last completions, None before there are
        enough recent ones to tell."""
        now = time.monotonic() if now is None else now
        with self._lock:
            recent = [t for t in self._finished if now - t <= DRAIN_MAX_AGE_S]
        if len(recent) < 2:
            return None
        # Over the span from the oldest recent completion until now, so a queue that stopped
        # draining shows a falling rate rather than the last burst's.
        return (len(recent) - 1) / max(now - recent[0], 1e-3)

    def retry_after(self) -> int:
        """Seconds until a slot is likely free: the tasks ahead of a new one over the
        measured drain rate (over the mean task time per worker until one is measured)."""
        ahead = max(1, self._admitted - self.capacity + 1)
        rate = self.drain_rate()
        if rate is not None:
            seconds = ahead / rate
        else:
            seconds = math.ceil((self._admitted + 1) / self.workers) * self._mean_seconds
        return max(1, min(300, math.ceil(seconds)))

    def submit(self, fn: Callable, *args) -> Future:
        with self._lock:
            full = self._admitted >= self.capacity
            if not full:
                self._admitted += 1
        if full:  # retry_after() takes the lock itself
            raise Busy(self.retry_after())
        try:
            return self._executor.submit(self._run, fn, args)
        except RuntimeError:  # shut down
            self._release(None)
            raise Busy(self.retry_after()) from None

    async def run(self, fn: Callable, *args):
        """Run fn(*args) on a worker and await its result."""
        return await asyncio.wrap_future(self.submit(fn, *args))

    def _run(self, fn, args):
        start = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self._release(time.perf_counter() - start)

    def _release(self, seconds: float | None) -> None:
        with self._lock:
            self._admitted -= 1
            if seconds is not None:
                self._mean_seconds = 0.8 * self._mean_seconds + 0.2 * seconds
                self._finished.append(time.monotonic())

    def shutdown(self) -> None:
        """Drop what is queued, let what runs finish (seconds), so the store can close after."""
        self._executor.shutdown(wait=True, cancel_futures=True)


@dataclass
class Job:
    id: str
    owner: str = ""
    state: str = "queued"  # queued | running | done | failed | expired
    stage: str = "queued"
    progress: float = 0.0
    error: dict | None = None
    created: float = field(default_factory=time.time)
    finished: float | None = None
    expires: float | None = None

    def public(self) -> dict:
        return {
            "id": self.id,
            "state": self.state,
            "stage": self.stage,
            "progress": round(self.progress, 3),
            "error": self.error,
            "result": f"/jobs/{self.id}/result" if self.state == "done" else None,
            "created": self.created,
            "finished": self.finished,
            "expires": self.expires,
        }


# A job's work, rebuilt from what was stored: runner(spec, folder, progress, checkpoint)
# returns the result bytes and the facts to keep with them. folder holds the input files
# and is named by the job's id.
Runner = Callable[
    [dict, Path, Callable[[str, float], None], Callable[[], None]], tuple[bytes, dict]
]

PENDING = ("queued", "running")
# A worker writes a running job's progress at most this often (and at each new stage).
PROGRESS_WRITE_S = 0.5
# Faults of the servers, not of the job: in a worker the message is retried (the job stays
# pending); in-process they fail the job as any other unexpected error.
INFRASTRUCTURE = (StoreError, BlobError, sa.exc.OperationalError, sa.exc.InterfaceError)
COLUMNS = (
    JOBS.c.id,
    JOBS.c.owner,
    JOBS.c.state,
    JOBS.c.stage,
    JOBS.c.error,
    JOBS.c.created,
    JOBS.c.finished,
    JOBS.c.expires,
    JOBS.c.progress,
    JOBS.c.spec,
)


def input_prefix(job_id: str) -> str:
    return f"jobs/{job_id}/"


class JobManager:
    """Jobs run on the shared pool (or, with a queue, in workers); results go to the store
    (kind "result") until they expire."""

    def __init__(
        self,
        pool: WorkerPool | None,
        store: Store,
        ttl_seconds: float,
        data_dir: Path,
        tombstone_seconds: float = 7 * 86400.0,
        queue=None,
    ):
        self.pool = pool
        self.store = store
        self.ttl = ttl_seconds
        self.tombstone = tombstone_seconds
        self.queue = queue  # service.queue.JobQueue, or None: jobs run in this process
        self.db: sa.Engine = store.db  # type: ignore[attr-defined]  # the store's database
        self.blobs = store.blobs  # type: ignore[attr-defined]
        self.folder = private_dir(Path(data_dir) / "jobs")
        self.runner: Runner | None = None  # set once the models are loaded
        self._live: dict[str, tuple[Job, CancelToken]] = {}
        self._lock = threading.Lock()
        self._sweep_folders()

    # -- storage ---------------------------------------------------------------------------

    @staticmethod
    def _row_job(row) -> Job:
        id_, owner, state, stage, error, created, finished, expires, progress = row[:9]
        job = Job(id_, owner, state, stage, progress or 0.0, json.loads(error) if error else None)
        job.created, job.finished, job.expires = created, finished, expires
        if state == "done":
            job.progress = 1.0
        return job

    def _save(self, job: Job) -> None:
        with self.db.begin() as conn:
            conn.execute(
                sa.update(JOBS)
                .where(JOBS.c.id == job.id)
                .values(
                    state=job.state,
                    stage=job.stage,
                    progress=job.progress,
                    error=json.dumps(job.error) if job.error else None,
                    finished=job.finished,
                    expires=job.expires,
                )
            )

    def _pending_ids(self) -> set[str]:
        with self.db.connect() as conn:
            return set(
                conn.execute(sa.select(JOBS.c.id).where(JOBS.c.state.in_(PENDING))).scalars()
            )

    def _sweep_folders(self) -> None:
        """Input folders of jobs that will not run again here are leftovers (a crash between
        finishing a job and removing them, or a job row purged). A worker's folders are
        copies of the blob store's inputs: all of them are leftovers at its start."""
        pending = set() if self.queue is not None else self._pending_ids()
        for entry in self.folder.iterdir():
            if entry.name not in pending:
                shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink()

    # -- the API ---------------------------------------------------------------------------

    def submit(self, spec: dict, files: dict[str, bytes | Path], owner: str = "") -> Job:
        """Store the job (its spec and input files: bytes are written, paths moved or
        copied) and queue it. Busy when the pool is full, QueueUnavailable when the broker
        does not take it; then nothing is kept."""
        job = Job(id="j" + uuid.uuid4().hex[:23], owner=owner)
        if self.queue is not None:
            return self._submit_to_queue(job, spec, files)
        folder = private_dir(self.folder / job.id)
        try:
            for name, value in files.items():
                if isinstance(value, Path):
                    os.replace(value, folder / name)
                else:
                    write_private(folder / name, value)
            self._insert(job, spec)
            self._start(job, spec)
        except BaseException:
            self._forget(job.id)
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return job

    def _insert(self, job: Job, spec: dict) -> None:
        with self.db.begin() as conn:
            conn.execute(
                sa.insert(JOBS).values(
                    id=job.id,
                    owner=job.owner,
                    state=job.state,
                    stage=job.stage,
                    created=job.created,
                    spec=json.dumps(spec),
                )
            )

    def _forget(self, job_id: str) -> None:
        with self.db.begin() as conn:
            conn.execute(sa.delete(JOBS).where(JOBS.c.id == job_id))

    def _submit_to_queue(self, job: Job, spec: dict, files: dict[str, bytes | Path]) -> Job:
        """Inputs to the blob store, then the row, then the message: a job whose id went
        out has everything a worker needs, wherever it runs."""
        names = [input_prefix(job.id) + name for name in files]
        try:
            for name, value in zip(names, files.values(), strict=True):
                if isinstance(value, Path):
                    self.blobs.put_file(name, value)
                else:
                    self.blobs.put(name, value)
            self._insert(job, spec)
            try:
                self.queue.send(job.id)
            except Exception as exc:
                log.error("the broker did not take job %s: %s", job.id, exc)
                raise QueueUnavailable(str(exc)) from exc
        except BaseException:
            self._forget(job.id)
            for name in names:
                self.blobs.delete(name)
            raise
        return job

    def _start(self, job: Job, spec: dict) -> None:
        assert self.pool is not None, "jobs run in this process only with a pool"
        token = CancelToken()
        with self._lock:
            self._live[job.id] = (job, token)
        try:
            self.pool.submit(self._run, job, spec, token)
        except Busy:
            with self._lock:
                self._live.pop(job.id, None)
            raise

    def resume(self) -> int:
        """Queue the stored jobs that have not finished (after a restart), as many as the
        pool admits; the rest wait for the next call. Returns how many were queued. (With
        a broker, the broker holds them: nothing to do here.)"""
        if self.runner is None or self.queue is not None:
            return 0
        with self.db.connect() as conn:
            rows = conn.execute(
                sa.select(*COLUMNS).where(JOBS.c.state.in_(PENDING)).order_by(JOBS.c.created)
            ).fetchall()
        with self._lock:
            live = set(self._live)
        queued = 0
        for row in rows:
            if row[0] in live:
                continue
            job = self._row_job(row)
            job.state = job.stage = "queued"
            job.progress = 0.0
            try:
                self._start(job, json.loads(row[9]))
            except Busy:
                break
            queued += 1
        if queued:
            log.info("resumed %d stored job(s)", queued)
        return queued

    def execute(self, job_id: str) -> None:
        """Run a job sent through the queue (a worker's message handler). Safe to call again
        for the same job: see the module's docstring."""
        with self.db.begin() as conn:
            row = conn.execute(
                sa.select(*COLUMNS).where(JOBS.c.id == job_id).with_for_update()
            ).fetchone()
            if row is None or row[2] not in PENDING:
                log.info("job %s: %s; nothing to do", job_id, row[2] if row else "not found")
                return
            conn.execute(
                sa.update(JOBS)
                .where(JOBS.c.id == job_id)
                .values(
                    state="running",
                    stage="running",
                    attempts=JOBS.c.attempts + 1,
                    worker=f"{socket.gethostname()}:{os.getpid()}",
                )
            )
        job, spec = self._row_job(row), json.loads(row[9])
        if self.store.get("result", job_id, owner=job.owner) is not None:
            # An earlier attempt stored the result and died before saying so.
            job.state, job.stage, job.progress = "done", "done", 1.0
            job.finished = time.time()
            job.expires = job.finished + self.ttl
            self._save(job)
            self._remove_inputs(job_id)
            return
        folder = self.folder / job_id
        shutil.rmtree(folder, ignore_errors=True)
        private_dir(folder)
        for name in list(self.blobs.names(input_prefix(job_id))):
            self.blobs.get_file(name, folder / name.rpartition("/")[2])
        token = CancelToken()
        with self._lock:
            self._live[job_id] = (job, token)
        self._run(job, spec, token)
        if job.state in ("done", "failed"):
            self._remove_inputs(job_id)
        elif self.queue is not None:  # stopped by the worker's shutdown: for another worker
            self.queue.send(job_id)

    def _remove_inputs(self, job_id: str) -> None:
        try:
            for name in list(self.blobs.names(input_prefix(job_id))):
                self.blobs.delete(name)
        except BlobError:
            log.warning("job %s: its inputs stay in the blob store", job_id, exc_info=True)

    def _progress_writer(self, job: Job) -> Callable[[str, float], None]:
        last_stage, last_write = job.stage, 0.0

        def progress(stage: str, fraction: float) -> None:
            nonlocal last_stage, last_write
            job.stage, job.progress = stage, min(1.0, max(job.progress, fraction))
            if self.queue is None:  # in-process: GET /jobs/{id} reads the live job
                return
            now = time.monotonic()
            if stage != last_stage or now - last_write >= PROGRESS_WRITE_S:
                last_stage, last_write = stage, now
                with self.db.begin() as conn:  # so every API process sees it
                    conn.execute(
                        sa.update(JOBS)
                        .where(JOBS.c.id == job.id, JOBS.c.state == "running")
                        .values(stage=stage, progress=job.progress)
                    )

        return progress

    def _run(self, job: Job, spec: dict, token: CancelToken) -> None:
        progress = self._progress_writer(job)
        folder = self.folder / job.id
        try:
            token.check()  # cancelled while queued (the server is stopping)
            if self.runner is None:
                raise Cancelled("no runner")
            job.state = job.stage = "running"
            self._save(job)
            data, meta = self.runner(spec, folder, progress, token.check)
            job.expires = time.time() + self.ttl
            self.store.put("result", data, meta, id=job.id, expires=job.expires, owner=job.owner)
            job.state, job.stage, job.progress = "done", "done", 1.0
        except Cancelled:
            # Stopped by shutdown: back to queued, it runs again at the next start.
            job.state, job.stage, job.progress = "queued", "queued", 0.0
            self._save(job)
            with self._lock:
                self._live.pop(job.id, None)
            return
        except Problem as exc:
            job.error, job.state = exc.document(), "failed"
        except DOMAIN_ERRORS as exc:
            job.error, job.state = problem_for(exc).document(), "failed"
        except INFRASTRUCTURE:
            if self.queue is None:
                record_failure(job)
            else:  # the message is retried; the job stays pending
                with self._lock:
                    self._live.pop(job.id, None)
                raise
        except Exception:
            record_failure(job)
        job.finished = time.time()
        if job.expires is None:
            job.expires = job.finished + self.ttl
        self._save(job)
        shutil.rmtree(folder, ignore_errors=True)
        with self._lock:
            self._live.pop(job.id, None)

    def get(self, job_id: str, owner: str = "") -> Job | None:
        """The job, if it is this owner's; state "expired" once its result is gone."""
        with self._lock:
            live = self._live.get(job_id)
        if live is not None:
            job = live[0]
            return job if job.owner == owner else None
        with self.db.connect() as conn:
            row = conn.execute(
                sa.select(*COLUMNS[:9]).where(JOBS.c.id == job_id, JOBS.c.owner == owner)
            ).fetchone()
        if row is None:
            return None
        job = self._row_job(row)
        if job.expires is not None and job.expires < time.time() and job.state != "queued":
            job.state = "expired"
        return job

    def purge(self, now: float | None = None) -> None:
        """Delete expired results, forget jobs past their tombstone time, and queue stored
        jobs the pool had no room for (`now`: the clock to judge by, for tests)."""
        now = time.time() if now is None else now
        self.store.purge_expired(now)
        with self.db.begin() as conn:
            conn.execute(
                sa.delete(JOBS).where(
                    JOBS.c.expires.is_not(None), JOBS.c.expires < now - self.tombstone
                )
            )
        self.resume()

    def cancel_all(self) -> None:
        """Stop running and queued jobs at their next stage boundary (server shutdown):
        they stay queued in the database and run again at the next start."""
        with self._lock:
            tokens = [token for _, token in self._live.values()]
        for token in tokens:
            token.cancel()

    def close(self) -> None:
        """The database belongs to the store, which closes it."""


def record_failure(job: Job) -> None:
    """Record an unexpected error as the job's failure (it is logged, not shown)."""
    log.exception("job %s failed", job.id)
    job.error = Problem(
        500, "an unexpected error on the server; it has been logged", kind="internal"
    ).document()
    job.state = "failed"
