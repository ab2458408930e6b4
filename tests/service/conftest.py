"""The servers the scale-out tests talk to, for real: PostgreSQL, Redis, RabbitMQ on this
machine (scripts/test.sh starts any that is not running) and an S3-compatible server
(moto's server mode, started here on loopback). A server that is not there fails the test
that needs it, with how to start it; nothing is skipped.

Each test gets its own PostgreSQL database (dropped afterwards), its own bucket and its
own broker queue name, so tests do not see each other's data.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import uuid
from urllib.parse import urlsplit

import pytest

POSTGRES = os.environ.get("STYLIZE_TEST_POSTGRES", "postgresql://postgres@127.0.0.1:5432/postgres")
REDIS = os.environ.get("STYLIZE_TEST_REDIS", "redis://127.0.0.1:6379/0")
AMQP = os.environ.get("STYLIZE_TEST_AMQP", "amqp://guest:guest@127.0.0.1:5672/")
S3_ENV = {
    "AWS_ACCESS_KEY_ID": "stylize-test",
    "AWS_SECRET_ACCESS_KEY": "stylize-test-secret",
    "AWS_DEFAULT_REGION": "us-east-1",
}


def require_server(url: str, what: str) -> None:
    """Fail (not skip) when nothing listens where the URL points."""
    parts = urlsplit(url)
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=3).close()
    except OSError as exc:
        pytest.fail(
            f"{what} is not running at {parts.hostname}:{parts.port} ({exc}); "
            "./scripts/start-servers.sh starts it"
        )


@pytest.fixture
def postgres_url():
    """A fresh, empty database on the PostgreSQL server; dropped after the test."""
    import psycopg

    require_server(POSTGRES, "PostgreSQL")
    name = "stylize_test_" + uuid.uuid4().hex[:12]
    with psycopg.connect(POSTGRES, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    yield POSTGRES.rsplit("/", 1)[0] + "/" + name
    with psycopg.connect(POSTGRES, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def s3_endpoint():
    """An S3-compatible server on loopback (moto's server mode), for the whole session."""
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, **S3_ENV},
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 30
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if proc.poll() is not None or time.time() > deadline:
                proc.kill()
                pytest.fail("the S3-compatible test server (moto) did not start")
            time.sleep(0.1)
    yield url
    proc.terminate()
    proc.wait(timeout=10)


@pytest.fixture
def s3_blob_url(s3_endpoint, monkeypatch):
    """A fresh bucket on the S3 test server: its s3:// URL (with a prefix)."""
    import boto3

    for key, value in S3_ENV.items():
        monkeypatch.setenv(key, value)
    bucket = "stylize-test-" + uuid.uuid4().hex[:12]
    boto3.client("s3", endpoint_url=s3_endpoint).create_bucket(Bucket=bucket)
    return f"s3://{bucket}/blobs"


@pytest.fixture
def redis_url():
    require_server(REDIS, "Redis")
    return REDIS


@pytest.fixture
def amqp_url():
    require_server(AMQP, "RabbitMQ")
    return AMQP


@pytest.fixture
def queue_name():
    return "stylize-test-" + uuid.uuid4().hex[:12]


BACKENDS = ["sqlite+folder", "postgres+s3", "postgres+folder", "sqlite+s3"]


@pytest.fixture(params=BACKENDS)
def backend(request, tmp_path) -> dict:
    """open_store's URLs for one database x blob store combination: the storage suite
    runs once per backend."""
    database, blobs = request.param.split("+")
    urls: dict = {}
    if database == "postgres":
        urls["database_url"] = request.getfixturevalue("postgres_url")
    if blobs == "s3":
        urls["blob_url"] = request.getfixturevalue("s3_blob_url")
        urls["s3_endpoint_url"] = request.getfixturevalue("s3_endpoint")
    elif database == "postgres":  # a shared folder, as on a network file system
        urls["blob_url"] = str(tmp_path / "shared-blobs")
    return urls
