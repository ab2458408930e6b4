"""Where the service keeps what it stores: uploaded motions, style codes, job results.

One small interface, :class:`Store` (service/storage/base.py). Its implementation
(:class:`service.storage.local.LocalStore`) keeps records in the database (SQLite under
the data dir by default, PostgreSQL with STYLIZE_DATABASE_URL) and blobs in a blob store
(service/storage/blobs.py: the data dir's folder by default, a shared folder or an S3
bucket with STYLIZE_BLOB_URL). Another kind of store is one more module and one more entry
in STORES (chosen by the setting STYLIZE_STORE).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from service.storage.base import KINDS, Record, Store, StoreError
from service.storage.local import LocalStore

if TYPE_CHECKING:
    from service.settings import Settings

__all__ = [
    "KINDS",
    "STORES",
    "LocalStore",
    "Record",
    "Store",
    "StoreError",
    "open_store",
    "store_for",
]

# name -> a factory taking the data folder and the URLs (database, blobs, S3 endpoint)
STORES: dict[str, Callable[..., Store]] = {
    "local": LocalStore,
}


def open_store(
    data_dir: Path,
    kind: str = "local",
    *,
    database_url: str | None = None,
    blob_url: str | None = None,
    s3_endpoint_url: str | None = None,
) -> Store:
    if kind not in STORES:
        raise ValueError(f"unknown store {kind!r}; known: {', '.join(STORES)}")
    return STORES[kind](
        data_dir, database_url=database_url, blob_url=blob_url, s3_endpoint_url=s3_endpoint_url
    )


def store_for(settings: Settings) -> Store:
    """The store the settings name."""
    return open_store(
        settings.data_dir,
        settings.store,
        database_url=settings.database_url,
        blob_url=settings.blob_url,
        s3_endpoint_url=settings.s3_endpoint_url,
    )
