"""Where blobs live: a folder (the embedded default) or an S3-compatible bucket.

A blob is immutable bytes under a name ("ab/abcdef..." for a record's content, named by
its sha256; "jobs/ID/FILE" for a queued job's inputs). Both stores write a blob whole or
not at all: the folder by writing a temporary file, fsyncing and renaming it; S3 because
a PUT is atomic. The URL is the setting STYLIZE_BLOB_URL: a path, file:///path, or
s3://BUCKET/PREFIX (STYLIZE_S3_ENDPOINT_URL for MinIO and other S3-compatible servers;
credentials from the standard AWS_* variables).
"""

from __future__ import annotations

import os
import shutil
import uuid
from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path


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


class BlobError(RuntimeError):
    """The blob store failed (disk, network): a server fault."""


class BlobStore(ABC):
    #: whether only this process uses it (the embedded folder), so unreferenced blobs
    #: found at start are leftovers of a crash and may be swept
    private = False

    @abstractmethod
    def put(self, name: str, data: bytes) -> None: ...

    @abstractmethod
    def put_file(self, name: str, path: Path) -> None:
        """Store a file's content (the file itself stays where it is)."""

    @abstractmethod
    def get(self, name: str) -> bytes: ...

    @abstractmethod
    def get_file(self, name: str, path: Path) -> None:
        """Write a blob to a local file."""

    @abstractmethod
    def exists(self, name: str) -> bool: ...

    @abstractmethod
    def delete(self, name: str) -> None:
        """Remove a blob; no error when it is not there."""

    @abstractmethod
    def names(self, prefix: str = "") -> Iterator[str]: ...


class FolderBlobs(BlobStore):
    def __init__(self, root: Path, tmp: Path, private: bool = False):
        self.root = private_dir(Path(root))
        self.tmp = private_dir(Path(tmp))
        self.private = private

    def path(self, name: str) -> Path:
        path = (self.root / name).resolve()
        if self.root.resolve() not in path.parents:
            raise ValueError(f"blob name {name!r} leaves the blob folder")
        return path

    def _place(self, name: str, write) -> None:
        final = self.path(name)
        tmp = self.tmp / f"{uuid.uuid4().hex}.part"
        try:
            write(tmp)
            private_dir(final.parent)
            os.replace(tmp, final)
            fsync_dir(final.parent)
        except OSError as exc:
            raise BlobError(f"could not write blob {name}: {exc}") from exc
        finally:
            tmp.unlink(missing_ok=True)

    def put(self, name: str, data: bytes) -> None:
        self._place(name, lambda tmp: write_private(tmp, data))

    def put_file(self, name: str, path: Path) -> None:
        def copy(tmp: Path) -> None:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "wb") as out, open(path, "rb") as src:
                shutil.copyfileobj(src, out, 1 << 20)
                out.flush()
                os.fsync(out.fileno())

        self._place(name, copy)

    def get(self, name: str) -> bytes:
        try:
            return self.path(name).read_bytes()
        except OSError as exc:
            raise BlobError(f"blob {name} unreadable: {exc}") from exc

    def get_file(self, name: str, path: Path) -> None:
        try:
            shutil.copyfile(self.path(name), path)
        except OSError as exc:
            raise BlobError(f"blob {name} unreadable: {exc}") from exc

    def exists(self, name: str) -> bool:
        return self.path(name).is_file()

    def delete(self, name: str) -> None:
        path = self.path(name)
        path.unlink(missing_ok=True)
        parent = path.parent
        if parent != self.root and parent.name.startswith("j"):  # a job's input folder
            try:
                parent.rmdir()
            except OSError:
                pass  # not empty yet

    def names(self, prefix: str = "") -> Iterator[str]:
        for path in self.root.rglob("*"):
            if path.is_file() and ".tmp" not in path.relative_to(self.root).parts:
                name = path.relative_to(self.root).as_posix()
                if name.startswith(prefix):
                    yield name


class S3Blobs(BlobStore):
    def __init__(self, bucket: str, prefix: str = "", endpoint_url: str | None = None):
        import boto3
        from botocore.config import Config

        self.bucket = bucket
        self.prefix = prefix.strip("/") + "/" if prefix.strip("/") else ""
        self.client = boto3.client(
            "s3",
            endpoint_url=endpoint_url or None,
            # Path-style URLs (endpoint/bucket/key) for S3-compatible servers: MinIO and
            # others do not serve bucket names as host names.
            config=Config(
                retries={"max_attempts": 5, "mode": "standard"},
                s3={"addressing_style": "path" if endpoint_url else "auto"},
            ),
        )

    def _key(self, name: str) -> str:
        return self.prefix + name

    def _fail(self, what: str, name: str, exc: Exception) -> BlobError:
        return BlobError(f"could not {what} blob {name} in s3://{self.bucket}: {exc}")

    def put(self, name: str, data: bytes) -> None:
        try:
            self.client.put_object(Bucket=self.bucket, Key=self._key(name), Body=data)
        except Exception as exc:
            raise self._fail("write", name, exc) from exc

    def put_file(self, name: str, path: Path) -> None:
        try:
            self.client.upload_file(str(path), self.bucket, self._key(name))
        except Exception as exc:
            raise self._fail("write", name, exc) from exc

    def get(self, name: str) -> bytes:
        try:
            return self.client.get_object(Bucket=self.bucket, Key=self._key(name))["Body"].read()
        except Exception as exc:
            raise self._fail("read", name, exc) from exc

    def get_file(self, name: str, path: Path) -> None:
        try:
            self.client.download_file(self.bucket, self._key(name), str(path))
        except Exception as exc:
            raise self._fail("read", name, exc) from exc

    def exists(self, name: str) -> bool:
        from botocore.exceptions import ClientError

        try:
            self.client.head_object(Bucket=self.bucket, Key=self._key(name))
            return True
        except ClientError as exc:
            if exc.response.get("Error", {}).get("Code") in ("404", "NoSuchKey", "NotFound"):
                return False
            raise self._fail("look up", name, exc) from exc

    def delete(self, name: str) -> None:
        try:
            self.client.delete_object(Bucket=self.bucket, Key=self._key(name))
        except Exception as exc:
            raise self._fail("delete", name, exc) from exc

    def names(self, prefix: str = "") -> Iterator[str]:
        pages = self.client.get_paginator("list_objects_v2").paginate(
            Bucket=self.bucket, Prefix=self._key(prefix)
        )
        for page in pages:
            for item in page.get("Contents", []):
                yield item["Key"][len(self.prefix) :]


def open_blobs(
    url: str | None, default_root: Path, tmp: Path, endpoint_url: str | None = None
) -> BlobStore:
    """The blob store a URL names; None: the data dir's own folder (private to it)."""
    if url is None:
        return FolderBlobs(default_root, tmp, private=True)
    if url.startswith("s3://"):
        bucket, _, prefix = url[len("s3://") :].partition("/")
        if not bucket:
            raise ValueError(f"STYLIZE_BLOB_URL {url!r} names no bucket (s3://BUCKET/PREFIX)")
        return S3Blobs(bucket, prefix, endpoint_url)
    if "://" in url and not url.startswith("file://"):
        raise ValueError(f"STYLIZE_BLOB_URL {url!r} is neither a folder nor s3://BUCKET/PREFIX")
    root = Path(url.removeprefix("file://"))
    return FolderBlobs(root, root / ".tmp")  # the same file system: renames stay atomic


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
