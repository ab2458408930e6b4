"""The one schema (service/db.py) on SQLite and PostgreSQL, its migrations, and the
adoption of an embedded install from before it."""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading

import pytest
import sqlalchemy as sa

from service.db import HEAD_REVISION, METADATA, MIGRATIONS, connect
from service.jobs import JobManager
from service.keys import KeyRing
from service.settings import sqlite_url
from service.storage import open_store


@pytest.fixture(params=["sqlite", "postgres"])
def database_url(request, tmp_path):
    if request.param == "postgres":
        return request.getfixturevalue("postgres_url")
    return sqlite_url(tmp_path)


def test_the_migrated_schema_is_the_declared_one(database_url):
    engine = connect(database_url)
    try:
        inspector = sa.inspect(engine)
        for table in METADATA.sorted_tables:
            columns = {c["name"] for c in inspector.get_columns(table.name)}
            assert columns == {c.name for c in table.columns}, table.name
            indexes = {i["name"] for i in inspector.get_indexes(table.name)}
            assert {i.name for i in table.indexes} <= indexes, table.name
        with engine.connect() as conn:
            assert conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalar()
        connect(database_url).dispose()  # migrating again changes nothing
    finally:
        engine.dispose()


def test_a_database_at_the_newest_revision_is_not_handed_to_alembic(tmp_path, monkeypatch):
    from alembic import command
    from alembic.config import Config
    from alembic.script import ScriptDirectory

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    assert ScriptDirectory.from_config(config).get_heads() == [HEAD_REVISION]
    url = sqlite_url(tmp_path)
    upgrades: list[str] = []
    real_upgrade = command.upgrade
    monkeypatch.setattr(
        command, "upgrade", lambda config, to: upgrades.append(to) or real_upgrade(config, to)
    )
    connect(url).dispose()  # a new database: Alembic creates the schema
    connect(url).dispose()  # a restart: already at the head
    assert upgrades == ["head"]


def test_processes_starting_together_migrate_in_turn(postgres_url):
    errors: list[BaseException] = []

    def start() -> None:
        try:
            connect(postgres_url).dispose()
        except BaseException as exc:  # noqa: BLE001 - collected for the assert
            errors.append(exc)

    threads = [threading.Thread(target=start) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []


def test_an_install_from_before_the_schema_keeps_its_jobs_and_keys(tmp_path):
    old_jobs = sqlite3.connect(tmp_path / "jobs.sqlite3")
    old_jobs.executescript(
        "CREATE TABLE jobs (id TEXT PRIMARY KEY, owner TEXT NOT NULL, state TEXT NOT NULL, "
        "stage TEXT NOT NULL, error TEXT, created REAL NOT NULL, finished REAL, expires REAL, "
        "spec TEXT NOT NULL);"
    )
    old_jobs.execute(
        "INSERT INTO jobs VALUES ('jold', 'kA', 'queued', 'queued', NULL, 1.0, NULL, NULL, ?)",
        (json.dumps({"files": []}),),
    )
    old_jobs.commit()
    old_jobs.close()
    old_keys = sqlite3.connect(tmp_path / "keys.sqlite3")
    old_keys.executescript(
        "CREATE TABLE keys (id TEXT PRIMARY KEY, name TEXT NOT NULL, hash TEXT NOT NULL "
        "UNIQUE, created REAL NOT NULL, revoked REAL);"
    )
    key = "sk_kold_secret"  # a key made the old way, in keys.sqlite3
    old_keys.execute(
        "INSERT INTO keys VALUES ('kold', 'old', ?, 1.0, NULL)",
        (hashlib.sha256(key.encode()).hexdigest(),),
    )
    old_keys.commit()
    old_keys.close()

    store = open_store(tmp_path)
    try:
        jobs = JobManager(None, store, 3600, tmp_path)
        assert jobs.get("jold", "kA").state == "queued"
    finally:
        store.close()
    ring = KeyRing(tmp_path)
    try:
        assert ring.tenant(key) == "kold"
    finally:
        ring.close()
