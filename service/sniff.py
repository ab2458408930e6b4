"""What an uploaded file is, judged by its first bytes (never by its name or content type)."""

from __future__ import annotations

VIDEO_FORMATS = "mp4, mov, avi, webm or mkv"


def sniff(head: bytes) -> str:
    """'video', 'bvh', 'json', 'zip', 'image', 'empty' or 'unknown'."""
    if not head:
        return "empty"
    if head[4:8] == b"ftyp" or head[4:8] in (b"moov", b"mdat", b"wide", b"free"):
        return "video"  # ISO base media: mp4, mov, m4v, 3gp
    if head.startswith(b"\x1a\x45\xdf\xa3"):
        return "video"  # EBML: webm, mkv
    if head.startswith(b"RIFF") and head[8:12] == b"AVI ":
        return "video"
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text[:9].upper() == b"HIERARCHY":
        return "bvh"
    if text[:1] in (b"{", b"["):
        return "json"
    if head.startswith(b"PK\x03\x04"):
        return "zip"
    if head.startswith((b"\x89PNG", b"\xff\xd8\xff", b"GIF8")):
        return "image"
    return "unknown"


DESCRIPTIONS = {
    "video": "a video",
    "bvh": "a BVH file",
    "json": "JSON",
    "zip": "a zip archive",
    "image": "an image",
    "empty": "empty",
    "unknown": "not a recognised file type",
}
