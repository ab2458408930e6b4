"""Stored content motions: upload a BVH once, stylize it many times by id."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, File, Form, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response

from model.options import build
from motion import up_axis
from service.client_work import run_for_client
from service.dependencies import AppState, OwnerDep, StateDep, require_multipart
from service.engine import motion_facts, parse_bvh
from service.errors import about_field
from service.form import UploadRoute
from service.problems import Problem, responses
from service.routers.transfer import BVH_EXAMPLE, BVH_MEDIA_TYPE
from service.schemas import Motion, MotionList, multipart_examples
from service.storage import Record
from service.uploads import check_fields, display_name, read_bvh

router = APIRouter(tags=["motions"], route_class=UploadRoute)

MOTION_EXAMPLE = {
    "id": "9f86d081884c7d659a2feaa0c55ad015",
    "name": "walk.bvh",
    "rig": "cmu",
    "joints": 31,
    "frames": 150,
    "fps": 120.0,
    "duration": 1.25,
    "up_axis": "Y",
    "name_map": None,
    "size": 58213,
    "created": 1765609200.0,
}


def motion_document(record: Record) -> dict:
    meta = record.meta
    return {
        "id": record.id,
        "name": meta.get("name"),
        "rig": meta.get("rig"),
        "joints": meta.get("joints"),
        "frames": meta.get("frames"),
        "fps": meta.get("fps"),
        "duration": meta.get("duration"),
        "up_axis": meta.get("up_axis"),
        "name_map": meta.get("name_map"),
        "size": record.size,
        "created": record.created,
    }


@router.post(
    "/motions",
    summary="Store a content motion (BVH); answers its id and facts",
    operation_id="uploadMotion",
    status_code=201,
    response_model=Motion,
    responses={
        201: {
            "description": "Stored: every upload gets its own id (and its own name).",
            "content": {"application/json": {"example": MOTION_EXAMPLE}},
        },
        **responses(400, 401, 413, 415, 422, 500, 503),
    },
    dependencies=[Depends(require_multipart)],
    openapi_extra=multipart_examples(
        {"bvh": {"summary": "A BVH file", "value": {"bvh": "(walk.bvh)"}}}
    ),
)
async def create_motion(
    state: StateDep,
    owner: OwnerDep,
    request: Request,
    bvh: Annotated[UploadFile | None, File(description="The BVH file.")] = None,
    name_map: Annotated[
        str | None,
        Form(
            max_length=20000,
            description="JSON {canonical joint: joint} for a rig no preset knows; kept with "
            "the motion and used by every POST /transfer of its `motion_id`.",
        ),
    ] = None,
    up: Annotated[
        Literal["auto", "y", "z", "x"],
        Form(description="The file's up axis (auto: detected); kept with the motion."),
    ] = "auto",
) -> JSONResponse:
    await check_fields(request, {"bvh", "name_map", "up"})
    if bvh is None:
        raise Problem(400, "send the BVH file in a 'bvh' field", kind="missing-field", field="bvh")
    options = build(name_map=name_map, up=up)
    data = await read_bvh(bvh, "bvh")

    def parse_and_store(checkpoint) -> Record:
        motion = parse_bvh(data, "bvh", state.settings)
        facts = motion_facts(motion, require_rig=True, name_map=options.name_map)
        with about_field("bvh"):
            axis = up_axis.detect(motion, options.name_map, options.up_axis)
        checkpoint()
        meta = {**facts, "name": display_name(bvh.filename), "up_axis": axis.axis}
        if options.name_map is not None or options.up_axis is not None:
            meta.update(name_map=options.name_map, up=options.up)
        # Every upload is its own record with a fresh id (and its owner), map or not.
        return state.store.put("motion", data, meta, owner=owner)

    record = await run_for_client(state, request, parse_and_store)
    return JSONResponse(
        motion_document(record), status_code=201, headers={"Location": f"/motions/{record.id}"}
    )


@router.get(
    "/motions",
    summary="The stored motions, newest first",
    operation_id="listMotions",
    response_model=MotionList,
    responses={
        200: {
            "content": {"application/json": {"example": {"total": 1, "motions": [MOTION_EXAMPLE]}}}
        },
        **responses(401, 422, 500),
    },
)
def list_motions(
    state: StateDep,
    owner: OwnerDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> JSONResponse:
    records = state.store.list("motion", limit=limit, offset=offset, owner=owner)
    total = state.store.count("motion", owner=owner)
    return JSONResponse({"total": total, "motions": [motion_document(r) for r in records]})


def _record(state: AppState, motion_id: str, owner: str) -> Record:
    record = state.store.get("motion", motion_id, owner=owner)
    if record is None:
        raise Problem(
            404, f"no stored motion with id '{motion_id}'; see GET /motions", kind="unknown-id"
        )
    return record


@router.get(
    "/motions/{motion_id}",
    summary="A stored motion's BVH, as uploaded",
    operation_id="getMotion",
    response_class=Response,
    responses={
        200: {
            "description": "The BVH.",
            "content": {BVH_MEDIA_TYPE: {"schema": {"type": "string"}, "example": BVH_EXAMPLE}},
        },
        **responses(401, 404, 500),
    },
)
def get_motion(motion_id: str, state: StateDep, owner: OwnerDep) -> Response:
    record = _record(state, motion_id, owner)
    return Response(
        state.store.read(record),
        media_type=BVH_MEDIA_TYPE,
        headers={"Content-Disposition": f'attachment; filename="{record.id}.bvh"'},
    )


@router.delete(
    "/motions/{motion_id}",
    summary="Delete a stored motion",
    status_code=204,
    operation_id="deleteMotion",
    response_class=Response,
    responses=responses(401, 404, 500),
)
def delete_motion(motion_id: str, state: StateDep, owner: OwnerDep) -> Response:
    if not state.store.delete("motion", motion_id, owner=owner):
        raise Problem(404, f"no stored motion with id '{motion_id}'", kind="unknown-id")
    return Response(status_code=204)
