"""Multipart forms parsed on a worker thread (service/form.py): the same FormData and the same
errors as Starlette's own parser, and none of the parsing on the event loop's thread."""

from __future__ import annotations

import asyncio
import threading

import pytest
from fastapi.testclient import TestClient
from starlette.datastructures import Headers, UploadFile
from starlette.formparsers import MultiPartException, MultiPartParser

from motion.paths import samples_dir
from service import form
from service.app import create_app
from service.settings import Settings

XIA = (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
BOUNDARY = "b0undary"


def body(*parts: tuple[str, bytes]) -> bytes:
    """Multipart parts given as (their head lines, their content)."""
    out = b"".join(
        f"--{BOUNDARY}\r\n{head}\r\n\r\n".encode() + content + b"\r\n" for head, content in parts
    )
    return out + f"--{BOUNDARY}--\r\n".encode()


def field(name: str, value: bytes) -> tuple[str, bytes]:
    return f'Content-Disposition: form-data; name="{name}"', value


def file(name: str, filename: str, content: bytes, kind="application/octet-stream"):
    head = f'Content-Disposition: form-data; name="{name}"; filename="{filename}"'
    return f"{head}\r\nContent-Type: {kind}", content


def chunks(data: bytes, size: int):
    return [data[k : k + size] for k in range(0, len(data), size)] or [b""]


async def parse_with_starlette(content_type: str, data: bytes, size: int, **limits):
    async def stream():
        for chunk in chunks(data, size):
            yield chunk

    return await MultiPartParser(
        Headers({"content-type": content_type}), stream(), **limits
    ).parse()


def parse_threaded(content_type: str, data: bytes, size: int, **limits):
    parser = form.ThreadedMultipart(
        content_type,
        limits.get("max_files", 1000),
        limits.get("max_fields", 1000),
        limits.get("max_part_size", 1024 * 1024),
    )
    pieces = chunks(data, size)
    for piece in pieces[:-1]:
        parser.feed([piece])
    return parser.finish(pieces[-1:])


def as_plain(formdata):
    out = []
    for name, value in formdata.multi_items():
        if isinstance(value, UploadFile):
            value.file.seek(0)
            out.append((name, value.filename, value.size, value.content_type, value.file.read()))
        else:
            out.append((name, value))
    return out


BIG = bytes(range(256)) * 9000  # 2.3 MB: past the 1 MB a file part stays in memory
CASES = {
    "fields and files": body(
        field("style", b"proud"),
        file("bvh", "walk.bvh", XIA, "text/plain"),
        field("strength", b"0.5"),
        file("video", "clip.mp4", BIG, "video/mp4"),
    ),
    "empty file and value": body(file("bvh", "e.bvh", b""), field("motion_id", b"")),
    "unicode names": body(field("n\u00e4me", "w\u00e9rt".encode()), file("f", "\u00fc.bvh", b"x")),
    "latin-1 value": body(field("name", b"caf\xe9")),
    "boundary-like bytes inside": body(file("bvh", "a", b"--b0undar\r\n--b0undaryX" * 1000)),
    "repeated field": body(field("a", b"1"), field("a", b"2")),
}


# Chunk sizes: byte by byte (every split of a boundary and a header), odd, small and large
# (the tiny ones only for the small cases: megabytes of 7-byte chunks take half a minute).
SPLITS = [
    (case, size)
    for case in sorted(CASES)
    for size in (1, 7, 4096, 1 << 20)
    if size > 7 or len(CASES[case]) < 100_000
]


@pytest.mark.parametrize(("case", "size"), SPLITS)
def test_same_form_as_starlettes_parser(case, size):
    content_type = f"multipart/form-data; boundary={BOUNDARY}"
    data = CASES[case]
    expected = as_plain(asyncio.run(parse_with_starlette(content_type, data, size)))
    assert as_plain(parse_threaded(content_type, data, size)) == expected
    assert expected  # the cases are not empty forms


ERRORS = {
    "too many fields": (body(*[field(f"f{k}", b"1") for k in range(6)]), {"max_fields": 5}),
    "too many files": (body(*[file(f"f{k}", "x", b"1") for k in range(3)]), {"max_files": 2}),
    "part too large": (body(field("mix", b"x" * 3000)), {"max_part_size": 2048}),
    "no name": (body(("Content-Disposition: form-data", b"x")), {}),
    "garbage": (b"--b0undary\r\nno header end" + b"\x00" * 100, {}),
    "not the boundary": (b"--other\r\n\r\n", {}),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_same_errors_as_starlettes_parser(case):
    data, limits = ERRORS[case]
    content_type = f"multipart/form-data; boundary={BOUNDARY}"
    with pytest.raises(MultiPartException) as theirs:
        asyncio.run(parse_with_starlette(content_type, data, 64, **limits))
    with pytest.raises(MultiPartException) as ours:
        parse_threaded(content_type, data, 64, **limits)
    assert ours.value.message == theirs.value.message


def test_a_missing_boundary_is_named():
    with pytest.raises(MultiPartException, match="Missing boundary"):
        form.ThreadedMultipart("multipart/form-data", 10, 10, 100)


def test_the_endpoints_parse_their_forms_off_the_event_loop(tmp_path, monkeypatch):
    threads = []
    for name in ("feed", "finish"):
        original = getattr(form.ThreadedMultipart, name)

        def spy(self, chunks, original=original):
            threads.append(threading.get_ident())
            return original(self, chunks)

        monkeypatch.setattr(form.ThreadedMultipart, name, spy)
    settings = Settings(data_dir=tmp_path, load_in_background=False)
    with TestClient(create_app(settings)) as client:
        loop_thread = client.portal.call(threading.get_ident)
        padding = b"\n" * (3 << 20)  # a BVH may end in blank lines: 3 MB of them, fed in batches
        r = client.post("/motions", files={"bvh": ("walk.bvh", XIA + padding)})
        assert r.status_code == 201, r.text
        assert r.json()["name"] == "walk.bvh"
        assert client.get(f"/motions/{r.json()['id']}").content.rstrip() == XIA.rstrip()
    assert len(threads) >= 3  # one batch per MiB, then the rest
    assert loop_thread not in threads


def test_multipart_errors_are_still_400_problems(tmp_path):
    settings = Settings(data_dir=tmp_path, load_in_background=False)
    with TestClient(create_app(settings)) as client:
        r = client.post(
            "/motions",
            content=body(("Content-Disposition: form-data", b"x")),
            headers={"content-type": f"multipart/form-data; boundary={BOUNDARY}"},
        )
        assert r.status_code == 400
        assert r.headers["content-type"].startswith("application/problem+json")
        assert "name" in r.json()["detail"]
