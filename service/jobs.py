"""The bounded worker pool that runs all heavy work, and the jobs API on top of it.

Decoding, pose estimation and inference block for up to seconds of CPU each; they run on a
fixed number of threads, never on the event loop, so /healthz and the other light
endpoints stay fast under load. The pool admits at most `workers + queue_length` tasks;
past that, submitting raises :class:`Busy` and the caller answers 503 with Retry-After
instead of letting every request slow down.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

from service.problems import DOMAIN_ERRORS, Problem, problem_for
from service.storage import Store

log = logging.getLogger(__name__)


class Busy(Exception):
    def __init__(self, retry_after: int):
        super().__init__(f"all workers busy; retry after {retry_after} s")
        self.retry_after = retry_after


class WorkerPool:
    def __init__(self, workers: int, queue_length: int):
        self.workers = workers
        self.capacity = workers + queue_length
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix="stylize-worker")
        self._lock = threading.Lock()
        self._admitted = 0  # running + queued
        self._mean_seconds = 2.0  # running mean task time, for Retry-After

    @property
    def depth(self) -> int:
        return self._admitted

    def retry_after(self) -> int:
        """Seconds until a slot is likely free: the queue ahead divided over the workers."""
        waves = math.ceil((self._admitted + 1) / self.workers)
        return max(1, min(300, math.ceil(waves * self._mean_seconds)))

    def submit(self, fn: Callable, *args) -> Future:
        with self._lock:
            if self._admitted >= self.capacity:
                raise Busy(self.retry_after())
            self._admitted += 1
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

    def shutdown(self) -> None:
        """Drop what is queued, let what runs finish (seconds), so the store can close after."""
        self._executor.shutdown(wait=True, cancel_futures=True)


@dataclass
class Job:
    id: str
    state: str = "queued"  # queued | running | done | failed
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


# A job's work: called on a worker with a progress(stage, fraction) callback; returns the
# result bytes and the facts to keep with them.
Work = Callable[[Callable[[str, float], None]], tuple[bytes, dict]]


class JobManager:
    """Jobs run on the shared pool; results go to the store (kind "result") until they expire.

    Job states live in memory; a finished job's result record carries the same id, so
    GET /jobs/{id} still answers "done" for it after a restart.
    """

    def __init__(self, pool: WorkerPool, store: Store, ttl_seconds: float):
        self.pool = pool
        self.store = store
        self.ttl = ttl_seconds
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()

    def submit(self, work: Work, cleanup: Callable[[], None] | None = None) -> Job:
        job = Job(id="j" + uuid.uuid4().hex[:23])
        with self._lock:
            self._jobs[job.id] = job
        try:
            self.pool.submit(self._run, job, work, cleanup)
        except Busy:
            with self._lock:
                del self._jobs[job.id]
            raise
        return job

    def _run(self, job: Job, work: Work, cleanup) -> None:
        def progress(stage: str, fraction: float) -> None:
            job.stage, job.progress = stage, min(1.0, max(job.progress, fraction))

        job.state = job.stage = "running"
        try:
            data, meta = work(progress)
            job.expires = time.time() + self.ttl
            self.store.put("result", data, meta, id=job.id, expires=job.expires)
            job.state, job.stage, job.progress = "done", "done", 1.0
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
        finally:
            job.finished = time.time()
            if job.expires is None:
                job.expires = job.finished + self.ttl
            if cleanup:
                cleanup()

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is not None:
            return job
        record = self.store.get("result", job_id)
        if record is None:
            return None
        return Job(
            id=job_id,
            state="done",
            stage="done",
            progress=1.0,
            created=record.created,
            finished=record.created,
            expires=record.expires,
        )

    def purge(self) -> None:
        """Forget jobs past their expiry and delete expired results."""
        now = time.time()
        with self._lock:
            for job_id in [j.id for j in self._jobs.values() if j.expires and j.expires < now]:
                del self._jobs[job_id]
        self.store.purge_expired(now)
