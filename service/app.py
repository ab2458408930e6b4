"""The app factory: `create_app(settings)` builds the whole service from one settings object."""

from __future__ import annotations

import asyncio
import contextlib
import functools
import importlib
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from model.runtime.inference import Stylizer
from pose2d import keypoint_models
from service import __version__, job_kinds, problems
from service.auth import AuthMiddleware, is_open
from service.dependencies import AppState, require_api_key
from service.engine import Engine
from service.jobs import JobManager, WorkerPool
from service.keys import KeyRing
from service.limits import BodyLimitMiddleware, BodyTimeoutMiddleware
from service.metrics import Metrics, MetricsMiddleware
from service.routers import motions, pose2d, style_codes, system, transfer
from service.schemas import GltfDocument, Problem
from service.settings import Settings
from service.storage import Store, store_for

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"
PURGE_INTERVAL_S = 60.0

DESCRIPTION = """\
Motion style transfer from video to animation (Aberman et al. 2020, "Unpaired Motion Style
Transfer from Video to Animation"): send a 3D animation (BVH) and a short video of a person
moving in some style, get the animation back performed in that style.

Errors are RFC 9457 `application/problem+json` documents; `field` names the form field
concerned. When the server has API keys (`STYLIZE_API_KEY`, or keys made with `stylize keys
add`), send yours in the `X-API-Key` header; what you store is visible to your key only.
Revoking every key leaves the server closed: a revoked key, or none, gets 401.
The bundled model was trained on the Bandai Namco Research Motion datasets (CC BY-NC 4.0):
non-commercial use, with attribution.
"""


def load_engine(settings: Settings, store: Store) -> Engine:
    """The models the settings name: the style transfer network and a 2D keypoint model."""
    # Side by side: creating ONNX sessions is mostly native code that releases the GIL.
    with ThreadPoolExecutor(2) as pool:
        stylizer = pool.submit(Stylizer.load, settings.model_dir, settings.onnx_threads)
        keypoints = pool.submit(
            keypoint_models.create, settings.keypoint_model, settings.onnx_threads
        )
        return Engine(settings, store, stylizer.result(), keypoints.result())


# Imported by the first transfer, not at start-up (about 0.7 s of CPU between them): the
# loading thread imports them once the service is ready, so they are there for the first
# request unless it arrives within that time (then it waits for the same import).
DEFERRED_IMPORTS = ("scipy.interpolate", "scipy.ndimage")


def warm_up(app: FastAPI) -> None:
    """What the first requests would otherwise do on the event loop, done once ready.

    The OpenAPI schema: FastAPI builds it, and each router's routing state (0.1-0.3 s of CPU
    for all of them), on first use, which is on the event loop (the first /openapi.json, the
    first request to each router); built here, under FastAPI's own lock, it is not in the
    time to ready. Then the deferred imports.
    """
    app.openapi()
    import_deferred()


def import_deferred() -> None:
    for name in DEFERRED_IMPORTS:
        importlib.import_module(name)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    metrics = Metrics()
    keys = KeyRing(settings.data_dir, settings.api_key, settings.database_url)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        started = time.perf_counter()
        store = store_for(settings)  # sweeps tmp/ of leftovers
        keys.open()
        log.log(*keys.state())  # whether requests need a key, and why
        pool = WorkerPool(settings.workers, settings.queue_length)
        queue = None
        if settings.queue_url is not None:  # jobs go to `stylize worker` processes
            from service.queue import JobQueue

            queue = JobQueue(
                settings.queue_url, settings.queue_heartbeat_seconds, settings.queue_name
            )
        jobs = JobManager(
            pool,
            store,
            settings.job_result_ttl_seconds,
            settings.data_dir,
            settings.job_tombstone_seconds,
            queue=queue,
        )
        state = AppState(settings, store, pool, jobs, metrics, keys, started=started)
        app.state.stylize = state

        def load() -> None:
            try:
                state.engine = load_engine(settings, store)
                jobs.runner = functools.partial(job_kinds.run, state.engine, metrics)
                jobs.resume()
                state.ready_seconds = round(time.perf_counter() - started, 3)
                log.info("models loaded in %.2f s", state.ready_seconds)
            except Exception as exc:  # readyz reports it; the process stays up for /healthz
                log.exception("loading the models failed")
                state.load_error = f"{type(exc).__name__}: {exc}"
            finally:
                state.loaded.set()
            warm_up(app)

        if settings.load_in_background:
            threading.Thread(target=load, name="stylize-load", daemon=True).start()
        else:
            load()
        purger = asyncio.create_task(_purge_forever(state))
        try:
            yield
        finally:
            purger.cancel()
            jobs.cancel_all()  # they stop at their next stage and run again at the next start
            await asyncio.to_thread(pool.shutdown)
            state.loaded.wait(timeout=30)  # do not close the store under a loading thread
            jobs.close()
            if queue is not None:
                queue.close()
            store.close()
            keys.close()

    app = FastAPI(
        title="stylize: motion style transfer from video to animation",
        version=__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # served below
        redoc_url=None,
    )
    problems.install(app)
    # The key itself is checked by AuthMiddleware from the headers; the dependency puts the
    # scheme into the OpenAPI document of every path that is not open.
    secured = [Depends(require_api_key)]
    app.include_router(system.router)
    for router in (transfer.router, style_codes.router, motions.router, pose2d.router):
        app.include_router(router, dependencies=secured)
    _install_docs(app)
    _install_static(app)

    # Outermost last: CORS wraps everything (so errors carry CORS headers too); the key is
    # checked before the body limit and the body timeout ever read from the body.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_upload_bytes)
    app.add_middleware(BodyTimeoutMiddleware, seconds=settings.body_timeout_seconds)
    app.add_middleware(AuthMiddleware, keys=keys, metrics_open=settings.metrics_open)
    app.add_middleware(MetricsMiddleware, metrics=metrics)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Content-Type", "X-API-Key"],
            expose_headers=[
                "Content-Disposition",
                "Server-Timing",
                "X-Style-Code-Id",
                "X-Style-Source",
                "X-Style",
                "X-Content-Rig",
                "X-Up-Axis",
                "X-Frame-Range",
                "X-Frames",
                "X-Trim-Warning",
                "X-Style-Frame-Range",
                "X-Style-Confidence",
                "X-Timeline",
                "X-Variations",
                "X-Seed",
                "Location",
                "Retry-After",
            ],
        )
    _add_problem_schema(app, settings.metrics_open)
    return app


async def _purge_forever(state: AppState) -> None:
    while True:
        try:
            await asyncio.to_thread(state.jobs.purge)
        except Exception:
            log.exception("purging expired results failed")
        await asyncio.sleep(PURGE_INTERVAL_S)


def _add_problem_schema(app: FastAPI, metrics_open: bool) -> None:
    """Every error response refers to one Problem schema in components."""
    original = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = original()
            schemas = schema.setdefault("components", {}).setdefault("schemas", {})
            schemas["Problem"] = Problem.model_json_schema()
            schemas["GltfDocument"] = GltfDocument.model_json_schema()
            # FastAPI documents its own validation error shape; ours are problem documents.
            for name in ("HTTPValidationError", "ValidationError"):
                schemas.pop(name, None)
            problem = {problems.MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}
            for path, operations in schema["paths"].items():
                for operation in operations.values():
                    if is_open(path, metrics_open):  # no key, so no 401 either
                        operation.pop("security", None)
                    for status, response in operation.get("responses", {}).items():
                        if status.isdigit() and int(status) >= 400:
                            response["content"] = problem
                            if response.get("description") == "Validation Error":
                                response["description"] = "Unprocessable Content"
            app.openapi_schema = schema
        return app.openapi_schema

    # FastAPI's documented way to extend the generated schema; mypy forbids method assignment.
    app.openapi = openapi  # type: ignore[method-assign]


def _install_docs(app: FastAPI) -> None:
    from fastapi.openapi.docs import get_swagger_ui_html

    # Relative URLs, so the page also works behind a path prefix; Swagger UI's files are
    # vendored in static/swagger-ui, so the docs need no internet access.
    assets = "static/swagger-ui/"

    @app.get("/docs", include_in_schema=False)
    def docs():
        return get_swagger_ui_html(
            openapi_url="openapi.json",
            title=app.title,
            swagger_js_url=assets + "swagger-ui-bundle.js",
            swagger_css_url=assets + "swagger-ui.css",
            swagger_favicon_url=assets + "favicon-32x32.png",
        )


def _install_static(app: FastAPI) -> None:
    index = STATIC_DIR / "index.html"
    if index.is_file():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

    @app.get("/", include_in_schema=False)
    def root():
        if index.is_file():
            return FileResponse(index, media_type="text/html")
        return JSONResponse({"service": app.title, "docs": "/docs", "openapi": "/openapi.json"})
