"""The embedded store: SQLite (WAL) for records, content-addressed files for blobs.

Layout under the data dir:
    store.sqlite3        records (kind, id, digest, size, created, expires, meta)
    blobs/ab/abcdef...   one file per distinct content, named by its sha256
    tmp/                 files being written and upload folders; anything left here at
                         the next start is junk
    lock                 held while a process has the store open (one process per data dir)

Why a crash at any moment loses nothing and leaves no half-written record: a blob is
written to tmp/, fsynced and renamed into place *before* the transaction that inserts the
record commits, so a committed record always points at a complete file. A crash in between
leaves an unreferenced blob (or a tmp file), which the next open sweeps away. Deleting
commits first and unlinks the blob afterwards, with the same leftover and the same sweep.

Records are per upload and per owner (tenant); records with the same bytes share one blob,
which goes when the last record using it does (the reference count is the records table).
Everything is private to the service's user: folders 700, files 600.
"""

from __future__ import annotations

import builtins
import fcntl
import hashlib
import json
import os
import shutil
import sqlite3
import threading
import time
import uuid
from pathlib import Path

from service.storage.base import KINDS, Record, Store, StoreError

SCHEMA = """
CREATE TABLE IF NOT EXISTS records (
    kind    TEXT NOT NULL,
    id      TEXT NOT NULL,
    digest  TEXT NOT NULL,
    size    INTEGER NOT NULL,
    created REAL NOT NULL,
    expires REAL,
    meta    TEXT NOT NULL,
    PRIMARY KEY (kind, id)
);
CREATE INDEX IF NOT EXISTS records_digest ON records (digest);
CREATE INDEX IF NOT EXISTS records_created ON records (kind, created);
"""
COLUMNS = "kind, id, digest, size, created, expires, meta, owner"


def private_dir(path: Path) -> Path:
    """A folder only the service's user can enter (made so if it already exists)."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


def write_private(path: Path, data: bytes) -> None:
    """Write a file readable by the service's user only, fsynced."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


class StoreLockedError(StoreError):
    pass


class LocalStore(Store):
    def __init__(self, data_dir: Path):
        self.root = Path(data_dir)
        self.blobs = self.root / "blobs"
        self.tmp = self.root / "tmp"
        for d in (self.root, self.blobs, self.tmp):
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
        # One connection, serialised by a lock: every statement is tiny, and it keeps the
        # blob-rename + insert and delete + unlink pairs atomic with respect to each other.
        self._mutex = threading.Lock()
        db_path = self.root / "store.sqlite3"
        if not db_path.exists():
            write_private(db_path, b"")  # sqlite gives its WAL files the database's mode
        self._db = sqlite3.connect(db_path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")  # a committed record survives power loss
        self._db.executescript(SCHEMA)
        columns = {row[1] for row in self._db.execute("PRAGMA table_info(records)")}
        if "owner" not in columns:  # a store from before tenants: all of it is the default's
            self._db.execute("ALTER TABLE records ADD COLUMN owner TEXT NOT NULL DEFAULT ''")
        self._db.execute("CREATE INDEX IF NOT EXISTS records_owner ON records (owner, kind)")
        self._sweep()

    # -- helpers -------------------------------------------------------------------------

    def _blob_path(self, digest: str) -> Path:
        return self.blobs / digest[:2] / digest

    @staticmethod
    def _record(row) -> Record:
        kind, id_, digest, size, created, expires, meta, owner = row
        return Record(kind, id_, digest, size, created, expires, json.loads(meta), owner)

    def _sweep(self) -> None:
        """Remove what a crash may have left: tmp files, upload folders (of requests that
        were in flight) and blobs no record points at."""
        for leftover in self.tmp.iterdir():
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                leftover.unlink(missing_ok=True)
        with self._mutex:
            used = {row[0] for row in self._db.execute("SELECT DISTINCT digest FROM records")}
            for blob in self.blobs.glob("*/*"):
                if blob.name not in used:
                    blob.unlink(missing_ok=True)

    @staticmethod
    def _check_kind(kind: str) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown record kind {kind!r}")

    # -- the interface -------------------------------------------------------------------

    def put(self, kind, data, meta, *, id=None, expires=None, owner="") -> Record:
        self._check_kind(kind)
        digest = hashlib.sha256(data).hexdigest()
        record_id = id or uuid.uuid4().hex
        final = self._blob_path(digest)
        tmp = self.tmp / f"{uuid.uuid4().hex}.part"
        try:
            if not final.exists():
                write_private(tmp, data)
            with self._mutex:
                row = self._db.execute(
                    f"SELECT {COLUMNS} FROM records WHERE kind = ? AND id = ?", (kind, record_id)
                ).fetchone()
                if row is not None:
                    return self._record(row)
                if tmp.exists():
                    private_dir(final.parent)
                    os.replace(tmp, final)
                    _fsync_dir(final.parent)
                elif not final.exists():  # deleted since we looked: write it now
                    private_dir(final.parent)
                    _write_atomic(final, data, self.tmp)
                record = Record(
                    kind, record_id, digest, len(data), time.time(), expires, meta, owner
                )
                self._db.execute(
                    f"INSERT INTO records ({COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        kind,
                        record_id,
                        digest,
                        len(data),
                        record.created,
                        expires,
                        json.dumps(meta),
                        owner,
                    ),
                )
                return record
        except OSError as exc:
            raise StoreError(f"could not store {kind}: {exc}") from exc
        finally:
            tmp.unlink(missing_ok=True)

    def get(self, kind, id, *, owner="") -> Record | None:
        with self._mutex:
            row = self._db.execute(
                f"SELECT {COLUMNS} FROM records WHERE kind = ? AND id = ? AND owner = ?",
                (kind, id, owner),
            ).fetchone()
        return self._record(row) if row else None

    def read(self, record: Record) -> bytes:
        try:
            return self._blob_path(record.digest).read_bytes()
        except OSError as exc:
            raise StoreError(f"blob of {record.kind} {record.id} unreadable: {exc}") from exc

    def list(self, kind, *, limit=100, offset=0, owner="") -> list[Record]:
        with self._mutex:
            rows = self._db.execute(
                f"SELECT {COLUMNS} FROM records WHERE kind = ? AND owner = ? "
                "ORDER BY created DESC, id LIMIT ? OFFSET ?",
                (kind, owner, limit, offset),
            ).fetchall()
        return [self._record(r) for r in rows]

    def count(self, kind, *, owner="") -> int:
        with self._mutex:
            return self._db.execute(
                "SELECT COUNT(*) FROM records WHERE kind = ? AND owner = ?", (kind, owner)
            ).fetchone()[0]

    def delete(self, kind, id, *, owner="") -> bool:
        with self._mutex:
            return self._delete_locked(kind, id, owner)

    def _delete_locked(self, kind, id, owner) -> bool:
        row = self._db.execute(
            "SELECT digest FROM records WHERE kind = ? AND id = ? AND owner = ?",
            (kind, id, owner),
        ).fetchone()
        if row is None:
            return False
        self._db.execute("DELETE FROM records WHERE kind = ? AND id = ?", (kind, id))
        still_used = self._db.execute(
            "SELECT 1 FROM records WHERE digest = ? LIMIT 1", (row[0],)
        ).fetchone()
        if not still_used:
            self._blob_path(row[0]).unlink(missing_ok=True)
        return True

    def purge_expired(self, now=None) -> int:
        now = time.time() if now is None else now
        with self._mutex:
            rows = self._db.execute(
                "SELECT kind, id, owner FROM records WHERE expires IS NOT NULL AND expires < ?",
                (now,),
            ).fetchall()
            for kind, id_, owner in rows:
                self._delete_locked(kind, id_, owner)
        return len(rows)

    def verify(self) -> builtins.list[str]:  # `list` in this class is the method
        """Problems found: records whose blob is missing or does not match its digest."""
        problems = []
        with self._mutex:
            rows = self._db.execute(f"SELECT {COLUMNS} FROM records").fetchall()
        for row in rows:
            record = self._record(row)
            path = self._blob_path(record.digest)
            if not path.exists():
                problems.append(f"{record.kind} {record.id}: blob missing")
            elif hashlib.sha256(path.read_bytes()).hexdigest() != record.digest:
                problems.append(f"{record.kind} {record.id}: blob does not match its digest")
        return problems

    def close(self) -> None:
        with self._mutex:
            self._db.close()
        self._lock_file.close()  # releases the flock


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomic(final: Path, data: bytes, tmp_dir: Path) -> None:
    tmp = tmp_dir / f"{uuid.uuid4().hex}.part"
    try:
        write_private(tmp, data)
        os.replace(tmp, final)
        _fsync_dir(final.parent)
    finally:
        tmp.unlink(missing_ok=True)
