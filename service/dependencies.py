"""What the endpoints depend on: the app's state, the loaded engine, the API key check."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyHeader

from service.auth import API_KEY_HEADER
from service.engine import Engine
from service.jobs import JobManager, WorkerPool
from service.keys import KeyRing
from service.metrics import Metrics
from service.problems import Problem
from service.settings import Settings
from service.storage import Store


@dataclass
class AppState:
    settings: Settings
    store: Store
    pool: WorkerPool
    jobs: JobManager
    metrics: Metrics
    keys: KeyRing
    engine: Engine | None = None
    load_error: str | None = None
    started: float = 0.0
    ready_seconds: float | None = None
    loaded: threading.Event = field(default_factory=threading.Event)


def get_state(request: Request) -> AppState:
    return request.app.state.stylize


StateDep = Annotated[AppState, Depends(get_state)]


def get_engine(state: StateDep) -> Engine:
    if state.engine is not None:
        return state.engine
    if state.load_error:
        raise Problem(503, f"the models failed to load: {state.load_error}", kind="not-ready")
    raise Problem(
        503,
        "the models are still loading; retry in a moment",
        kind="not-ready",
        headers={"Retry-After": "2"},
    )


EngineDep = Annotated[Engine, Depends(get_engine)]

_api_key_scheme = APIKeyHeader(
    name=API_KEY_HEADER,
    auto_error=False,
    description="Required when the server has API keys (STYLIZE_API_KEY, or `stylize keys`: "
    "once a key was made, even if all are revoked since).",
)


def get_owner(request: Request, key: Annotated[str | None, Depends(_api_key_scheme)]) -> str:
    """The tenant of the request's API key ("" without keys). AuthMiddleware checked the key
    from the headers before the body was read; the dependency on the scheme documents it."""
    return getattr(request.state, "tenant", "")


OwnerDep = Annotated[str, Depends(get_owner)]
require_api_key = get_owner  # as a route dependency: the route is documented as secured


FORM_TYPES = ("multipart/form-data", "application/x-www-form-urlencoded")


def require_multipart(request: Request) -> None:
    """Upload endpoints take a form (multipart for files); say so instead of 'field missing'."""
    content_type = request.headers.get("content-type", "")
    if content_type.split(";")[0].strip().lower() not in FORM_TYPES:
        got = content_type.split(";")[0] or "no Content-Type"
        raise Problem(
            415,
            f"send multipart/form-data (got {got}); e.g. curl -F bvh=@walk.bvh",
            kind="not-multipart",
        )
