"""The job queue between API processes and `stylize worker` processes: Dramatiq.

Why Dramatiq (and not Celery or RQ): one library speaks both brokers the settings name
(redis:// and amqp://, RQ is Redis only); a message is acknowledged only after its actor
returns, by default, on both brokers (Celery acknowledges on receipt unless told
otherwise); and a dead worker's messages come back by themselves: RabbitMQ redelivers
the unacknowledged messages of a connection that drops, and Dramatiq's Redis broker keeps
each worker's messages in its own set with a heartbeat, which another worker's
maintenance puts back on the queue once the heartbeat is older than
STYLIZE_QUEUE_HEARTBEAT_SECONDS (Celery on Redis waits for a visibility timeout that is
also the longest a job may run). Consumers (fetching, heartbeats) run on their own threads,
apart from the worker threads that run the jobs; on Redis a worker whose threads are all
busy fetches nothing, and fetching is what heartbeats, so `keep_alive` heartbeats on its
own thread too: a long job does not look dead.

A message carries only a job id: the job (its spec, state and result) is in the database
and its inputs in the blob store (service/jobs.py), so running a message twice is safe:
the worker that finds the job done, failed or its result stored does nothing more.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import dramatiq

log = logging.getLogger(__name__)

ACTOR_NAME = "stylize_job"
# The longest a job may run before the worker gives up on it (Dramatiq's TimeLimit).
TIME_LIMIT_MS = 3 * 3600 * 1000
# Retries of a message whose handler raised: only infrastructure faults (the database or
# the blob store unreachable) raise; a job that fails on its input is recorded as failed.
MAX_RETRIES = 20


def broker_for(url: str, heartbeat_seconds: float = 30.0) -> dramatiq.Broker:
    if url.startswith(("redis://", "rediss://", "unix://")):
        from dramatiq.brokers.redis import MAINTENANCE_SCALE, RedisBroker

        return RedisBroker(
            url=url,
            heartbeat_timeout=int(heartbeat_seconds * 1000),
            # Look for dead workers on every command: a few Redis operations, and the
            # redelivery after a worker dies then takes the heartbeat time, not minutes.
            maintenance_chance=MAINTENANCE_SCALE,
        )
    if url.startswith(("amqp://", "amqps://")):
        from dramatiq.brokers.rabbitmq import RabbitmqBroker

        # confirm_delivery: send() returns once RabbitMQ has the (persistent) message, so
        # a job answered 202 is in the broker.
        return RabbitmqBroker(url=url, confirm_delivery=True)
    raise ValueError(
        f"STYLIZE_QUEUE_URL {url.split('@')[-1]!r} is neither redis://... nor amqp://..."
    )


class JobQueue:
    """Send job ids (API) and run them (worker) through one broker."""

    def __init__(self, url: str, heartbeat_seconds: float = 30.0, name: str = "stylize-jobs"):
        self.broker = broker_for(url, heartbeat_seconds)
        self.name = name
        self.heartbeat_seconds = heartbeat_seconds
        self.handler: Callable[[str], None] | None = None
        self.actor = dramatiq.actor(
            actor_name=ACTOR_NAME,
            queue_name=name,
            broker=self.broker,
            time_limit=TIME_LIMIT_MS,
            max_retries=MAX_RETRIES,
            min_backoff=1000,
            max_backoff=60_000,
        )(self._handle)

    def _handle(self, job_id: str) -> None:
        if self.handler is None:
            raise RuntimeError("this process runs no jobs")
        self.handler(job_id)

    def send(self, job_id: str) -> None:
        self.actor.send(job_id)

    def worker(self, threads: int) -> dramatiq.Worker:
        # worker_timeout: an idle Redis consumer polls at most this far apart (ms), which is
        # the wait a job sent to idle workers sees (Dramatiq's default, 1000, adds ~0.5 s).
        worker = dramatiq.Worker(
            self.broker, queues={self.name}, worker_threads=threads, worker_timeout=100
        )
        # Take one message per thread: a worker holds no more jobs than it runs, so the
        # others go to idle workers (and fewer come back after a SIGKILL).
        worker.queue_prefetch = threads
        return worker

    def keep_alive(self, stop: threading.Event) -> threading.Thread:
        """Heartbeat until `stop` is set (Redis: see the module's docstring). Any broker
        command heartbeats; `qsize` changes nothing."""

        def beat() -> None:
            while not stop.wait(self.heartbeat_seconds / 4):
                try:
                    self.broker.do_qsize(self.name)  # type: ignore[attr-defined]
                except Exception:
                    log.warning("heartbeat to the broker failed", exc_info=True)

        thread = threading.Thread(target=beat, name="stylize-heartbeat", daemon=True)
        if type(self.broker).__name__ == "RedisBroker":
            thread.start()
        return thread

    def close(self) -> None:
        self.broker.close()
