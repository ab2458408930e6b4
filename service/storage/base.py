"""The store interface: every stored thing is a *record* (kind, id, a few JSON facts) plus
one immutable *blob* of bytes, behind seven operations (put, get, read, list, delete,
purge_expired, count)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

KINDS = ("motion", "style_code", "result")


@dataclass(frozen=True)
class Record:
    kind: str
    id: str
    digest: str  # sha256 of the blob, hex
    size: int  # bytes
    created: float  # unix time
    expires: float | None = None  # unix time after which it may be purged
    meta: dict = field(default_factory=dict)
    owner: str = ""  # the tenant (API key) it belongs to; "" in a single-tenant install


class StoreError(RuntimeError):
    """The store itself failed (disk, database): a server fault, not the user's."""


class Store(ABC):
    @abstractmethod
    def put(
        self,
        kind: str,
        data: bytes,
        meta: dict,
        *,
        id: str | None = None,
        expires: float | None = None,
        owner: str = "",
    ) -> Record:
        """Store data atomically: afterwards the record and its blob both exist, or neither.

        id defaults to a fresh one: every upload is its own record with its own facts and
        owner (identical bytes may share one blob underneath). Putting an id that exists
        answers the existing record.
        """

    # Every lookup is scoped to an owner: another owner's record is "not there".
    @abstractmethod
    def get(self, kind: str, id: str, *, owner: str = "") -> Record | None: ...

    @abstractmethod
    def read(self, record: Record) -> bytes: ...

    @abstractmethod
    def list(
        self, kind: str, *, limit: int = 100, offset: int = 0, owner: str = ""
    ) -> list[Record]:
        """Newest first."""

    @abstractmethod
    def delete(self, kind: str, id: str, *, owner: str = "") -> bool:
        """False when there was no such record (of this owner)."""

    @abstractmethod
    def purge_expired(self, now: float | None = None) -> int: ...

    @abstractmethod
    def count(self, kind: str, *, owner: str = "") -> int: ...

    def close(self) -> None:  # noqa: B027 - optional for implementations
        pass
