"""`stylize worker`: run the jobs that API processes queue (STYLIZE_QUEUE_URL)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "worker",
        help="run queued jobs for API processes (scale-out: STYLIZE_QUEUE_URL)",
        description="Take jobs from the broker STYLIZE_QUEUE_URL names (redis://... or "
        "amqp://...) and run them: transfer jobs, and the POST /transfer and POST /style-code "
        "requests that API processes hand over. Uses the "
        "same settings as `stylize serve` (STYLIZE_DATABASE_URL, STYLIZE_BLOB_URL, "
        "STYLIZE_S3_ENDPOINT_URL, STYLIZE_MODEL_DIR, ...); STYLIZE_WORKERS jobs run at once. "
        "A job is acknowledged once its result is stored: a worker that dies leaves its "
        "jobs to the others. SIGTERM stops it; its running jobs go back to the queue.",
    )
    parser.add_argument(
        "--data-dir",
        default=None,
        help="this worker's own folder for the inputs of the jobs it runs "
        "(default $STYLIZE_DATA_DIR or ~/.local/share/stylize)",
    )
    parser.add_argument(
        "--log-level",
        default="info",
        choices=["critical", "error", "warning", "info", "debug"],
        help="the least severe log messages shown (default info)",
    )
    parser.set_defaults(func=work)


def work(args: argparse.Namespace) -> int:
    from service.settings import Settings

    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    os.umask(0o077)
    settings = Settings(**({"data_dir": args.data_dir} if args.data_dir else {}))
    if settings.queue_url is None:
        print(
            "stylize: error: `stylize worker` needs STYLIZE_QUEUE_URL (a broker URL)",
            file=sys.stderr,
        )
        return 2
    return run_worker(settings)


def run_worker(settings, stop: threading.Event | None = None, runner=None) -> int:
    """Serve the queue until SIGTERM / SIGINT (or `stop` is set). runner: what runs a job
    (service/jobs.py's Runner; default: the transfer on the models the settings name)."""
    import functools

    from service import job_kinds
    from service.app import load_engine
    from service.jobs import JobManager
    from service.metrics import Metrics
    from service.queue import JobQueue
    from service.storage import StoreError, store_for

    try:
        store = store_for(settings)
    except (StoreError, ValueError) as exc:
        print(f"stylize: error: {exc}", flush=True)
        return 2
    queue = JobQueue(settings.queue_url, settings.queue_heartbeat_seconds, settings.queue_name)
    stop = stop or threading.Event()
    try:
        jobs = JobManager(
            None,
            store,
            settings.job_result_ttl_seconds,
            settings.data_dir,
            settings.job_tombstone_seconds,
            queue=queue,
        )
        if runner is None:
            engine = load_engine(settings, store)
            runner = functools.partial(job_kinds.run, engine, Metrics())
        jobs.runner = runner
        queue.handler = jobs.execute
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: stop.set())
        worker = queue.worker(settings.workers)
        worker.start()
        queue.keep_alive(stop)
        print(
            f"stylize: worker ready ({settings.workers} threads) on "
            f"{settings.queue_url.rsplit('@', 1)[-1]}",
            flush=True,
        )
        stop.wait()
        print("stylize: worker stopping", flush=True)
        jobs.cancel_all()  # running jobs stop at their next stage and go back to the queue
        worker.stop(timeout=30_000)
    finally:
        queue.close()
        store.close()
    return 0
