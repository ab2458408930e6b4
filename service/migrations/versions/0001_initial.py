"""The schema of records, jobs and keys; adopts an embedded install from before it.

Before this revision the embedded install kept records in store.sqlite3 (without an owner
column before tenants), jobs in jobs.sqlite3 and keys in keys.sqlite3 beside it. On SQLite
this revision adds what such a store.sqlite3 lacks and copies the jobs and keys of the
files beside it, so an upgraded install keeps its queued jobs and its API keys.

Revision ID: 0001
Revises:
"""

from pathlib import Path

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    from service.db import JOBS, KEYS, RECORDS

    bind = op.get_bind()
    inspector = sa.inspect(bind)
    tables = set(inspector.get_table_names())
    if "records" in tables:  # an embedded store from before this schema
        columns = {c["name"] for c in inspector.get_columns("records")}
        if "owner" not in columns:  # from before tenants: all of it is the default tenant's
            op.add_column("records", sa.Column("owner", sa.Text, nullable=False, server_default=""))
        indexes = {i["name"] for i in inspector.get_indexes("records")}
        for index in RECORDS.indexes:
            if index.name not in indexes:
                index.create(bind)
    else:
        RECORDS.create(bind)
    JOBS.create(bind, checkfirst=True)
    KEYS.create(bind, checkfirst=True)
    if bind.dialect.name == "sqlite":
        _adopt_embedded_files(bind)


def _adopt_embedded_files(bind) -> None:
    import sqlite3

    from service.db import JOBS, KEYS

    database = bind.engine.url.database
    if not database or database == ":memory:":
        return
    folder = Path(database).parent
    for name, table in (("jobs.sqlite3", JOBS), ("keys.sqlite3", KEYS)):
        old = folder / name
        if not old.exists():
            continue
        names = [c.name for c in table.columns if c.name not in ("progress", "attempts", "worker")]
        source = sqlite3.connect(old)
        try:
            found = source.execute(
                "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (table.name,)
            ).fetchone()
            rows = source.execute(f"SELECT {', '.join(names)} FROM {table.name}").fetchall()
        except sqlite3.DatabaseError:
            continue  # not a database of ours: leave it alone
        finally:
            source.close()
        if found and rows:
            bind.execute(
                sa.insert(table).prefix_with("OR IGNORE"),
                [dict(zip(names, row, strict=True)) for row in rows],
            )


def downgrade() -> None:
    op.drop_table("keys")
    op.drop_table("jobs")
    op.drop_table("records")
