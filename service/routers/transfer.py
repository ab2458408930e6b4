"""POST /transfer (answers the stylized BVH) and the jobs API for long inputs."""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import JSONResponse, Response

from model import pipeline
from model.pipeline import MEDIA_TYPES
from service.client_work import busy_problem, queue_problem, run_for_client, run_in_worker
from service.dependencies import AppState, EngineDep, OwnerDep, StateDep, require_multipart
from service.engine import Timings
from service.form import UploadRoute
from service.jobs import Busy, QueueUnavailable
from service.problems import Problem, responses
from service.schemas import Job, multipart_examples
from service.transfer_form import TransferForm, prepare, transfer_form
from service.transfer_job import result_headers, run_transfer

router = APIRouter(tags=["transfer"], route_class=UploadRoute)
log = logging.getLogger(__name__)

BVH_MEDIA_TYPE = "text/plain; charset=utf-8"
TRANSFER_HEADERS = {
    "Server-Timing": {
        "description": "Milliseconds per stage: parse, pose2d, style, transfer, write, total.",
        "schema": {"type": "string"},
        "example": "parse;dur=21.0, pose2d;dur=1210.4, style;dur=40.2, "
        "transfer;dur=350.7, write;dur=12.1, total;dur=1634.4",
    },
    "X-Style-Code-Id": {
        "description": "Id of the stored style code used (GET /style-code?id=)"
        "; absent for a plain library style.",
        "schema": {"type": "string"},
    },
    "X-Style-Source": {
        "description": "video, keypoints, bvh, mix, library or the source of the stored code.",
        "schema": {"type": "string"},
    },
    "Content-Disposition": {
        "schema": {"type": "string"},
        "example": 'attachment; filename="stylized.bvh"',
    },
    "X-Up-Axis": {
        "description": "The content's up axis, detected or given (the BVH is written in it).",
        "schema": {"type": "string", "enum": ["X", "Y", "Z"]},
    },
    "X-Frame-Range": {
        "description": "The content frames used, first-stop (stop exclusive; start/end).",
        "schema": {"type": "string"},
        "example": "0-150",
    },
    "X-Frames": {
        "description": "Frames in the answer (the content's count unless velocity_warp).",
        "schema": {"type": "string"},
    },
    "X-Trim-Warning": {
        "description": "Present when `end` lies past the content's end: the content was used "
        "up to its end (X-Frame-Range says which frames), and this says so with the "
        "content's length. A `start` past the end is a 422 naming `start`.",
        "schema": {"type": "string"},
        "example": "end 10 s is past the content's end (1.250 s, 150 frames): the content is "
        "used up to its end",
    },
    "X-Style-Frame-Range": {
        "description": "The style video's (or keypoints') frames the code was read from, "
        "first-stop: within style_start/style_end, one shot, one person, confidently seen; "
        "absent for other styles.",
        "schema": {"type": "string"},
        "example": "12-160",
    },
    "X-Style-Confidence": {
        "description": "How sure the style code is (0-1): the keypoint confidence of the "
        "frames used times how well the clip's half-second windows agree.",
        "schema": {"type": "string"},
        "example": "0.871",
    },
    "X-Timeline": {
        "description": "With timeline=auto: the segments used, a JSON list of "
        '{"start", "style_code_id", "blend"} (a `timeline` for another transfer).',
        "schema": {"type": "string"},
        "example": '[{"start":0.0,"style_code_id":"5be2f0c1d3a4b5c6d7e8f90112233445","blend":0.5}]',
    },
    "X-Variations": {
        "description": "With `variations`: how many files the zip holds.",
        "schema": {"type": "string"},
        "example": "4",
    },
    "X-Seed": {
        "description": "With `variations`: the seed used (0 unless `seed` was given).",
        "schema": {"type": "string"},
        "example": "0",
    },
}
BVH_EXAMPLE = (
    "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition "
    "Zposition Zrotation Xrotation Yrotation\n\t...\n}\nMOTION\nFrames: 120\n"
    "Frame Time: 0.0333333\n..."
)

RESULT_CONTENT = {
    BVH_MEDIA_TYPE: {"schema": {"type": "string"}, "example": BVH_EXAMPLE},
    "application/zip": {"schema": {"type": "string", "format": "binary"}},
    "model/gltf-binary": {"schema": {"type": "string", "format": "binary"}},
    "model/gltf+json": {"schema": {"$ref": "#/components/schemas/GltfDocument"}},
}


# Request body examples: a file field's value stands for the file uploaded there.
TRANSFER_EXAMPLES = {
    "video": {
        "summary": "A BVH in the style of a video",
        "value": {"bvh": "(walk.bvh)", "video": "(clip.mp4)", "strength": 1.0},
    },
    "library": {
        "summary": "A stored motion in a library style, at 70 %",
        "value": {
            "motion_id": "9f86d081884c7d659a2feaa0c55ad015",
            "style": "proud",
            "strength": 0.7,
            "foot_fix": True,
            "velocity_warp": False,
        },
    },
    "timeline": {
        "summary": "Proud for 4 s, then a half-second crossfade into exhausted",
        "value": {
            "bvh": "(walk.bvh)",
            "timeline": '[{"start": 0, "style": "proud"}, '
            '{"start": 4, "style": "exhausted", "blend": 0.5}]',
        },
    },
    "variations": {
        "summary": "Eight elderly walks that do not move in lockstep (a zip)",
        "value": {"bvh": "(walk.bvh)", "style": "elderly", "variations": 8, "seed": 7},
    },
    "mix": {
        "summary": "Half a library style, half a stored style code",
        "value": {
            "bvh": "(walk.bvh)",
            "mix": '{"proud": 0.5, "5be2f0c1d3a4b5c6d7e8f90112233445": 0.5}',
        },
    },
}


@router.post(
    "/transfer",
    summary="Stylize an animation: the content BVH performed in the style of a video",
    operation_id="transfer",
    response_class=Response,
    responses={
        200: {
            "description": "The stylized motion, in the content's own rig, up axis and frame "
            "time: BVH, or glTF 2.0 with `format`.",
            "content": RESULT_CONTENT,
            "headers": TRANSFER_HEADERS,
        },
        **responses(400, 401, 404, 413, 415, 422, 500, 503),
    },
    dependencies=[Depends(require_multipart)],
    openapi_extra=multipart_examples(TRANSFER_EXAMPLES),
)
async def transfer(
    state: StateDep,
    engine: EngineDep,
    owner: OwnerDep,
    request: Request,
    form: Annotated[TransferForm, Depends(transfer_form)],
) -> Response:
    prepared = await prepare(request, form, state, engine, owner)
    if state.jobs.queue is not None:  # the workers compute it
        spec, files = prepared.job_spec()
        try:
            record = await run_in_worker(state, request, spec, files, owner)
        finally:
            await asyncio.to_thread(prepared.cleanup)
        data = await asyncio.to_thread(state.store.read, record)
        return Response(data, media_type=record.meta["media_type"], headers=record.meta["headers"])
    timings = Timings()
    try:
        result = await run_for_client(
            state,
            request,
            lambda checkpoint: run_transfer(engine, prepared, timings, None, checkpoint),
        )
    finally:
        await asyncio.to_thread(prepared.cleanup)
    state.metrics.observe_stages(timings.stages)
    log.info(
        "transfer: %s frames, style %s: %s",
        result.content_facts.get("frames"),
        result.style.source,
        timings.header(),
    )
    return Response(
        result.data, media_type=result.media_type, headers=result_headers(result, timings.header())
    )


JOB_EXAMPLE = {
    "id": "j3f1c2a9b8e7d6c5b4a39281",
    "state": "running",
    "stage": "pose2d",
    "progress": 0.35,
    "error": None,
    "result": None,
    "created": 1765609200.0,
    "finished": None,
    "expires": None,
}


@router.post(
    "/jobs/transfer",
    summary="Start a transfer in the background (for long videos); poll GET /jobs/{id}",
    operation_id="startTransferJob",
    status_code=202,
    response_model=Job,
    responses={
        202: {
            "description": "Accepted; the job's state.",
            "content": {"application/json": {"example": JOB_EXAMPLE}},
        },
        **responses(400, 401, 404, 413, 415, 422, 500, 503),
    },
    dependencies=[Depends(require_multipart)],
    tags=["jobs"],
    openapi_extra=multipart_examples(TRANSFER_EXAMPLES),
)
async def start_job(
    state: StateDep,
    engine: EngineDep,
    owner: OwnerDep,
    request: Request,
    form: Annotated[TransferForm, Depends(transfer_form)],
) -> JSONResponse:
    prepared = await prepare(request, form, state, engine, owner)
    spec, files = prepared.job_spec()
    try:
        # Off the loop: it writes and fsyncs the inputs before answering 202.
        job = await asyncio.to_thread(state.jobs.submit, spec, files, owner)
    except Busy as exc:
        raise busy_problem(state, exc) from None
    except QueueUnavailable:
        raise queue_problem() from None
    finally:
        await asyncio.to_thread(prepared.cleanup)  # what the job did not take
    return JSONResponse(job.public(), status_code=202, headers={"Location": f"/jobs/{job.id}"})


def _job(state: AppState, job_id: str, owner: str):
    job = state.jobs.get(job_id, owner)
    if job is None:
        raise Problem(404, f"no job with id '{job_id}'", kind="unknown-id")
    if job.state == "expired":
        raise Problem(
            410,
            f"job '{job_id}' finished and its result expired at "
            f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(job.expires))} (results are "
            f"kept {state.settings.job_result_ttl_seconds:g} s); submit it again",
            kind="expired",
        )
    return job


@router.get(
    "/jobs/{job_id}",
    summary="A job's state, stage, progress 0..1, error and result link",
    operation_id="getJob",
    response_model=Job,
    responses={
        200: {"description": "The job.", "content": {"application/json": {"example": JOB_EXAMPLE}}},
        **responses(401, 404, 410, 500),
    },
    tags=["jobs"],
)
def get_job(job_id: str, state: StateDep, owner: OwnerDep) -> JSONResponse:
    return JSONResponse(_job(state, job_id, owner).public())


@router.get(
    "/jobs/{job_id}/result",
    summary="A finished job's stylized BVH",
    operation_id="getJobResult",
    response_class=Response,
    responses={
        200: {
            "description": "The stylized motion (BVH, or glTF with `format`).",
            "content": RESULT_CONTENT,
            "headers": TRANSFER_HEADERS,
        },
        **responses(401, 404, 409, 410, 422, 500),
    },
    tags=["jobs"],
)
def get_job_result(
    job_id: str,
    state: StateDep,
    owner: OwnerDep,
    format: Annotated[
        Literal["bvh", "glb", "gltf"] | None,
        Query(description="Convert a BVH result to this format (default: as it was made)."),
    ] = None,
) -> Response:
    record = state.store.get("result", job_id, owner=owner)
    if record is None:
        job = _job(state, job_id, owner)
        raise Problem(
            409,
            f"job '{job_id}' is {job.state}, it has no result"
            + (f": {job.error['detail']}" if job.error else " yet"),
            kind="not-done",
        )
    data = state.store.read(record)
    media_type = record.meta.get("media_type", BVH_MEDIA_TYPE)
    headers = dict(record.meta.get("headers", {}))
    if format is not None and MEDIA_TYPES[format] != media_type:
        if media_type != BVH_MEDIA_TYPE:
            raise Problem(
                409, "only a BVH result converts to another format", kind="not-done", field="format"
            )
        # The page previews the BVH and offers it as GLB too, without a second transfer.
        motion = pipeline.read_motion(data)
        data = pipeline.output_bytes(motion, format, headers.get("X-Up-Axis"))
        media_type = MEDIA_TYPES[format]
        headers["Content-Disposition"] = f'attachment; filename="stylized.{format}"'
    return Response(data, media_type=media_type, headers=headers)
