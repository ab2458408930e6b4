"""Where the service keeps what it stores: uploaded motions, style codes, job results.

One small interface, :class:`Store` (service/storage/base.py). The embedded implementation
(:class:`service.storage.local.LocalStore`) keeps records in SQLite and blobs as
content-addressed files; a server database (PostgreSQL) for records and an object store
for blobs fit the same seven operations when one machine is not enough: one more module
and one more entry in STORES (chosen by the setting STYLIZE_STORE).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from service.storage.base import KINDS, Record, Store, StoreError
from service.storage.local import LocalStore

__all__ = ["KINDS", "STORES", "LocalStore", "Record", "Store", "StoreError", "open_store"]

# name -> a factory taking the data folder
STORES: dict[str, Callable[[Path], Store]] = {
    "local": LocalStore,
}


def open_store(data_dir: Path, kind: str = "local") -> Store:
    if kind not in STORES:
        raise ValueError(f"unknown store {kind!r}; known: {', '.join(STORES)}")
    return STORES[kind](data_dir)
