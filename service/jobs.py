"""The bounded worker pool that runs all heavy work, and the jobs API on top of it.

Decoding, pose estimation and inference block for up to seconds of CPU each; they run on a
fixed number of threads, never on the event loop, so /healthz and the other light
endpoints stay fast under load. The pool admits at most `workers + queue_length` tasks;
past that, submitting raises :class:`Busy` and the caller answers 503 with Retry-After
instead of letting every request slow down.

Work can be cancelled: it receives a :class:`CancelToken` and passes its `check` to the
engine, which calls it at every stage boundary (and pose2d between frame batches), so a
request whose client hung up stops there instead of keeping a worker busy.

Jobs are kept in SQLite (jobs.sqlite3 in the data dir) with their inputs in jobs/<id>/:
a job that was queued or running when the process stopped runs again at the next start.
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
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from service.problems import DOMAIN_ERRORS, Problem, problem_for
from service.storage import Store
from service.storage.local import private_dir, write_private

log = logging.getLogger(__name__)


class Busy(Exception):
    def __init__(self, retry_after: int):
        super().__init__(f"all workers busy; retry after {retry_after} s")
        self.retry_after = retry_after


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
# returns the result bytes and the facts to keep with them. folder holds the input files.
Runner = Callable[
    [dict, Path, Callable[[str, float], None], Callable[[], None]], tuple[bytes, dict]
]

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id       TEXT PRIMARY KEY,
    owner    TEXT NOT NULL,
    state    TEXT NOT NULL,
    stage    TEXT NOT NULL,
    error    TEXT,
    created  REAL NOT NULL,
    finished REAL,
    expires  REAL,
    spec     TEXT NOT NULL
);
"""


class JobManager:
    """Jobs run on the shared pool; results go to the store (kind "result") until they expire."""

    def __init__(
        self,
        pool: WorkerPool,
        store: Store,
        ttl_seconds: float,
        data_dir: Path,
        tombstone_seconds: float = 7 * 86400.0,
    ):
        self.pool = pool
        self.store = store
        self.ttl = ttl_seconds
        self.tombstone = tombstone_seconds
        self.folder = private_dir(Path(data_dir) / "jobs")
        self.runner: Runner | None = None  # set once the models are loaded
        self._live: dict[str, tuple[Job, CancelToken]] = {}
        self._lock = threading.Lock()
        db_path = Path(data_dir) / "jobs.sqlite3"
        if not db_path.exists():
            write_private(db_path, b"")  # sqlite keeps the file's mode for its WAL files
        self._db = sqlite3.connect(db_path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")  # an accepted job survives power loss
        self._db.executescript(SCHEMA)
        self._sweep_folders()

    # -- storage ---------------------------------------------------------------------------

    def _row_job(self, row) -> Job:
        id_, owner, state, stage, error, created, finished, expires = row
        job = Job(id_, owner, state, stage, 0.0, json.loads(error) if error else None)
        job.created, job.finished, job.expires = created, finished, expires
        if state == "done":
            job.progress = 1.0
        return job

    def _save(self, job: Job) -> None:
        with self._lock:
            self._db.execute(
                "UPDATE jobs SET state = ?, stage = ?, error = ?, finished = ?, expires = ? "
                "WHERE id = ?",
                (
                    job.state,
                    job.stage,
                    json.dumps(job.error) if job.error else None,
                    job.finished,
                    job.expires,
                    job.id,
                ),
            )

    def _sweep_folders(self) -> None:
        """Input folders of jobs that will not run again are leftovers (a crash between
        finishing a job and removing them, or a job row purged)."""
        with self._lock:
            pending = {
                row[0]
                for row in self._db.execute(
                    "SELECT id FROM jobs WHERE state IN ('queued', 'running')"
                )
            }
        for entry in self.folder.iterdir():
            if entry.name not in pending:
                shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink()

    # -- the API ---------------------------------------------------------------------------

    def submit(self, spec: dict, files: dict[str, bytes | Path], owner: str = "") -> Job:
        """Store the job (its spec and input files: bytes are written, paths moved) and
        queue it. Busy when the pool is full; then nothing is kept."""
        job = Job(id="j" + uuid.uuid4().hex[:23], owner=owner)
        folder = private_dir(self.folder / job.id)
        try:
            for name, value in files.items():
                if isinstance(value, Path):
                    os.replace(value, folder / name)
                else:
                    write_private(folder / name, value)
            with self._lock:
                self._db.execute(
                    "INSERT INTO jobs VALUES (?, ?, ?, ?, NULL, ?, NULL, NULL, ?)",
                    (job.id, owner, job.state, job.stage, job.created, json.dumps(spec)),
                )
            self._start(job, spec)
        except BaseException:
            with self._lock:
                self._db.execute("DELETE FROM jobs WHERE id = ?", (job.id,))
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return job

    def _start(self, job: Job, spec: dict) -> None:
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
        pool admits; the rest wait for the next call. Returns how many were queued."""
        if self.runner is None:
            return 0
        with self._lock:
            rows = self._db.execute(
                "SELECT id, owner, state, stage, error, created, finished, expires, spec "
                "FROM jobs WHERE state IN ('queued', 'running') ORDER BY created"
            ).fetchall()
            live = set(self._live)
        queued = 0
        for row in rows:
            if row[0] in live:
                continue
            job = self._row_job(row[:8])
            job.state = job.stage = "queued"
            try:
                self._start(job, json.loads(row[8]))
            except Busy:
                break
            queued += 1
        if queued:
            log.info("resumed %d stored job(s)", queued)
        return queued

    def _run(self, job: Job, spec: dict, token: CancelToken) -> None:
        def progress(stage: str, fraction: float) -> None:
            job.stage, job.progress = stage, min(1.0, max(job.progress, fraction))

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
        except Exception:
            log.exception("job %s failed", job.id)
            job.error = Problem(
                500, "an unexpected error on the server; it has been logged", kind="internal"
            ).document()
            job.state = "failed"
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
            row = self._db.execute(
                "SELECT id, owner, state, stage, error, created, finished, expires "
                "FROM jobs WHERE id = ? AND owner = ?",
                (job_id, owner),
            ).fetchone()
        if row is None:
            return None
        job = self._row_job(row)
        if job.expires is not None and job.expires < time.time() and job.state != "queued":
            job.state = "expired"
        return job

    def purge(self) -> None:
        """Delete expired results, forget jobs past their tombstone time, and queue stored
        jobs the pool had no room for."""
        now = time.time()
        self.store.purge_expired(now)
        with self._lock:
            self._db.execute(
                "DELETE FROM jobs WHERE expires IS NOT NULL AND expires < ?",
                (now - self.tombstone,),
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
        with self._lock:
            self._db.close()
