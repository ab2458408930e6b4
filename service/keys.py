"""API keys, one tenant each, stored hashed in keys.sqlite3 in the data dir.

A key is `sk_<id>_<secret>`: the id names the tenant (it owns the motions, style codes and
jobs made with the key), the secret is 256 random bits. Only the key's SHA-256 is stored.
A fast hash is the right one here: slow password hashes (scrypt, argon2) exist to make
guessing *low-entropy* secrets expensive, and nobody guesses 256 random bits at any speed;
a fast, unsalted hash also lets each request find its key by an index lookup in
microseconds, on the event loop, before any body is read.

`STYLIZE_API_KEY` keeps working: it is the one key of a single-tenant install (tenant "",
which also owns everything stored before tenants existed). With neither that nor any active
key here, the server is open and everything belongs to tenant "".

Its own SQLite file (not the store's) so `stylize keys` works while a server runs; the
server looks keys up per request, so a revoked key stops working at once.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import secrets
import sqlite3
import threading
import time
from pathlib import Path

from service.storage.local import private_dir, write_private

SCHEMA = """
CREATE TABLE IF NOT EXISTS keys (
    id      TEXT PRIMARY KEY,
    name    TEXT NOT NULL,
    hash    TEXT NOT NULL UNIQUE,
    created REAL NOT NULL,
    revoked REAL
);
"""
PREFIX = "sk_"


def _hash(key: str) -> str:
    return hashlib.sha256(key.encode("utf-8", "surrogatepass")).hexdigest()


class KeyRing:
    def __init__(self, data_dir: Path, single_key: str | None = None):
        self.path = Path(data_dir) / "keys.sqlite3"
        self.single_key = single_key or None
        self._db: sqlite3.Connection | None = None
        self._lock = threading.Lock()

    def _conn(self) -> sqlite3.Connection:
        if self._db is None:
            private_dir(self.path.parent)
            if not self.path.exists():
                write_private(self.path, b"")
            db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(SCHEMA)
            self._db = db
        return self._db

    def open(self) -> None:
        """Open (and create) the key file now: the server does it at start, so the first
        request's check on the event loop is an index lookup, not a file being set up."""
        with self._lock:
            self._conn()

    def required(self) -> bool:
        """Whether requests need a key: STYLIZE_API_KEY is set or a key is active."""
        if self.single_key:
            return True
        with self._lock:
            return (
                self._conn().execute("SELECT 1 FROM keys WHERE revoked IS NULL LIMIT 1").fetchone()
                is not None
            )

    def tenant(self, key: str) -> str | None:
        """The tenant a presented key belongs to, None if it is not a valid key."""
        if self.single_key and hmac.compare_digest(key.encode(), self.single_key.encode()):
            return ""
        if not key.startswith(PREFIX):
            return None
        with self._lock:
            row = (
                self._conn()
                .execute("SELECT id FROM keys WHERE hash = ? AND revoked IS NULL", (_hash(key),))
                .fetchone()
            )
        return row[0] if row else None

    def add(self, name: str) -> tuple[str, str]:
        """A new key: (its id, the key itself; shown once, never stored)."""
        key_id = "k" + secrets.token_hex(8)
        key = f"{PREFIX}{key_id}_{secrets.token_urlsafe(32)}"
        with self._lock:
            self._conn().execute(
                "INSERT INTO keys VALUES (?, ?, ?, ?, NULL)",
                (key_id, name, _hash(key), time.time()),
            )
        return key_id, key

    def list(self) -> list[dict]:
        with self._lock:
            rows = (
                self._conn()
                .execute("SELECT id, name, created, revoked FROM keys ORDER BY created")
                .fetchall()
            )
        return [dict(zip(("id", "name", "created", "revoked"), row, strict=True)) for row in rows]

    def revoke(self, key_id: str) -> bool:
        with self._lock:
            cursor = self._conn().execute(
                "UPDATE keys SET revoked = ? WHERE id = ? AND revoked IS NULL",
                (time.time(), key_id),
            )
        return cursor.rowcount > 0

    def close(self) -> None:
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None


# ----------------------------------------------------------------------------- the command


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "keys",
        help="manage API keys (one tenant each)",
        description="API keys of the server whose data dir is given (default $STYLIZE_DATA_DIR "
        "or ~/.local/share/stylize). Each key's motions, style codes and jobs are its own. "
        "Works while the server runs; a revoked key stops working at once.",
    )
    parser.add_argument("--data-dir", default=None, help="the server's data dir")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    add = actions.add_parser("add", help="create a key and print it (once)")
    add.add_argument("name", help="who the key is for (shown by `list`)")
    actions.add_parser("list", help="the keys: id, name, created, revoked")
    revoke = actions.add_parser("revoke", help="revoke a key by its id")
    revoke.add_argument("id", help="the key's id (from `list`)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from service.settings import Settings

    settings = Settings(**({"data_dir": args.data_dir} if args.data_dir else {}))
    ring = KeyRing(settings.data_dir)
    try:
        if args.action == "add":
            key_id, key = ring.add(args.name)
            print(f"id {key_id}; the key (shown only now, send it as X-API-Key):\n{key}")
        elif args.action == "list":
            for k in ring.list():
                created = time.strftime("%Y-%m-%d %H:%M", time.localtime(k["created"]))
                state = "revoked" if k["revoked"] else "active"
                print(f"{k['id']}\t{state}\t{created}\t{k['name']}")
        elif not ring.revoke(args.id):
            print(f"stylize: error: no active key with id {args.id!r}")
            return 2
        else:
            print(f"revoked {args.id}")
    finally:
        ring.close()
    return 0
