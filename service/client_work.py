"""Work for a client that waits on the answer: on the worker pool, stopped at its next stage
boundary when the client hangs up; or, with a broker, as a job for `stylize worker`, awaited."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from pathlib import Path

from fastapi import Request

from service.dependencies import AppState
from service.jobs import Busy, Cancelled, CancelToken, QueueUnavailable
from service.problems import Problem
from service.storage import Record

log = logging.getLogger(__name__)


async def run_for_client(state: AppState, request: Request, fn: Callable, *args):
    """fn(*args, checkpoint) on a worker. When the client hangs up, checkpoint() raises at
    the work's next stage boundary, so the worker is free for requests someone awaits."""
    token = CancelToken()

    def work():
        token.check()  # the client left while this waited in the queue
        return fn(*args, token.check)

    async def watch() -> None:
        # After the body, the next message is http.disconnect: when the client goes, or
        # once the response is sent.
        while (await request.receive())["type"] != "http.disconnect":
            pass
        if not token.cancelled:
            token.cancel()
            state.metrics.cancelled.inc()

    watcher = asyncio.create_task(watch())
    try:
        return await state.pool.run(work)
    except Busy as exc:
        raise busy_problem(state, exc) from None
    except Cancelled:
        log.info("%s: the client hung up; the work stopped", request.url.path)
        raise Problem(
            499, "the client closed the request", kind="cancelled", title="Client Closed Request"
        ) from None
    finally:
        watcher.cancel()


def queue_problem() -> Problem:
    return Problem(
        503,
        "the job queue is unreachable; nothing was kept, retry in a moment",
        kind="busy",
        headers={"Retry-After": "5"},
    )


async def run_in_worker(
    state: AppState, request: Request, spec: dict, files: dict[str, bytes | Path], owner: str
) -> Record:
    """With a broker (STYLIZE_QUEUE_URL), a synchronous endpoint's work: a job for the
    workers, awaited; answers its result record, or raises its problem. When the client
    hangs up the API stops waiting (the job finishes and its result expires as any job's)."""
    try:
        job = await asyncio.to_thread(state.jobs.submit, spec, files, owner)
    except QueueUnavailable:
        raise queue_problem() from None
    delay = 0.01
    while True:
        found = await asyncio.to_thread(state.jobs.get, job.id, owner)
        if found is not None and found.state == "done":
            record = await asyncio.to_thread(state.store.get, "result", job.id, owner=owner)
            if record is not None:
                return record
        if found is not None and found.state == "failed":
            raise Problem.from_document(found.error or {})
        if found is None or found.state == "expired":  # only with a TTL shorter than the job
            raise Problem(500, f"job {job.id}'s result expired before it was answered")
        if await request.is_disconnected():
            state.metrics.cancelled.inc()
            raise Problem(
                499,
                "the client closed the request",
                kind="cancelled",
                title="Client Closed Request",
            )
        await asyncio.sleep(delay)
        delay = min(delay * 1.5, 0.2)


def busy_problem(state: AppState, exc: Busy) -> Problem:
    state.metrics.rejected.inc()
    return Problem(
        503,
        f"all {state.pool.workers} workers are busy and the queue is full; "
        f"retry in {exc.retry_after} s",
        kind="busy",
        headers={"Retry-After": str(exc.retry_after)},
    )
