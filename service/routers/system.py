"""Health, readiness, version, metrics and the style library."""

from __future__ import annotations

import platform

from fastapi import APIRouter, Depends
from fastapi.responses import JSONResponse, Response

from service import __version__
from service.dependencies import EngineDep, StateDep, require_api_key
from service.metrics import CONTENT_TYPE
from service.problems import Problem, responses
from service.schemas import Health, Readiness, StyleList, Version

router = APIRouter(tags=["system"])


@router.get(
    "/healthz",
    summary="Liveness: answers at once, even under load",
    operation_id="healthz",
    response_model=Health,
    responses={
        200: {"content": {"application/json": {"example": {"status": "ok"}}}},
        **responses(500),
    },
)
async def healthz() -> JSONResponse:
    # async: answered on the event loop itself, without waiting for a free thread (and the
    # GIL's hand-over) while uploads keep the thread pool busy.
    return JSONResponse({"status": "ok"})


@router.get(
    "/readyz",
    summary="Readiness: 200 once the models are loaded, 503 before",
    operation_id="readyz",
    response_model=Readiness,
    responses={
        200: {
            "content": {"application/json": {"example": {"status": "ready", "ready_seconds": 1.4}}}
        },
        **responses(500, 503),
    },
)
def readyz(state: StateDep) -> JSONResponse:
    if state.engine is None:
        raise Problem(
            503,
            state.load_error
            and f"the models failed to load: {state.load_error}"
            or "the models are still loading",
            kind="not-ready",
            headers={"Retry-After": "1"},
        )
    return JSONResponse({"status": "ready", "ready_seconds": state.ready_seconds})


@router.get(
    "/version",
    summary="Versions of the service, the models and the runtime",
    operation_id="version",
    response_model=Version,
    responses={
        200: {
            "content": {
                "application/json": {
                    "example": {
                        "service": "0.1.0",
                        "python": "3.11.7",
                        "onnxruntime": "1.20.0",
                        "model": {
                            "styles": 16,
                            "keypoints": "blazepose_full_int8",
                            "format": "stylize-model/1",
                            "fps": 30,
                            "iteration": 18000,
                            "untrained": False,
                        },
                        "ready": True,
                    }
                }
            }
        },
        **responses(401, 500),
    },
    dependencies=[Depends(require_api_key)],
)
def version(state: StateDep) -> JSONResponse:
    import onnxruntime

    engine = state.engine
    return JSONResponse(
        {
            "service": __version__,
            "python": platform.python_version(),
            "onnxruntime": onnxruntime.__version__,
            "model": engine.model_info() if engine else None,
            "ready": engine is not None,
        }
    )


@router.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    operation_id="metrics",
    responses={
        200: {"content": {CONTENT_TYPE: {"schema": {"type": "string"}}}},
        **responses(401, 500),
    },
    description="Behind the API key unless the server sets STYLIZE_METRICS_OPEN.",
    dependencies=[Depends(require_api_key)],
)
def metrics(state: StateDep) -> Response:
    state.metrics.queue_depth.set(state.pool.depth)
    return Response(state.metrics.render(), media_type=CONTENT_TYPE)


@router.get(
    "/styles",
    summary="The library of styles the model was trained on",
    operation_id="listStyles",
    response_model=StyleList,
    responses={
        200: {
            "content": {
                "application/json": {
                    "example": {"styles": [{"name": "angry"}, {"name": "happy"}, {"name": "proud"}]}
                }
            }
        },
        **responses(401, 500, 503),
    },
    dependencies=[Depends(require_api_key)],
)
def styles(engine: EngineDep) -> JSONResponse:
    return JSONResponse({"styles": [{"name": name} for name in engine.styles]})
