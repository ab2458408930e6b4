"""Errors as RFC 9457 problem documents (application/problem+json), everywhere.

Every error the service answers has `type`, `title`, `status` and a `detail` a user can act
on; `field` names the form field concerned when there is one (a web page shows the detail
next to it). Problem types are tag URIs (RFC 9457 3.1.1: identifiers, not links).
"""

from __future__ import annotations

import logging
from http import HTTPStatus

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from motion.errors import BVHError, InputError, RigError
from motion.up_axis import UpAxisError
from pose2d.errors import VideoError
from service.errors import NotFound, UnknownId, UnknownStyle, UnusableInput

log = logging.getLogger(__name__)

MEDIA_TYPE = "application/problem+json"
TYPE_PREFIX = "tag:stylize,2026:problem/"


class Problem(Exception):
    """Raise anywhere in a request to answer with this problem document."""

    def __init__(
        self,
        status: int,
        detail: str,
        *,
        kind: str | None = None,
        title: str | None = None,
        field: str | None = None,
        headers: dict[str, str] | None = None,
        **extra,
    ):
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.kind = kind
        self.title = title or HTTPStatus(status).phrase
        self.field = field
        self.headers = headers or {}
        self.extra = extra

    @classmethod
    def from_document(cls, doc: dict) -> Problem:
        """The problem a document describes (a failed job's error, answered again)."""
        known = {"type", "title", "status", "detail", "field", "instance"}
        kind = doc.get("type", "")
        return cls(
            int(doc.get("status", 500)),
            str(doc.get("detail", "")),
            kind=kind[len(TYPE_PREFIX) :] if kind.startswith(TYPE_PREFIX) else None,
            title=doc.get("title"),
            field=doc.get("field"),
            **{k: v for k, v in doc.items() if k not in known},
        )

    def document(self, instance: str | None = None) -> dict:
        doc = {
            "type": TYPE_PREFIX + self.kind if self.kind else "about:blank",
            "title": self.title,
            "status": self.status,
            "detail": self.detail,
        }
        if instance:
            doc["instance"] = instance
        if self.field:
            doc["field"] = self.field
        doc.update(self.extra)
        return doc

    def response(self, instance: str | None = None) -> JSONResponse:
        return JSONResponse(
            self.document(instance),
            status_code=self.status,
            headers=self.headers,
            media_type=MEDIA_TYPE,
        )


# The domain errors the engine, the stores and the packages raise, most specific first:
# (type, status, problem type, what the form field "is"). With a `what`, the detail says
# "'bvh' is not a readable BVH file: <message>"; without one the message is the detail.
ERRORS: tuple[tuple[type[Exception], int, str, str | None], ...] = (
    (BVHError, 422, "invalid-bvh", "not a readable BVH file"),
    (RigError, 422, "unmappable-rig", "a rig that cannot be mapped onto the model's skeleton"),
    (UpAxisError, 422, "unclear-up-axis", "a motion whose up axis cannot be decided"),
    (VideoError, 422, "invalid-video", "a video that cannot be used"),
    (UnusableInput, 422, "invalid-input", None),
    (InputError, 422, "invalid-input", "input that cannot be used"),
    (UnknownStyle, 404, "unknown-style", None),
    (UnknownId, 404, "unknown-id", None),
)
DOMAIN_ERRORS = (InputError, NotFound)


def problem_for(exc: Exception) -> Problem:
    """The problem document for a domain error (one of ERRORS)."""
    for kind_of_error, status, kind, what in ERRORS:
        if isinstance(exc, kind_of_error):
            field = getattr(exc, "field", None)
            detail = f"'{field}' is {what}: {exc}" if what and field else str(exc)
            return Problem(status, detail, kind=kind, field=field)
    raise TypeError(f"not a domain error: {type(exc).__name__}")


def _validation_detail(errors) -> tuple[str, str | None]:
    parts, field = [], None
    for err in errors:
        loc = [str(p) for p in err.get("loc", ()) if p not in ("body", "query", "path")]
        name = loc[0] if loc else None
        field = field or name
        parts.append(f"'{name}': {err.get('msg')}" if name else str(err.get("msg")))
    return "; ".join(parts) or "the request is not valid", field


def install(app: FastAPI) -> None:
    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem):
        return exc.response(request.url.path)

    for error in DOMAIN_ERRORS:

        @app.exception_handler(error)
        async def _domain(request: Request, exc: Exception):
            return problem_for(exc).response(request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        detail, field = _validation_detail(exc.errors())
        return Problem(422, detail, kind="invalid-field", field=field).response(request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"there is no {request.url.path} here; see /docs for the API"
        elif exc.status_code == 405:
            detail = f"{request.method} is not supported on {request.url.path}; see /docs"
        return Problem(
            exc.status_code,
            detail,
            kind=getattr(exc, "kind", None),
            headers=getattr(exc, "headers", None),
        ).response(request.url.path)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return Problem(
            500, "an unexpected error on the server; it has been logged", kind="internal"
        ).response(request.url.path)


# For the OpenAPI schema: what every error response looks like.
PROBLEM_SCHEMA = {
    "type": "object",
    "required": ["type", "title", "status", "detail"],
    "properties": {
        "type": {"type": "string", "example": TYPE_PREFIX + "invalid-bvh"},
        "title": {"type": "string", "example": "Unprocessable Content"},
        "status": {"type": "integer", "example": 422},
        "detail": {
            "type": "string",
            "example": "'bvh' is not a readable BVH file: line 12: expected 6 values, got 5",
        },
        "instance": {"type": "string", "example": "/transfer"},
        "field": {"type": "string", "example": "bvh"},
    },
}


def responses(*statuses: int) -> dict:
    """OpenAPI `responses` entries for the given error statuses."""
    content = {MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}
    return {s: {"description": HTTPStatus(s).phrase, "content": content} for s in statuses}
