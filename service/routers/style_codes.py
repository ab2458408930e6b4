"""Style codes: compute one from a video or BVH and keep it; read library and stored codes."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Depends, File, Form, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response

from model.options import build
from service.client_work import run_for_client, run_in_worker
from service.dependencies import EngineDep, OwnerDep, StateDep, require_multipart
from service.engine import CODE_DTYPE, Engine, StyleSource, Timings
from service.form import UploadRoute
from service.metrics import Metrics
from service.problems import Problem, responses
from service.schemas import StyleCode, StyleCodeList, multipart_examples
from service.storage import Record
from service.uploads import check_fields, read_bvh, remove_upload, save_keypoints, save_video

router = APIRouter(tags=["style codes"], route_class=UploadRoute)

CODE_EXAMPLE = {
    "id": "5be2f0c1d3a4b5c6d7e8f90112233445",
    "code": [0.12, -0.53, 0.08, "... 144 numbers"],
    "source": "video",
    "created": 1765609200.0,
    "nearest_styles": [
        {"style": "chimpira", "distance": 3.21},
        {"style": "masculinity", "distance": 3.87},
        {"style": "active", "distance": 4.02},
    ],
    "facts": {
        "frames": 90,
        "fps": 23.976,
        "width": 720,
        "height": 720,
        "person_frames": 90,
        "frame_range": [3, 90],
        "confidence": 0.82,
    },
}


STYLE_CODE_EXAMPLES = {
    "video": {"summary": "From a video", "value": {"video": "(clip.mp4)"}},
    "keypoints": {
        "summary": "From OpenPose keypoints at 25 fps",
        "value": {"keypoints": "(openpose.zip)", "keypoints_fps": 25},
    },
    "bvh": {"summary": "From a BVH performed in the style", "value": {"style_bvh": "(proud.bvh)"}},
}


def code_document(record: Record, code: np.ndarray) -> dict:
    return {
        "id": record.id,
        "code": [round(float(x), 6) for x in code],
        "source": record.meta.get("source"),
        "created": record.created,
        "nearest_styles": record.meta.get("nearest_styles", []),
        "facts": record.meta.get("facts", {}),
    }


@router.post(
    "/style-code",
    summary="Compute the style code of a video (or keypoints, or a style BVH) and store it",
    operation_id="createStyleCode",
    status_code=201,
    response_model=StyleCode,
    responses={
        201: {
            "description": "The stored code.",
            "content": {"application/json": {"example": CODE_EXAMPLE}},
        },
        **responses(400, 401, 413, 415, 422, 500, 503),
    },
    dependencies=[Depends(require_multipart)],
    openapi_extra=multipart_examples(STYLE_CODE_EXAMPLES),
)
async def create_style_code(
    state: StateDep,
    engine: EngineDep,
    owner: OwnerDep,
    request: Request,
    video: Annotated[
        UploadFile | None, File(description="A video of a person moving in a style.")
    ] = None,
    style_bvh: Annotated[UploadFile | None, File(description="A BVH performed in a style.")] = None,
    keypoints: Annotated[
        UploadFile | None,
        File(
            description="2D keypoints computed elsewhere: a zip of OpenPose BODY_25 JSON files, "
            "a COCO-17 keypoint JSON, or a tracks JSON."
        ),
    ] = None,
    keypoints_fps: Annotated[
        float, Form(gt=0, le=240, description="Frame rate of `keypoints`.")
    ] = 30.0,
    name_map: Annotated[
        str | None,
        Form(
            max_length=20000,
            description="JSON {canonical joint: joint} for a `style_bvh` rig no preset knows.",
        ),
    ] = None,
    up: Annotated[
        Literal["auto", "y", "z", "x"],
        Form(description="The `style_bvh`'s up axis (auto: detected)."),
    ] = "auto",
    segments: Annotated[
        bool,
        Form(
            description="Also find where the style of a `video` (or `keypoints`) changes: "
            "the answer's `segments` are its stable stretches, each with its own stored "
            "code (per-window codes, change points between them)."
        ),
    ] = False,
) -> JSONResponse:
    await check_fields(
        request,
        {"video", "style_bvh", "keypoints", "keypoints_fps", "name_map", "up", "segments"},
    )
    options = build(name_map=name_map, up=up)
    given = [
        name
        for name, f in (("video", video), ("keypoints", keypoints), ("style_bvh", style_bvh))
        if f is not None
    ]
    if len(given) != 1:
        raise Problem(
            400,
            "send exactly one of 'video', 'keypoints' and 'style_bvh'",
            kind="conflicting-fields" if given else "missing-field",
            field=given[1] if given else "video",
        )
    if segments and style_bvh is not None:
        raise Problem(
            400,
            "'segments' are found in a video or keypoints, not in a style_bvh",
            kind="conflicting-fields",
            field="segments",
        )
    source = StyleSource(
        keypoints_fps=keypoints_fps, name_map=options.name_map, up=options.up_axis, owner=owner
    )
    if style_bvh is not None:
        source.style_bvh = await read_bvh(style_bvh, "style_bvh")
    elif keypoints is not None:
        source.keypoints = await save_keypoints(
            keypoints, "keypoints", state.settings.tmp_dir, state.settings.max_keypoint_files
        )
    else:
        assert video is not None  # exactly one of the three was given
        source.video = await save_video(video, "video", state.settings.tmp_dir)
    timings = Timings()
    stretches = None
    try:
        if segments:  # here also with a broker: the stretches are stored by this process
            style, stretches = await run_for_client(
                state,
                request,
                lambda checkpoint: engine.style_segments(source, timings, checkpoint=checkpoint),
            )
            code_id, timing_header, code = style.code_id, timings.header(), style.code
        elif state.jobs.queue is not None:  # the workers compute it
            spec, files = style_code_job(source)
            result = await run_in_worker(state, request, spec, files, owner)
            code_id = json.loads(await asyncio.to_thread(state.store.read, result))["code_id"]
            timing_header = result.meta["headers"]["Server-Timing"]
            code = None
        else:
            style = await run_for_client(
                state,
                request,
                lambda checkpoint: engine.resolve_style(source, timings, checkpoint=checkpoint),
            )
            code_id, timing_header, code = style.code_id, timings.header(), style.code
    finally:  # off the loop: unlinking a 90 MB file is not free
        await asyncio.to_thread(remove_upload, source.video)
        await asyncio.to_thread(remove_upload, source.keypoints)
    record = state.store.get("style_code", code_id, owner=owner)
    assert record is not None  # resolve_style stored it
    if code is None:
        code = np.frombuffer(await asyncio.to_thread(state.store.read, record), dtype=CODE_DTYPE)
    document = code_document(record, code)
    if stretches is not None:
        document["segments"] = [
            {
                "start": round(start, 3),
                "end": round(end, 3),
                "id": part.code_id,
                "nearest_styles": engine.nearest(part.code),
            }
            for start, end, part in stretches
        ]
    return JSONResponse(
        document,
        status_code=201,
        headers={"Location": f"/style-code?id={record.id}", "Server-Timing": timing_header},
    )


def style_code_job(source: StyleSource) -> tuple[dict, dict[str, bytes | Path]]:
    """POST /style-code as a job for the workers (with a broker): its spec and input files."""
    files = source.job_files()
    spec = {"kind": "style_code", **source.job_fields(), "files": sorted(files)}
    return spec, files


def run_style_code_job(
    engine: Engine, metrics: Metrics, spec: dict, folder: Path, progress, checkpoint
) -> tuple[bytes, dict]:
    """A style-code job (service/jobs.py's runner): the stored code's id, as JSON."""
    source = StyleSource.from_job(spec, folder)
    timings = Timings()
    style = engine.resolve_style(source, timings, progress, checkpoint)
    metrics.observe_stages(timings.stages)
    data = json.dumps({"code_id": style.code_id}).encode()
    return data, {"media_type": "application/json", "headers": {"Server-Timing": timings.header()}}


@router.get(
    "/style-code",
    summary="A stored style code (?id=) or a library style's code (?style=)",
    operation_id="getStyleCode",
    response_model=StyleCode,
    responses={
        200: {
            "description": "The code.",
            "content": {"application/json": {"example": CODE_EXAMPLE}},
        },
        **responses(400, 401, 404, 500, 503),
    },
)
def get_style_code(
    state: StateDep,
    engine: EngineDep,
    owner: OwnerDep,
    id: Annotated[str | None, Query(max_length=64, description="A stored code's id.")] = None,
    style: Annotated[str | None, Query(max_length=64, description="A library style name.")] = None,
) -> JSONResponse:
    if (id is None) == (style is None):
        raise Problem(
            400,
            "give exactly one of ?id= (a stored code) and ?style= (a library style)",
            kind="conflicting-fields" if id else "missing-field",
            field="id",
        )
    if style is not None:
        code = engine.library_code(style)
        return JSONResponse(
            {
                "id": None,
                "code": [round(float(x), 6) for x in code],
                "source": "library",
                "style": style,
                "created": None,
                "nearest_styles": engine.nearest(code),
                "facts": {},
            }
        )
    assert id is not None  # exactly one of id and style
    record = engine.require_code(id, "id", owner)
    code = np.frombuffer(state.store.read(record), dtype=CODE_DTYPE)
    return JSONResponse(code_document(record, code))


@router.get(
    "/style-codes",
    summary="The stored style codes, newest first (without the numbers)",
    operation_id="listStyleCodes",
    response_model=StyleCodeList,
    responses={
        200: {
            "content": {
                "application/json": {
                    "example": {
                        "total": 1,
                        "style_codes": [
                            {
                                k: CODE_EXAMPLE[k]
                                for k in ("id", "source", "created", "nearest_styles")
                            }
                        ],
                    }
                }
            }
        },
        **responses(401, 422, 500),
    },
)
def list_style_codes(
    state: StateDep,
    owner: OwnerDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> JSONResponse:
    records = state.store.list("style_code", limit=limit, offset=offset, owner=owner)
    return JSONResponse(
        {
            "total": state.store.count("style_code", owner=owner),
            "style_codes": [
                {
                    "id": r.id,
                    "source": r.meta.get("source"),
                    "created": r.created,
                    "nearest_styles": r.meta.get("nearest_styles", []),
                }
                for r in records
            ],
        }
    )


@router.delete(
    "/style-code",
    summary="Delete a stored style code",
    operation_id="deleteStyleCode",
    status_code=204,
    response_class=Response,
    responses=responses(400, 401, 404, 422, 500),
)
def delete_style_code(
    state: StateDep,
    owner: OwnerDep,
    id: Annotated[str, Query(max_length=64, description="The stored code's id.")],
) -> Response:
    if not state.store.delete("style_code", id, owner=owner):
        raise Problem(404, f"no stored style code with id '{id}'", kind="unknown-id", field="id")
    return Response(status_code=204)
