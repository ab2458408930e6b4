"""The upload size limit, enforced while the body streams in (not after reading it all).

Multipart parsing spools file parts to disk as they arrive; this middleware counts the
bytes on the way and stops the request with 413 the moment the limit is passed, so an
oversized upload never sits whole in memory or on disk.
"""

from __future__ import annotations

import asyncio

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Receive, Scope, Send

from service.problems import Problem


def _limit_text(limit: int) -> str:
    return f"{limit / 1e6:g} MB" if limit >= 1_000_000 else f"{limit} bytes"


class BodyTooLarge(HTTPException):
    kind = "too-large"

    def __init__(self, limit: int):
        super().__init__(413, f"the request body is over the upload limit of {_limit_text(limit)}")


class BodyLimitMiddleware:
    def __init__(self, app: ASGIApp, max_bytes: int):
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            problem = Problem(413, BodyTooLarge(self.max_bytes).detail, kind="too-large")
            await problem.response(scope.get("path"))(scope, receive, send)
            return

        received = 0

        async def counted_receive():
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    raise BodyTooLarge(self.max_bytes)
            return message

        await self.app(scope, counted_receive, send)


class BodyTimeoutMiddleware:
    """408 when a request body stops arriving: a client that sends part of a body and then
    nothing would otherwise hold its connection, and an upload slot, for ever."""

    def __init__(self, app: ASGIApp, seconds: float):
        self.app = app
        self.seconds = seconds

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        body_done = False

        async def timed_receive():
            nonlocal body_done
            if body_done:  # after the body only http.disconnect comes: wait for it as long
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), self.seconds)
            except asyncio.TimeoutError:
                raise BodyTimeout(self.seconds) from None
            if message["type"] != "http.request" or not message.get("more_body", False):
                body_done = True
            return message

        await self.app(scope, timed_receive, send)


class BodyTimeout(HTTPException):
    kind = "body-timeout"

    def __init__(self, seconds: float):
        super().__init__(
            408,
            f"no part of the request body arrived for {seconds:g} s; send it without pauses",
            headers={"Connection": "close"},
        )
