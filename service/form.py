"""Multipart forms parsed on a worker thread, not on the event loop.

Starlette parses a multipart body on the event loop: python-multipart's callbacks run there
for every chunk, and each chunk of a file part hops to a thread and back to be written.
Eight 90 MB uploads are thousands of such steps, and /healthz waits behind them. Here the
loop only collects the body's chunks as they arrive (the size limit, the body timeout and
disconnects still see every one, service/limits.py) and hands them, about a MiB at a time,
to a thread that runs the parser and writes the file parts.

The result is the FormData Starlette would give (the same UploadFile objects, the same
limits on files, fields and part size, the same 400 messages), so the endpoints' form
fields do not change. `UploadRoute` is the route class of the routers that take uploads.
"""

from __future__ import annotations

import codecs
from collections.abc import Callable
from tempfile import SpooledTemporaryFile

from fastapi import Request, Response
from fastapi.routing import APIRoute
from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import FormData, Headers, UploadFile
from starlette.exceptions import HTTPException
from starlette.formparsers import MultiPartException

FEED_BYTES = 1 << 20  # handed to the parser's thread at a time
SPOOL_BYTES = 1 << 20  # file parts stay in memory up to this, as in Starlette


def _decode(data: bytes | bytearray, charset: str) -> str:
    try:
        return bytes(data).decode(charset)
    except UnicodeDecodeError:
        return bytes(data).decode("latin-1")


class _Part:
    def __init__(self) -> None:
        self.disposition = b""
        self.headers: list[tuple[bytes, bytes]] = []
        self.name = ""
        self.data = bytearray()
        self.file: UploadFile | None = None


class ThreadedMultipart:
    """python-multipart's streaming parser with Starlette's limits; every method but
    `__init__` runs on a worker thread (one at a time, in order)."""

    def __init__(
        self,
        content_type: str,
        max_files: int | float,
        max_fields: int | float,
        max_part_size: int,
    ) -> None:
        _, params = parse_options_header(content_type)
        charset = params.get(b"charset", b"utf-8")
        try:
            self.charset = codecs.lookup(charset.decode("latin-1")).name
        except LookupError:
            self.charset = "latin-1"
        if b"boundary" not in params:
            raise MultiPartException("Missing boundary in multipart.")
        self.max_files, self.max_fields, self.max_part_size = max_files, max_fields, max_part_size
        self.files = 0
        self.fields = 0
        self.items: list[tuple[str, str | UploadFile]] = []
        self.part = _Part()
        self.header_name = b""
        self.header_value = b""
        self.parser = MultipartParser(
            params[b"boundary"],
            {
                "on_part_begin": self._part_begin,
                "on_part_data": self._part_data,
                "on_part_end": self._part_end,
                "on_header_field": self._header_field,
                "on_header_value": self._header_value,
                "on_header_end": self._header_end,
                "on_headers_finished": self._headers_finished,
            },
        )

    def feed(self, chunks: list[bytes]) -> None:
        try:
            for chunk in chunks:
                self.parser.write(chunk)
        except FormParserError as exc:
            raise MultiPartException("Invalid multipart data.") from exc

    def finish(self, chunks: list[bytes]) -> FormData:
        self.feed(chunks)
        try:
            self.parser.finalize()
        except FormParserError as exc:
            raise MultiPartException("Invalid multipart data.") from exc
        for _, value in self.items:
            if isinstance(value, UploadFile):
                value.file.seek(0)
        return FormData(self.items)

    def close(self) -> None:
        for _, value in self.items:
            if isinstance(value, UploadFile):
                value.file.close()
        if self.part.file is not None:
            self.part.file.file.close()

    # python-multipart's callbacks

    def _part_begin(self) -> None:
        self.part = _Part()

    def _part_data(self, data: bytes, start: int, end: int) -> None:
        upload = self.part.file
        if upload is None:
            if len(self.part.data) + end - start > self.max_part_size:
                raise MultiPartException(
                    f"Part exceeded maximum size of {int(self.max_part_size / 1024)}KB."
                )
            self.part.data += data[start:end]
        else:
            upload.file.write(data[start:end])
            upload.size = (upload.size or 0) + end - start

    def _part_end(self) -> None:
        if self.part.file is None:
            self.items.append((self.part.name, _decode(self.part.data, self.charset)))
        else:
            self.items.append((self.part.name, self.part.file))
        self.part = _Part()

    def _header_field(self, data: bytes, start: int, end: int) -> None:
        self.header_name += data[start:end]

    def _header_value(self, data: bytes, start: int, end: int) -> None:
        self.header_value += data[start:end]

    def _header_end(self) -> None:
        name = self.header_name.lower()
        if name == b"content-disposition":
            self.part.disposition = self.header_value
        self.part.headers.append((name, self.header_value))
        self.header_name = self.header_value = b""

    def _headers_finished(self) -> None:
        _, options = parse_options_header(self.part.disposition)
        if b"name" not in options:
            raise MultiPartException(
                'The Content-Disposition header field "name" must be provided.'
            )
        self.part.name = _decode(options[b"name"], self.charset)
        if b"filename" in options:
            self.files += 1
            if self.files > self.max_files:
                raise MultiPartException(
                    f"Too many files. Maximum number of files is {self.max_files}."
                )
            self.part.file = UploadFile(
                SpooledTemporaryFile(max_size=SPOOL_BYTES),  # type: ignore[arg-type]
                size=0,
                filename=_decode(options[b"filename"], self.charset),
                headers=Headers(raw=self.part.headers),
            )
        else:
            self.fields += 1
            if self.fields > self.max_fields:
                raise MultiPartException(
                    f"Too many fields. Maximum number of fields is {self.max_fields}."
                )


async def parse_multipart(
    request: Request, max_files: int | float, max_fields: int | float, max_part_size: int
) -> FormData:
    """The request's multipart form; the loop only gathers chunks, a thread parses them."""
    parser = ThreadedMultipart(
        request.headers.get("content-type", ""), max_files, max_fields, max_part_size
    )
    batch: list[bytes] = []
    size = 0
    try:
        async for chunk in request.stream():
            batch.append(chunk)
            size += len(chunk)
            if size >= FEED_BYTES:
                # Cancelling this await waits for the thread (anyio), so `close` below
                # never races a write.
                await run_in_threadpool(parser.feed, batch)
                batch, size = [], 0
        return await run_in_threadpool(parser.finish, batch)
    except BaseException:
        parser.close()
        raise


class FormRequest(Request):
    """A Request whose multipart form is parsed off the event loop (other bodies: as is)."""

    async def _get_form(
        self,
        *,
        max_files: int | float = 1000,
        max_fields: int | float = 1000,
        max_part_size: int = 1024 * 1024,
    ) -> FormData:
        if self._form is None:
            content_type, _ = parse_options_header(self.headers.get("content-type"))
            if content_type != b"multipart/form-data":
                return await super()._get_form(
                    max_files=max_files, max_fields=max_fields, max_part_size=max_part_size
                )
            try:
                self._form = await parse_multipart(self, max_files, max_fields, max_part_size)
            except MultiPartException as exc:  # as Starlette answers them
                raise HTTPException(400, detail=exc.message) from None
        return self._form


class UploadRoute(APIRoute):
    """The route class for endpoints that take forms: their requests are FormRequests."""

    def get_route_handler(self) -> Callable:
        handler = super().get_route_handler()

        async def route_handler(request: Request) -> Response:
            return await handler(FormRequest(request.scope, request.receive))

        return route_handler
