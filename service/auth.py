"""The API key check, done from the request's headers before any of its body is read.

OPEN_PATHS is the one list of what answers without a key; everything else needs one
whenever keys are in use (service/keys.py). The tenant the key belongs to goes into the
request's state, where the routers read it (service/dependencies.py: OwnerDep).
"""

from __future__ import annotations

from starlette.types import ASGIApp, Receive, Scope, Send

from service.keys import KeyRing
from service.problems import Problem

API_KEY_HEADER = "X-API-Key"
# The web page and its files, liveness, readiness and the API docs.
OPEN_PATHS = frozenset({"/", "/healthz", "/readyz", "/docs", "/openapi.json"})
OPEN_PREFIXES = ("/static/",)
METRICS_PATH = "/metrics"  # open only with STYLIZE_METRICS_OPEN


def is_open(path: str, metrics_open: bool = False) -> bool:
    return (
        path in OPEN_PATHS
        or path.startswith(OPEN_PREFIXES)
        or (metrics_open and path == METRICS_PATH)
    )


def _unauthorized(detail: str) -> Problem:
    return Problem(401, detail, kind="unauthorized", headers={"WWW-Authenticate": API_KEY_HEADER})


class AuthMiddleware:
    def __init__(self, app: ASGIApp, keys: KeyRing, metrics_open: bool = False):
        self.app = app
        self.keys = keys
        self.metrics_open = metrics_open

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        tenant = ""
        if not is_open(scope["path"], self.metrics_open) and self.keys.required():
            header = API_KEY_HEADER.lower().encode()
            presented = next((v for k, v in scope["headers"] if k == header), None)
            if presented is None:
                problem = _unauthorized(f"this server needs an API key in {API_KEY_HEADER}")
                await problem.response(scope["path"])(scope, receive, send)
                return
            found = self.keys.tenant(presented.decode("latin-1"))
            if found is None:
                problem = _unauthorized(f"the API key in {API_KEY_HEADER} is not valid")
                await problem.response(scope["path"])(scope, receive, send)
                return
            tenant = found
        scope.setdefault("state", {})["tenant"] = tenant
        await self.app(scope, receive, send)
