"""Uploaded files: checked by content, copied under server-chosen names, never client paths.

The copying and the zip check run on a thread, not the event loop: a 90 MB copy or a zip
with 300k entries takes seconds, and /healthz must not wait for them.
"""

from __future__ import annotations

import asyncio
import re
import shutil
import tempfile
import unicodedata
from pathlib import Path

from fastapi import Request, UploadFile

from service.problems import Problem
from service.sniff import DESCRIPTIONS, VIDEO_FORMATS, sniff

CHUNK = 1 << 20
SNIFF_BYTES = 64


def _wrong_type(field: str, got: str, wanted: str, hint: str = "") -> Problem:
    return Problem(
        415,
        f"'{field}' should be {wanted} but its content is {DESCRIPTIONS[got]}" + hint,
        kind="wrong-file-type",
        field=field,
    )


def _hint(got: str) -> str:
    if got == "video":
        return "; send videos in the 'video' field"
    if got == "bvh":
        return "; send BVH files in the 'bvh' (content) or 'style_bvh' (style) field"
    return ""


async def read_bvh(upload: UploadFile, field: str) -> bytes:
    """The bytes of an uploaded BVH (bounded by the request size limit)."""
    data = await asyncio.to_thread(upload.file.read)
    kind = sniff(data[:SNIFF_BYTES])
    if kind != "bvh":
        raise _wrong_type(field, kind, "a BVH file (starting with HIERARCHY)", _hint(kind))
    return data


async def save_video(upload: UploadFile, field: str, tmp_root: Path) -> Path:
    """Copy an uploaded video into a fresh folder under tmp_root; returns its path."""
    head = await asyncio.to_thread(upload.file.read, SNIFF_BYTES)
    kind = sniff(head)
    if kind != "video":
        raise _wrong_type(field, kind, f"a video ({VIDEO_FORMATS})", _hint(kind))
    # The name appears in pose2d's messages.
    return await _copy(
        upload, head, Path(tempfile.mkdtemp(prefix="upload-", dir=tmp_root)) / "uploaded-video"
    )


MAX_UNZIPPED_BYTES = 500 * 1024 * 1024  # a zip of keypoint JSON files, unpacked


async def save_keypoints(
    upload: UploadFile, field: str, tmp_root: Path, max_files: int = 20_000
) -> Path:
    """Copy uploaded keypoints (OpenPose zip, tracks or COCO JSON) under a server-chosen name."""
    head = await asyncio.to_thread(upload.file.read, SNIFF_BYTES)
    kind = sniff(head)
    if kind not in ("zip", "json"):
        raise _wrong_type(
            field,
            kind,
            "keypoints: a zip of OpenPose JSON files, or a tracks or COCO-17 JSON file",
            _hint(kind),
        )
    folder = Path(tempfile.mkdtemp(prefix="upload-", dir=tmp_root))
    path = await _copy(upload, head, folder / f"keypoints.{kind}")
    if kind == "zip":
        try:
            await asyncio.to_thread(_check_zip, path, field, max_files)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
    return path


def _check_zip(path: Path, field: str, max_files: int) -> None:
    import zipfile

    def unreadable() -> Problem:
        return Problem(
            422, f"'{field}' is not a readable zip archive", kind="invalid-input", field=field
        )

    # The entry count from the end record first: listing 300k entries is seconds of
    # Python (holding the GIL, so the event loop too); the record is one read.
    with open(path, "rb") as fh:
        end = zipfile._EndRecData(fh)  # type: ignore[attr-defined]
    if end is None:
        raise unreadable()
    entries = end[zipfile._ECD_ENTRIES_TOTAL]  # type: ignore[attr-defined]
    if entries > max_files:
        raise Problem(
            422,
            f"'{field}' holds {entries} files, over the limit of {max_files} "
            "(STYLIZE_MAX_KEYPOINT_FILES; one OpenPose JSON file per frame)",
            kind="invalid-input",
            field=field,
        )
    try:
        with zipfile.ZipFile(path) as archive:
            unpacked = sum(info.file_size for info in archive.infolist())
    except zipfile.BadZipFile:
        raise unreadable() from None
    if unpacked > MAX_UNZIPPED_BYTES:  # a zip bomb, or far more than a 60 s clip needs
        raise Problem(
            413,
            f"'{field}' unpacks to {unpacked / 1e6:.0f} MB, over the limit "
            f"of {MAX_UNZIPPED_BYTES / 1e6:.0f} MB",
            kind="too-large",
            field=field,
        )


async def _copy(upload: UploadFile, head: bytes, path: Path) -> Path:
    """The rest of the upload after `head`, copied on a thread."""

    def copy() -> None:
        with open(path, "wb") as out:
            out.write(head)
            shutil.copyfileobj(upload.file, out, CHUNK)

    try:
        await asyncio.to_thread(copy)
    except BaseException:
        shutil.rmtree(path.parent, ignore_errors=True)
        raise
    return path


def remove_upload(path: Path | None) -> None:
    if path is not None:
        shutil.rmtree(path.parent, ignore_errors=True)


def display_name(filename: str | None) -> str | None:
    """A client's file name, for display only: last path part, printable, at most 100 chars."""
    if not filename:
        return None
    name = re.split(r"[\\/]", filename)[-1]
    name = "".join(c for c in name if unicodedata.category(c)[0] not in "CZ" or c == " ")
    return name.strip()[:100] or None


async def check_fields(request: Request, allowed: set[str]) -> None:
    """Unknown or repeated form fields are mistakes worth naming, not ignoring."""
    form = await request.form()
    names = list(form.keys())
    unknown = sorted(set(names) - allowed)
    if unknown:
        raise Problem(
            400,
            f"unknown field(s) {', '.join(map(repr, unknown))}; the fields are: "
            + ", ".join(sorted(allowed)),
            kind="unknown-field",
            field=unknown[0],
        )
    repeated = sorted({n for n in names if len(form.getlist(n)) > 1})
    if repeated:
        raise Problem(
            400,
            f"field {repeated[0]!r} is given more than once",
            kind="repeated-field",
            field=repeated[0],
        )
