"""The store: records in the database (service/db.py), blobs in a blob store
(service/storage/blobs.py). Embedded by default: SQLite and a folder in the data dir.

Layout under the data dir (embedded):
    store.sqlite3        records (kind, id, digest, size, created, expires, meta, owner),
                         jobs and API keys: the schema of service/db.py
    blobs/ab/abcdef...   one file per distinct content, named by its sha256
    tmp/                 files being written and upload folders; anything left here at
                         the next start is junk
    lock                 held while a process has the store open (one process per data dir)

With STYLIZE_DATABASE_URL=postgresql://... and STYLIZE_BLOB_URL=s3://... the same store
is shared by every API process and worker; the data dir then holds only tmp/ and the lock.

Why a crash at any moment loses nothing and leaves no half-written record: a blob is
written whole (a fsynced file renamed into place, or one S3 PUT) *before* the transaction
that inserts its record commits, so a committed record always points at a complete blob.
A crash in between leaves an unreferenced blob, which the next open sweeps away when the
blobs are the data dir's own (a shared bucket keeps it: it costs space, never a wrong
answer). Deleting commits first and removes the blob afterwards.

Records are per upload and per owner (tenant); records with the same bytes share one blob,
which goes when the last record using it does (the reference count is the records table).
Putting and deleting records of one digest are serialised: by a lock in this process on
SQLite, by a PostgreSQL advisory lock on the digest across processes, so a blob is never
removed under a record that another process has just made.
Everything is private to the service's user: folders 700, files 600.
"""

from __future__ import annotations

import builtins
import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import sqlalchemy as sa

from service.db import RECORDS, connect, redacted
from service.settings import sqlite_url
from service.storage.base import KINDS, Record, Store, StoreError
from service.storage.blobs import BlobError, open_blobs, private_dir, write_private

__all__ = ["LocalStore", "StoreLockedError", "private_dir", "write_private"]


class StoreLockedError(StoreError):
    pass


def blob_name(digest: str) -> str:
    return f"{digest[:2]}/{digest}"


def _is_digest(name: str) -> bool:
    return len(name) == 64 and all(c in "0123456789abcdef" for c in name)


class LocalStore(Store):
    def __init__(
        self,
        data_dir: Path,
        database_url: str | None = None,
        blob_url: str | None = None,
        s3_endpoint_url: str | None = None,
    ):
        self.root = Path(data_dir)
        self.tmp = self.root / "tmp"
        for d in (self.root, self.tmp):
            private_dir(d)
        lock_fd = os.open(self.root / "lock", os.O_RDWR | os.O_CREAT, 0o600)
        self._lock_file = os.fdopen(lock_fd, "a+")  # held until close()
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock_file.close()
            raise StoreLockedError(
                f"the data dir {self.root} is in use by another stylize process"
            ) from None
        url = database_url or sqlite_url(self.root)
        try:
            try:
                self.db = connect(url)
            except sa.exc.SQLAlchemyError as exc:
                raise StoreError(f"could not open the database {redacted(url)}: {exc}") from exc
            self.blobs = open_blobs(blob_url, self.root / "blobs", self.tmp, s3_endpoint_url)
        except BaseException:
            if hasattr(self, "db"):
                self.db.dispose()
            self._lock_file.close()
            raise
        self._table = RECORDS
        self._postgres = self.db.dialect.name == "postgresql"
        # SQLite: one writer at a time anyway; the lock keeps the blob write + insert and
        # the delete + unlink pairs atomic with respect to each other in this process.
        self._mutex = threading.Lock()
        self._sweep()

    # -- helpers -------------------------------------------------------------------------

    @staticmethod
    def _record(row) -> Record:
        kind, id_, digest, size, created, expires, meta, owner = row
        return Record(kind, id_, digest, size, created, expires, json.loads(meta), owner)

    def _select(self):
        t = self._table
        return sa.select(
            t.c.kind, t.c.id, t.c.digest, t.c.size, t.c.created, t.c.expires, t.c.meta, t.c.owner
        )

    @contextlib.contextmanager
    def _guard(self, digest: str) -> Iterator[sa.Connection]:
        """A connection holding the digest's lock (see the module's docstring)."""
        if not self._postgres:
            with self._mutex, self.db.connect() as conn:
                yield conn
            return
        key = int(digest[:15], 16)
        with self.db.connect() as conn:
            conn.execute(sa.text("SELECT pg_advisory_lock(:k)"), {"k": key})
            conn.commit()
            try:
                yield conn
            finally:
                conn.rollback()
                conn.execute(sa.text("SELECT pg_advisory_unlock(:k)"), {"k": key})
                conn.commit()

    def _sweep(self) -> None:
        """Remove what a crash may have left: tmp files, upload folders (of requests that
        were in flight) and, when the blobs are this data dir's own, blobs no record
        points at."""
        for leftover in self.tmp.iterdir():
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                leftover.unlink(missing_ok=True)
        if not self.blobs.private:
            return
        with self._mutex, self.db.connect() as conn:
            used = set(conn.execute(sa.select(self._table.c.digest).distinct()).scalars())
            for name in list(self.blobs.names()):
                digest = name.rpartition("/")[2]
                if _is_digest(digest) and digest not in used:
                    self.blobs.delete(name)

    @staticmethod
    def _check_kind(kind: str) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown record kind {kind!r}")

    def _fetch(self, conn, kind: str, id: str) -> Record | None:
        t = self._table
        row = conn.execute(self._select().where(t.c.kind == kind, t.c.id == id)).fetchone()
        return self._record(row) if row else None

    # -- the interface -------------------------------------------------------------------

    def put(self, kind, data, meta, *, id=None, expires=None, owner="") -> Record:
        self._check_kind(kind)
        digest = hashlib.sha256(data).hexdigest()
        record_id = id or uuid.uuid4().hex
        try:
            with self._guard(digest) as conn:
                with conn.begin():
                    existing = self._fetch(conn, kind, record_id)
                if existing is not None:
                    return existing
                name = blob_name(digest)
                if not self.blobs.exists(name):
                    self.blobs.put(name, data)
                record = Record(
                    kind, record_id, digest, len(data), time.time(), expires, meta, owner
                )
                try:
                    with conn.begin():
                        conn.execute(
                            sa.insert(self._table).values(
                                kind=kind,
                                id=record_id,
                                digest=digest,
                                size=len(data),
                                created=record.created,
                                expires=expires,
                                meta=json.dumps(meta),
                                owner=owner,
                            )
                        )
                except sa.exc.IntegrityError:
                    # Another process put the same id (a redelivered job's result) just now.
                    with conn.begin():
                        existing = self._fetch(conn, kind, record_id)
                    if existing is None:
                        raise
                    return existing
                return record
        except (OSError, BlobError, sa.exc.SQLAlchemyError) as exc:
            raise StoreError(f"could not store {kind}: {exc}") from exc

    def get(self, kind, id, *, owner="") -> Record | None:
        t = self._table
        try:
            with self.db.connect() as conn:
                row = conn.execute(
                    self._select().where(t.c.kind == kind, t.c.id == id, t.c.owner == owner)
                ).fetchone()
        except sa.exc.SQLAlchemyError as exc:
            raise StoreError(f"could not read {kind} {id}: {exc}") from exc
        return self._record(row) if row else None

    def read(self, record: Record) -> bytes:
        try:
            return self.blobs.get(blob_name(record.digest))
        except BlobError as exc:
            raise StoreError(f"blob of {record.kind} {record.id} unreadable: {exc}") from exc

    def list(self, kind, *, limit=100, offset=0, owner="") -> list[Record]:
        t = self._table
        query = (
            self._select()
            .where(t.c.kind == kind, t.c.owner == owner)
            .order_by(t.c.created.desc(), t.c.id)
            .limit(limit)
            .offset(offset)
        )
        with self.db.connect() as conn:
            rows = conn.execute(query).fetchall()
        return [self._record(r) for r in rows]

    def count(self, kind, *, owner="") -> int:
        t = self._table
        query = (
            sa.select(sa.func.count()).select_from(t).where(t.c.kind == kind, t.c.owner == owner)
        )
        with self.db.connect() as conn:
            return int(conn.execute(query).scalar_one())

    def delete(self, kind, id, *, owner="") -> bool:
        t = self._table
        where = (t.c.kind == kind, t.c.id == id, t.c.owner == owner)
        with self.db.connect() as conn:
            digest = conn.execute(sa.select(t.c.digest).where(*where)).scalar()
        if digest is None:
            return False
        with self._guard(digest) as conn:
            with conn.begin():
                if conn.execute(sa.delete(t).where(*where)).rowcount == 0:
                    return False  # deleted by someone else meanwhile
                still_used = conn.execute(
                    sa.select(t.c.id).where(t.c.digest == digest).limit(1)
                ).first()
            if still_used is None:  # after the commit: a record never points at nothing
                self.blobs.delete(blob_name(digest))
        return True

    def purge_expired(self, now=None) -> int:
        t = self._table
        now = time.time() if now is None else now
        with self.db.connect() as conn:
            rows = conn.execute(
                sa.select(t.c.kind, t.c.id, t.c.owner).where(
                    t.c.expires.is_not(None), t.c.expires < now
                )
            ).fetchall()
        return sum(self.delete(kind, id_, owner=owner) for kind, id_, owner in rows)

    def verify(self) -> builtins.list[str]:  # `list` in this class is the method
        """Problems found: records whose blob is missing or does not match its digest."""
        problems = []
        with self.db.connect() as conn:
            rows = conn.execute(self._select()).fetchall()
        for row in rows:
            record = self._record(row)
            try:
                data = self.blobs.get(blob_name(record.digest))
            except BlobError:
                problems.append(f"{record.kind} {record.id}: blob missing")
                continue
            if hashlib.sha256(data).hexdigest() != record.digest:
                problems.append(f"{record.kind} {record.id}: blob does not match its digest")
        return problems

    def close(self) -> None:
        with self._mutex:
            self.db.dispose()
        self._lock_file.close()  # releases the flock
