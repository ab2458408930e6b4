"""Stored content motions: upload a BVH once, stylize it many times by id."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, File, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response

from service.dependencies import AppState, OwnerDep, StateDep, require_multipart
from service.engine import motion_facts, parse_bvh
from service.problems import Problem, responses
from service.routers.transfer import BVH_EXAMPLE, BVH_MEDIA_TYPE, run_for_client
from service.schemas import Motion, MotionList, multipart_examples
from service.storage import Record
from service.uploads import check_fields, display_name, read_bvh

router = APIRouter(tags=["motions"])

MOTION_EXAMPLE = {
    "id": "9f86d081884c7d659a2feaa0c55ad015",
    "name": "walk.bvh",
    "rig": "cmu",
    "joints": 31,
    "frames": 150,
    "fps": 120.0,
    "duration": 1.25,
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
) -> JSONResponse:
    await check_fields(request, {"bvh"})
    if bvh is None:
        raise Problem(400, "send the BVH file in a 'bvh' field", kind="missing-field", field="bvh")
    data = await read_bvh(bvh, "bvh")

    def parse_and_store(checkpoint) -> Record:
        motion = parse_bvh(data, "bvh", state.settings)
        facts = motion_facts(motion, require_rig=True)
        checkpoint()
        meta = {**facts, "name": display_name(bvh.filename)}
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
