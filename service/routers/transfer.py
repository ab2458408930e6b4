"""POST /transfer (answers the stylized BVH) and the jobs API for long inputs."""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, File, Form, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response

from model import pipeline
from model.options import TransferOptions, build
from model.pipeline import MEDIA_TYPES
from service.dependencies import AppState, EngineDep, OwnerDep, StateDep, require_multipart
from service.engine import Engine, StyleSource, Timings, TransferResult
from service.jobs import Busy, Cancelled, CancelToken
from service.metrics import Metrics
from service.problems import Problem, responses
from service.schemas import Job, multipart_examples
from service.uploads import check_fields, read_bvh, remove_upload, save_keypoints, save_video

router = APIRouter(tags=["transfer"])
log = logging.getLogger(__name__)

BVH_MEDIA_TYPE = "text/plain; charset=utf-8"
MAX_MIX = 8
FIELDS = {
    "bvh",
    "motion_id",
    "video",
    "keypoints",
    "keypoints_fps",
    "style_bvh",
    "style_code_id",
    "style",
    "mix",
    "strength",
    "foot_fix",
    "velocity_warp",
    "in_place",
    "start",
    "end",
    "up",
    "name_map",
    "format",
    "style_start",
    "style_end",
}
STYLE_FIELDS = ("video", "keypoints", "style_bvh", "style_code_id", "style")
UPLOAD_FIELDS = ("video", "keypoints", "style_bvh")


@dataclass
class TransferForm:
    bvh: UploadFile | None
    motion_id: str | None
    video: UploadFile | None
    keypoints: UploadFile | None
    keypoints_fps: float
    style_bvh: UploadFile | None
    style_code_id: str | None
    style: str | None
    mix: str | None
    strength: float
    foot_fix: bool
    velocity_warp: bool
    in_place: bool = False
    start: float | None = None
    end: float | None = None
    up: str = "auto"
    name_map: str | None = None
    format: str = "bvh"
    style_start: float | None = None
    style_end: float | None = None


def transfer_form(
    bvh: Annotated[
        UploadFile | None, File(description="Content: the animation to stylize (BVH).")
    ] = None,
    motion_id: Annotated[
        str | None,
        Form(max_length=64, description="Content: a stored motion's id instead of `bvh`."),
    ] = None,
    video: Annotated[
        UploadFile | None,
        File(
            description="Style: a video of a person moving in the style (mp4, mov, avi, webm, "
            "mkv; at most 60 s by default)."
        ),
    ] = None,
    keypoints: Annotated[
        UploadFile | None,
        File(
            description="Style: 2D keypoints computed elsewhere instead of a video: a zip of "
            "OpenPose BODY_25 JSON files (one per frame), a COCO-17 keypoint JSON, or the "
            "tracks JSON of POST /pose2d."
        ),
    ] = None,
    keypoints_fps: Annotated[
        float,
        Form(
            gt=0,
            le=240,
            description="Frame rate of `keypoints` (OpenPose and COCO files do not say).",
        ),
    ] = 30.0,
    style_bvh: Annotated[
        UploadFile | None, File(description="Style: a BVH performed in the style.")
    ] = None,
    style_code_id: Annotated[
        str | None, Form(max_length=64, description="Style: a stored style code's id.")
    ] = None,
    style: Annotated[
        str | None, Form(max_length=64, description="Style: a library style name (GET /styles).")
    ] = None,
    mix: Annotated[
        str | None,
        Form(
            max_length=2000,
            description="Style: a JSON object of weights over library style names and stored "
            'style code ids, e.g. {"proud": 0.7, "sad": 0.3}. With a `video`, `keypoints` or '
            '`style_bvh` upload, the key "input" stands for that upload\'s style.',
            examples=['{"proud": 0.7, "sad": 0.3}'],
        ),
    ] = None,
    strength: Annotated[
        float,
        Form(
            ge=0.0,
            le=1.0,
            description="0 keeps the content's own style, 1 applies the full target style.",
        ),
    ] = 1.0,
    foot_fix: Annotated[
        bool, Form(description="Pin feet during contacts (paper section 3.1).")
    ] = True,
    velocity_warp: Annotated[
        bool,
        Form(
            description="Retime the output by the style's global velocity (paper eq. 2, "
            "clamped to 0.5-2x). Off by default: the output keeps the content's duration."
        ),
    ] = False,
    in_place: Annotated[
        bool, Form(description="Remove the root's horizontal travel (height and turns stay).")
    ] = False,
    start: Annotated[
        float | None, Form(ge=0, description="Use the content from this second on.")
    ] = None,
    end: Annotated[
        float | None, Form(gt=0, description="Use the content up to this second.")
    ] = None,
    up: Annotated[
        Literal["auto", "y", "z", "x"],
        Form(
            description="The content's up axis: auto detects it from the rest pose and the "
            "motion (a clip whose axis is unclear is refused, 422); the output is written "
            "in the same axis (glTF: always Y-up)."
        ),
    ] = "auto",
    name_map: Annotated[
        str | None,
        Form(
            max_length=20000,
            description="JSON object {canonical joint: the content's joint} (either way "
            "round) for a rig whose names no preset knows; used on the way in and out. A "
            "stored motion (`motion_id`) keeps the map it was stored with.",
            examples=['{"Hips": "pelvis", "Head": "head", "UpperArm_L": "upperarm_l"}'],
        ),
    ] = None,
    format: Annotated[
        Literal["bvh", "glb", "gltf"],
        Form(
            description="The answer's format: BVH in the content's rig, or glTF 2.0 (binary "
            "GLB or JSON with an embedded buffer; Y-up, metres, a skinned skeleton)."
        ),
    ] = "bvh",
    style_start: Annotated[
        float | None,
        Form(ge=0, description="Use the style `video` / `keypoints` from this second on."),
    ] = None,
    style_end: Annotated[
        float | None,
        Form(gt=0, description="Use the style `video` / `keypoints` up to this second."),
    ] = None,
) -> TransferForm:
    return TransferForm(
        bvh,
        motion_id,
        video,
        keypoints,
        keypoints_fps,
        style_bvh,
        style_code_id,
        style,
        mix,
        strength,
        foot_fix,
        velocity_warp,
        in_place,
        start,
        end,
        up,
        name_map,
        format,
        style_start,
        style_end,
    )


def parse_mix(text: str) -> dict[str, float]:
    try:
        mix = json.loads(text)
    except ValueError:
        mix = None
    if not isinstance(mix, dict) or not mix:
        raise Problem(
            422,
            'mix must be a JSON object of weights, e.g. {"proud": 0.7, "sad": 0.3}',
            kind="invalid-field",
            field="mix",
        )
    if len(mix) > MAX_MIX:
        raise Problem(
            422, f"mix has {len(mix)} entries; at most {MAX_MIX}", kind="invalid-field", field="mix"
        )
    for key, weight in mix.items():
        if (
            isinstance(weight, bool)
            or not isinstance(weight, (int, float))
            or not math.isfinite(weight)
            or weight < 0
        ):
            raise Problem(
                422,
                f"mix weight of {key!r} must be a number >= 0",
                kind="invalid-field",
                field="mix",
            )
    if sum(mix.values()) <= 0:
        raise Problem(422, "mix weights must not all be zero", kind="invalid-field", field="mix")
    return {str(k): float(v) for k, v in mix.items()}


@dataclass
class Prepared:
    """A transfer's inputs, checked and copied so a worker can run it after the response."""

    content: bytes | None
    motion_id: str | None
    style: StyleSource
    options: TransferOptions
    format: str

    def cleanup(self) -> None:
        remove_upload(self.style.video)
        remove_upload(self.style.keypoints)

    def job_spec(self) -> tuple[dict, dict[str, bytes | Path]]:
        """What a job stores to run again after a restart: the options, and the input files
        (bytes to write, upload paths to move) by their names in the job's folder."""
        style = self.style
        files: dict[str, bytes | Path] = {}
        if self.content is not None:
            files["content.bvh"] = self.content
        if style.style_bvh is not None:
            files["style.bvh"] = style.style_bvh
        if style.video is not None:
            files["video"] = style.video
        if style.keypoints is not None:
            files["keypoints" + style.keypoints.suffix] = style.keypoints
        spec = {
            "motion_id": self.motion_id,
            "options": self.options.model_dump(mode="json"),
            "format": self.format,
            "keypoints_fps": style.keypoints_fps,
            "code_id": style.code_id,
            "style": style.style,
            "mix": style.mix,
            "style_start": style.style_start,
            "style_end": style.style_end,
            "owner": style.owner,
            "files": sorted(files),
        }
        return spec, files

    @classmethod
    def from_job(cls, spec: dict, folder: Path) -> Prepared:
        files = {name: folder / name for name in spec["files"]}
        keypoints = next((p for n, p in files.items() if n.startswith("keypoints")), None)
        style = StyleSource(
            video=files.get("video"),
            keypoints=keypoints,
            keypoints_fps=spec["keypoints_fps"],
            style_bvh=files["style.bvh"].read_bytes() if "style.bvh" in files else None,
            code_id=spec["code_id"],
            style=spec["style"],
            mix=spec["mix"],
            style_start=spec.get("style_start"),
            style_end=spec.get("style_end"),
            owner=spec["owner"],
        )
        content = files["content.bvh"].read_bytes() if "content.bvh" in files else None
        if "options" in spec:
            options = TransferOptions.model_validate(spec["options"])
        else:  # a job stored before the options model: its three options
            options = build(
                strength=spec.get("strength"),
                foot_fix=spec.get("foot_fix"),
                velocity_warp=spec.get("velocity_warp"),
            )
        return cls(content, spec["motion_id"], style, options, spec.get("format", "bvh"))


def _present(form: TransferForm, name: str) -> bool:
    value = getattr(form, name)
    return value is not None and value != ""


async def prepare(
    request: Request, form: TransferForm, state: AppState, engine: Engine, owner: str
) -> Prepared:
    await check_fields(request, FIELDS)
    # Content: exactly one of bvh, motion_id.
    if _present(form, "bvh") == _present(form, "motion_id"):
        both = _present(form, "bvh")
        raise Problem(
            400,
            "give the content either as a 'bvh' file or as a 'motion_id', "
            + ("not both" if both else "one of them is missing"),
            kind="conflicting-fields" if both else "missing-field",
            field="bvh",
        )
    stored: dict = {}
    if form.motion_id:
        stored = engine.require_motion(form.motion_id, owner).meta
    # One model checks the options for the API and the CLI (model/options.py); a stored
    # motion's name map and up axis apply unless the request gives its own.
    options = build(
        strength=form.strength,
        foot_fix=form.foot_fix,
        velocity_warp=form.velocity_warp,
        in_place=form.in_place,
        start=form.start,
        end=form.end,
        up=form.up if form.up != "auto" else stored.get("up"),
        name_map=form.name_map or stored.get("name_map"),
    )
    # Style: exactly one source; mix may combine with one upload (as "input").
    given = [f for f in STYLE_FIELDS if _present(form, f)]
    mix = parse_mix(form.mix) if form.mix else None
    uploads = [f for f in given if f in UPLOAD_FIELDS]
    if mix is not None:
        others = [f for f in given if f not in UPLOAD_FIELDS] + uploads[1:]
        if others:
            raise Problem(
                400,
                f"'mix' names its styles itself; drop {others[0]!r} (or put it into the mix)",
                kind="conflicting-fields",
                field=others[0],
            )
        if ("input" in mix) != bool(uploads):
            raise Problem(
                400,
                'the mix key "input" and an uploaded video, keypoints or '
                "style_bvh go together: give both or neither",
                kind="conflicting-fields",
                field="mix",
            )
        engine.require_mix_keys(mix, owner)
    elif len(given) != 1:
        raise Problem(
            400,
            "give exactly one style: a 'video', 'keypoints', a 'style_bvh', a "
            "'style_code_id', a library 'style' or a 'mix'"
            + (f" (got {', '.join(given)})" if given else ""),
            kind="conflicting-fields" if given else "missing-field",
            field=given[1] if given else "video",
        )
    if form.style:
        engine.require_style(form.style)
    if form.style_code_id:
        engine.require_code(form.style_code_id, owner=owner)

    content = await read_bvh(form.bvh, "bvh") if form.bvh is not None else None
    style_bvh = await read_bvh(form.style_bvh, "style_bvh") if form.style_bvh else None
    tmp = state.settings.tmp_dir
    video = await save_video(form.video, "video", tmp) if form.video else None
    try:
        keypoints = (
            await save_keypoints(
                form.keypoints, "keypoints", tmp, state.settings.max_keypoint_files
            )
            if form.keypoints
            else None
        )
    except BaseException:
        remove_upload(video)
        raise
    source = StyleSource(
        video=video,
        keypoints=keypoints,
        keypoints_fps=form.keypoints_fps,
        style_bvh=style_bvh,
        code_id=form.style_code_id or None,
        style=form.style or None,
        mix=mix,
        style_start=form.style_start,
        style_end=form.style_end,
        owner=owner,
    )
    return Prepared(content, form.motion_id or None, source, options, form.format)


def run_transfer(
    engine: Engine,
    job: Prepared,
    timings: Timings,
    progress=None,
    checkpoint: Callable[[], None] | None = None,
) -> TransferResult:
    content = job.content
    if content is None:
        assert job.motion_id is not None  # prepare() required one of the two
        content = engine.stored_motion_bytes(job.motion_id, job.style.owner)
    kwargs: dict = {} if progress is None else {"progress": progress}
    if checkpoint is not None:
        kwargs["checkpoint"] = checkpoint
    return engine.transfer(
        content, job.style, options=job.options, fmt=job.format, timings=timings, **kwargs
    )


def run_job(engine: Engine, metrics: Metrics, spec: dict, folder: Path, progress, checkpoint):
    """A stored transfer job (service/jobs.py's runner): its result and the headers to keep."""
    timings = Timings()
    result = run_transfer(engine, Prepared.from_job(spec, folder), timings, progress, checkpoint)
    metrics.observe_stages(timings.stages)
    meta = {"headers": result_headers(result, timings.header())}
    return result.data, {**meta, "media_type": result.media_type}


async def run_for_client(state: AppState, request: Request, fn: Callable, *args):
    """fn(*args, checkpoint) on a worker. When the client hangs up, checkpoint() raises at
    the work's next stage boundary, so the worker is free for requests someone awaits."""
    token = CancelToken()

    def work():
        token.check()  # the client left while this waited in the queue
        return fn(*args, token.check)

    async def watch() -> None:
        # After the body, the next message is http.disconnect: when the client goes, or
        # once the response is sent.
        while (await request.receive())["type"] != "http.disconnect":
            pass
        if not token.cancelled:
            token.cancel()
            state.metrics.cancelled.inc()

    watcher = asyncio.create_task(watch())
    try:
        return await state.pool.run(work)
    except Busy as exc:
        raise busy_problem(state, exc) from None
    except Cancelled:
        log.info("%s: the client hung up; the work stopped", request.url.path)
        raise Problem(
            499, "the client closed the request", kind="cancelled", title="Client Closed Request"
        ) from None
    finally:
        watcher.cancel()


def result_headers(result: TransferResult, timing_header: str) -> dict[str, str]:
    info = result.info
    headers = {
        "Content-Disposition": f'attachment; filename="stylized.{result.format}"',
        "Server-Timing": timing_header,
        "X-Style-Source": result.style.source,
        "X-Up-Axis": str(info.get("up_axis", "Y")),
        "X-Frame-Range": "{}-{}".format(*info.get("frame_range", [0, 0])),
        "X-Frames": str(info.get("frames_out", "")),
    }
    if result.style.code_id:
        headers["X-Style-Code-Id"] = result.style.code_id
    if result.style.source == "library":
        headers["X-Style"] = result.style.facts.get("style", "")
    facts = result.style.facts
    if "frame_range" in facts:
        headers["X-Style-Frame-Range"] = "{}-{}".format(*facts["frame_range"])
        headers["X-Style-Confidence"] = f"{facts['confidence']:.3f}"
    if result.content_facts.get("rig"):
        headers["X-Content-Rig"] = result.content_facts["rig"]
    return headers


def busy_problem(state: AppState, exc: Busy) -> Problem:
    state.metrics.rejected.inc()
    return Problem(
        503,
        f"all {state.pool.workers} workers are busy and the queue is full; "
        f"retry in {exc.retry_after} s",
        kind="busy",
        headers={"Retry-After": str(exc.retry_after)},
    )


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
}
BVH_EXAMPLE = (
    "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition "
    "Zposition Zrotation Xrotation Yrotation\n\t...\n}\nMOTION\nFrames: 120\n"
    "Frame Time: 0.0333333\n..."
)

RESULT_CONTENT = {
    BVH_MEDIA_TYPE: {"schema": {"type": "string"}, "example": BVH_EXAMPLE},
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
