"""Connection limits uvicorn does not have: a deadline for the request head, and a cap on
open connections. Without them a client that opens connections and sends half a request
line holds a file descriptor each, for ever (19,990 of them exhausted the process's).

At the cap, a new connection makes room by closing the oldest one still waiting for its
request head (it holds nothing yet); only when every open connection has sent its head is
the new one closed. So a flood of half-sent heads cannot lock out a client that sends a
whole request at once, such as a health check.

The body's own timeout is service/limits.py's BodyTimeoutMiddleware (ASGI sees the body;
it never sees a request whose head has not arrived).
"""

from __future__ import annotations

import asyncio
import weakref

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol
from uvicorn.server import ServerState

# Per server: its connections still waiting for a request head, oldest first.
_WAITING: weakref.WeakKeyDictionary[ServerState, dict[GuardedProtocol, None]] = (
    weakref.WeakKeyDictionary()
)


class GuardedProtocol(HttpToolsProtocol):
    header_timeout: float = 10.0
    max_connections: int = 512
    _head_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._waiting = _WAITING.setdefault(self.server_state, {})
        if len(self.connections) > self.max_connections:
            oldest = next(iter(self._waiting), None)
            if oldest is None:
                self.logger.warning(
                    "%d connections open, all busy; closing a new one", len(self.connections)
                )
                transport.close()
                return
            oldest._close("%d connections open; closing the oldest without a request head")
        self._arm()

    def _arm(self) -> None:
        if self._head_timer is None:
            self._head_timer = self.loop.call_later(self.header_timeout, self._head_timed_out)
            self._waiting[self] = None

    def _disarm(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None
            self._waiting.pop(self, None)

    def _close(self, why: str) -> None:
        self._disarm()
        self.logger.info(why, len(self.connections))
        self.transport.close()

    def _head_timed_out(self) -> None:
        self._head_timer = None
        self._waiting.pop(self, None)
        self.logger.info("request head not complete after %g s; closing", self.header_timeout)
        self.transport.close()

    def on_message_begin(self) -> None:
        super().on_message_begin()
        self._arm()  # the next request on a kept-alive connection

    def on_headers_complete(self) -> None:
        self._disarm()
        super().on_headers_complete()

    def connection_lost(self, exc) -> None:
        self._disarm()
        super().connection_lost(exc)


def protocol(header_timeout: float, max_connections: int) -> type[GuardedProtocol]:
    """The protocol class for uvicorn's `http=` with these limits."""
    return type(
        "StylizeHttpProtocol",
        (GuardedProtocol,),
        {"header_timeout": header_timeout, "max_connections": max_connections},
    )
