"""API keys, one tenant each, stored hashed in the database's `keys` table (service/db.py).

A key is `sk_<id>_<secret>`: the id names the tenant (it owns the motions, style codes and
jobs made with the key), the secret is 256 random bits. Only the key's SHA-256 is stored.
A fast hash is the right one here: slow password hashes (scrypt, argon2) exist to make
guessing *low-entropy* secrets expensive, and nobody guesses 256 random bits at any speed;
a fast, unsalted hash also lets each request find its key by an index lookup in
microseconds, on the event loop, before any body is read.

`STYLIZE_API_KEY` keeps working: it is the one key of a single-tenant install (tenant "",
which also owns everything stored before tenants existed).

Auth fails closed. Requests need a key once the install has keys: STYLIZE_API_KEY is set,
or the `keys` table holds any key, active *or revoked*. Revoking the last key therefore
leaves the server closed (every call but the open paths answers 401) rather than open; and
a process that has seen a key remembers it until it restarts, so no later state of the
table (emptied by hand, a restore) opens a running server. The server is open only where
no key was ever made, or after `stylize keys reopen --yes` deliberately deleted the records
of keys that were all revoked (the API processes then open at their next start).

`stylize keys` opens the database without the data dir's lock, so it works while a server
runs (and, with STYLIZE_DATABASE_URL, from any machine for all API processes); the server
looks keys up per request, so a revoked key stops working at once.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import logging
import secrets
import threading
import time
from pathlib import Path

import sqlalchemy as sa

from service.db import KEYS, connect
from service.settings import EMPTY_KEY, sqlite_url

PREFIX = "sk_"
NO_ACTIVE_KEY = (
    "no active API key is left: the server stays closed (every API call answers 401) until "
    "`stylize keys add NAME` makes one; `stylize keys reopen --yes` opens it to requests "
    "without a key instead"
)


class EmptyKeyError(ValueError):
    """STYLIZE_API_KEY set to nothing: a mistake, never a way to turn auth off."""


def _hash(key: str) -> str:
    return hashlib.sha256(key.encode("utf-8", "surrogatepass")).hexdigest()


class KeyRing:
    def __init__(
        self, data_dir: Path, single_key: str | None = None, database_url: str | None = None
    ):
        if single_key is not None and not single_key.strip():
            raise EmptyKeyError(EMPTY_KEY)
        self.url = database_url or sqlite_url(Path(data_dir))
        self.single_key = single_key
        self._db: sa.Engine | None = None
        self._lock = threading.Lock()
        # Set once requests were seen to need a key: it stays so for this process's life.
        self._closed = single_key is not None

    def _conn(self) -> sa.Engine:
        with self._lock:
            if self._db is None:
                self._db = connect(self.url)
            return self._db

    def open(self) -> None:
        """Connect (and create the schema) now: the server does it at start, so the first
        request's check on the event loop is an index lookup, not a database being set up;
        and a server that starts with keys stays closed until it ends (required)."""
        self._conn()
        self.required()

    def required(self) -> bool:
        """Whether requests need a key: STYLIZE_API_KEY is set, or the table holds a key,
        active or revoked (see the module). Once True, True until this process ends."""
        if self._closed:
            return True
        with self._conn().connect() as conn:
            if conn.execute(sa.select(KEYS.c.id).limit(1)).first() is not None:
                self._closed = True
        return self._closed

    def state(self) -> tuple[int, str]:
        """(a logging level, one line) on what requests need, for the start-up log."""
        active = self.active()
        with self._conn().connect() as conn:
            stored = conn.execute(sa.select(sa.func.count()).select_from(KEYS)).scalar_one()
        if self.single_key is not None:
            return logging.INFO, f"API keys required: STYLIZE_API_KEY and {active} tenant key(s)"
        if active:
            return logging.INFO, f"API keys required: {active} active tenant key(s)"
        if stored:
            return logging.WARNING, "API keys required, and " + NO_ACTIVE_KEY
        return logging.WARNING, (
            "no API key configured: the server is open to every request "
            "(STYLIZE_API_KEY or `stylize keys add NAME` closes it)"
        )

    def active(self) -> int:
        """How many keys are not revoked."""
        with self._conn().connect() as conn:
            query = sa.select(sa.func.count()).select_from(KEYS).where(KEYS.c.revoked.is_(None))
            return int(conn.execute(query).scalar_one())

    def tenant(self, key: str) -> str | None:
        """The tenant a presented key belongs to, None if it is not a valid key."""
        if self.single_key and hmac.compare_digest(key.encode(), self.single_key.encode()):
            return ""
        if not key.startswith(PREFIX):
            return None
        query = sa.select(KEYS.c.id).where(KEYS.c.hash == _hash(key), KEYS.c.revoked.is_(None))
        with self._conn().connect() as conn:
            return conn.execute(query).scalar()

    def add(self, name: str) -> tuple[str, str]:
        """A new key: (its id, the key itself; shown once, never stored)."""
        key_id = "k" + secrets.token_hex(8)
        key = f"{PREFIX}{key_id}_{secrets.token_urlsafe(32)}"
        with self._conn().begin() as conn:
            conn.execute(
                sa.insert(KEYS).values(id=key_id, name=name, hash=_hash(key), created=time.time())
            )
        return key_id, key

    def hash_of(self, key_id: str) -> str | None:
        """What is stored of a key: its hash."""
        with self._conn().connect() as conn:
            return conn.execute(sa.select(KEYS.c.hash).where(KEYS.c.id == key_id)).scalar()

    def list(self) -> list[dict]:
        query = sa.select(KEYS.c.id, KEYS.c.name, KEYS.c.created, KEYS.c.revoked).order_by(
            KEYS.c.created
        )
        with self._conn().connect() as conn:
            rows = conn.execute(query).fetchall()
        return [dict(zip(("id", "name", "created", "revoked"), row, strict=True)) for row in rows]

    def revoke(self, key_id: str) -> bool:
        with self._conn().begin() as conn:
            result = conn.execute(
                sa.update(KEYS)
                .where(KEYS.c.id == key_id, KEYS.c.revoked.is_(None))
                .values(revoked=time.time())
            )
        return result.rowcount > 0

    def reopen(self) -> int:
        """Delete the records of the keys, which must all be revoked, so that a server
        without STYLIZE_API_KEY answers requests without a key from its next start. The
        number of records deleted; ValueError while a key is active."""
        with self._conn().begin() as conn:
            active = conn.execute(
                sa.select(sa.func.count()).select_from(KEYS).where(KEYS.c.revoked.is_(None))
            ).scalar_one()
            if active:
                raise ValueError(
                    f"{active} key(s) still active: revoke them first (`stylize keys list`)"
                )
            return conn.execute(sa.delete(KEYS)).rowcount

    def close(self) -> None:
        with self._lock:
            if self._db is not None:
                self._db.dispose()
                self._db = None


# ----------------------------------------------------------------------------- the command


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "keys",
        help="manage API keys (one tenant each)",
        description="API keys of the server whose data dir is given (default $STYLIZE_DATA_DIR "
        "or ~/.local/share/stylize), or of the database STYLIZE_DATABASE_URL names. Each "
        "key's motions, style codes and jobs are its own. Works while the server "
        "runs; a revoked key stops working at once.",
    )
    data_dir_help = "the server's data dir"
    parser.add_argument("--data-dir", default=None, help=data_dir_help)
    # --data-dir after the action too (`keys add NAME --data-dir DIR`); SUPPRESS keeps a
    # value given before the action when none is given after it
    after = argparse.ArgumentParser(add_help=False)
    after.add_argument("--data-dir", default=argparse.SUPPRESS, help=data_dir_help)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    add = actions.add_parser("add", help="create a key and print it (once)", parents=[after])
    add.add_argument("name", help="who the key is for (shown by `list`)")
    actions.add_parser("list", help="the keys: id, name, created, revoked", parents=[after])
    revoke = actions.add_parser("revoke", help="revoke a key by its id", parents=[after])
    revoke.add_argument("id", help="the key's id (from `list`)")
    reopen = actions.add_parser(
        "reopen",
        parents=[after],
        help="open the server to requests without a key again (every key must be revoked)",
        description="Delete the records of every key (all must be revoked). API processes "
        "without STYLIZE_API_KEY then answer requests without a key from their next start; "
        "running ones stay closed until restarted.",
    )
    reopen.add_argument("--yes", action="store_true", help="really do it")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from service.settings import Settings

    settings = Settings(**({"data_dir": args.data_dir} if args.data_dir else {}))
    ring = KeyRing(settings.data_dir, database_url=settings.database_url)
    try:
        if args.action == "add":
            key_id, key = ring.add(args.name)
            print(f"id {key_id}; the key (shown only now, send it as X-API-Key):\n{key}")
        elif args.action == "list":
            for k in ring.list():
                created = time.strftime("%Y-%m-%d %H:%M", time.localtime(k["created"]))
                state = "revoked" if k["revoked"] else "active"
                print(f"{k['id']}\t{state}\t{created}\t{k['name']}")
        elif args.action == "reopen":
            if not args.yes:
                print("stylize: error: `reopen` opens the server to anyone; add --yes to do it")
                return 2
            try:
                deleted = ring.reopen()
            except ValueError as exc:
                print(f"stylize: error: {exc}")
                return 2
            print(
                f"deleted {deleted} revoked key record(s): API processes without "
                "STYLIZE_API_KEY answer requests without a key from their next start"
            )
        elif not ring.revoke(args.id):
            print(f"stylize: error: no active key with id {args.id!r}")
            return 2
        else:
            print(f"revoked {args.id}")
            if ring.active() == 0:
                print(f"stylize: {NO_ACTIVE_KEY}")
    finally:
        ring.close()
    return 0
