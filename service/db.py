"""The one database: records (the store's), jobs and API keys, through SQLAlchemy 2.

The URL is the setting STYLIZE_DATABASE_URL: SQLite under the data dir by default (the
embedded install), or PostgreSQL (`postgresql://user@host/db`, driven by psycopg 3) when
several API processes and workers share it. The schema is the same for both engines
(`METADATA` below) and is brought up to date by the Alembic migrations in
service/migrations/ when a process opens the database; on PostgreSQL an advisory lock
makes processes starting together migrate one after another.
"""

from __future__ import annotations

from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import Engine

METADATA = sa.MetaData()

RECORDS = sa.Table(
    "records",
    METADATA,
    sa.Column("kind", sa.Text, primary_key=True),
    sa.Column("id", sa.Text, primary_key=True),
    sa.Column("digest", sa.Text, nullable=False),
    sa.Column("size", sa.BigInteger, nullable=False),
    sa.Column("created", sa.Double, nullable=False),
    sa.Column("expires", sa.Double),
    sa.Column("meta", sa.Text, nullable=False),
    sa.Column("owner", sa.Text, nullable=False, server_default=""),
    sa.Index("records_digest", "digest"),
    sa.Index("records_created", "kind", "created"),
    sa.Index("records_owner", "owner", "kind"),
)

JOBS = sa.Table(
    "jobs",
    METADATA,
    sa.Column("id", sa.Text, primary_key=True),
    sa.Column("owner", sa.Text, nullable=False),
    sa.Column("state", sa.Text, nullable=False),
    sa.Column("stage", sa.Text, nullable=False),
    sa.Column("error", sa.Text),
    sa.Column("created", sa.Double, nullable=False),
    sa.Column("finished", sa.Double),
    sa.Column("expires", sa.Double),
    sa.Column("spec", sa.Text, nullable=False),
    sa.Column("progress", sa.Double, nullable=False, server_default="0"),
    # Times a worker started it: more than 1 after a redelivery or a restart.
    sa.Column("attempts", sa.Integer, nullable=False, server_default="0"),
    # The worker (host:pid) that started it last; None for a job run in the API process.
    sa.Column("worker", sa.Text),
    sa.Index("jobs_state", "state", "created"),
)

KEYS = sa.Table(
    "keys",
    METADATA,
    sa.Column("id", sa.Text, primary_key=True),
    sa.Column("name", sa.Text, nullable=False),
    sa.Column("hash", sa.Text, nullable=False, unique=True),
    sa.Column("created", sa.Double, nullable=False),
    sa.Column("revoked", sa.Double),
)

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
# The newest revision in service/migrations/versions (tests/service/test_db.py checks it):
# a database already there is not handed to Alembic, which takes 0.15-0.2 s of CPU to import.
HEAD_REVISION = "0001"
MIGRATE_LOCK = 0x5A17_0013  # the PostgreSQL advisory lock held while migrating


def sqlalchemy_url(url: str) -> str:
    """postgresql:// means psycopg 3 here (SQLAlchemy's own default is psycopg2)."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


def redacted(url: str) -> str:
    """The URL without its password, for messages."""
    return sa.make_url(sqlalchemy_url(url)).render_as_string(hide_password=True)


def connect(url: str) -> Engine:
    """An engine for the URL, its database migrated to the newest schema. The caller
    disposes of it (`engine.dispose()`) when done."""
    engine = _create(url)
    try:
        migrate(engine)
    except BaseException:
        engine.dispose()
        raise
    return engine


def _create(url: str) -> Engine:
    target = sa.make_url(sqlalchemy_url(url))
    if target.get_backend_name() == "sqlite":
        if target.database and target.database != ":memory:":
            _private_file(Path(target.database))
        engine = sa.create_engine(target, connect_args={"timeout": 30})

        @sa.event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn, _record) -> None:
            dbapi_conn.isolation_level = None  # SQLAlchemy emits BEGIN itself (below)
            cursor = dbapi_conn.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA synchronous=FULL")  # a commit survives power loss
            cursor.close()

        @sa.event.listens_for(engine, "begin")
        def _begin(conn) -> None:
            # IMMEDIATE: take the write lock at BEGIN, so two writers wait for each other
            # instead of one failing when its read turns into a write.
            conn.exec_driver_sql("BEGIN IMMEDIATE")

        return engine
    if target.get_backend_name() != "postgresql":
        raise ValueError(
            f"STYLIZE_DATABASE_URL: {redacted(url)} is neither sqlite:/// nor postgresql://"
        )
    return sa.create_engine(target, pool_pre_ping=True, pool_size=8, max_overflow=8)


def _private_file(path: Path) -> None:
    """SQLite gives its WAL files the database file's mode: create it 600."""
    import os

    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not path.exists():
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600))


def migrate(engine: Engine) -> None:
    """Bring the database to the newest revision (service/migrations/versions)."""
    if _revisions(engine) == [HEAD_REVISION]:
        return  # the usual restart: nothing to do (if another process migrates meanwhile,
        # it migrates to this same head)
    from alembic import command
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    with engine.begin() as conn:
        if engine.dialect.name == "postgresql":
            conn.execute(sa.text("SELECT pg_advisory_xact_lock(:k)"), {"k": MIGRATE_LOCK})
        config.attributes["connection"] = conn
        command.upgrade(config, "head")


def _revisions(engine: Engine) -> list[str]:
    """The revisions Alembic has recorded in the database; none in a new one."""
    with engine.connect() as conn:
        if not sa.inspect(conn).has_table("alembic_version"):
            return []
        return list(conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalars())
