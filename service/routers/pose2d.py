"""POST /pose2d: the 2D keypoints the style encoder sees, for previews and checks."""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Depends, File, Request, UploadFile
from fastapi.responses import JSONResponse

from service.client_work import run_for_client
from service.dependencies import EngineDep, StateDep, require_multipart
from service.engine import Timings
from service.form import UploadRoute
from service.problems import Problem, responses
from service.schemas import Tracks, multipart_examples
from service.uploads import check_fields, remove_upload, save_video

router = APIRouter(tags=["pose2d"], route_class=UploadRoute)

TRACKS_EXAMPLE = {
    "fps": 23.976,
    "width": 720,
    "height": 720,
    "model": "blazepose_full_int8",
    "joints": ["nose", "left_eye_inner", "...", "left_shoulder", "right_shoulder", "..."],
    "frames": [[[361.2, 102.5, 0.99], [365.0, 95.1, 0.98], "..."], None, "..."],
    "person_found": [True, False, "..."],
    "interpolated": [False, False, "..."],
    "times": [0.0, 0.041708, "..."],
}


@router.post(
    "/pose2d",
    summary="2D keypoint tracks of the person in a video (the `stylize pose2d` JSON)",
    operation_id="trackPose2d",
    response_model=Tracks,
    responses={
        200: {
            "description": "One entry per decoded frame at the source frame rate, "
            "x and y in source pixels.",
            "content": {"application/json": {"example": TRACKS_EXAMPLE}},
        },
        **responses(400, 401, 413, 415, 422, 500, 503),
    },
    dependencies=[Depends(require_multipart)],
    openapi_extra=multipart_examples(
        {"video": {"summary": "A video", "value": {"video": "(clip.mp4)"}}}
    ),
)
async def pose2d(
    state: StateDep,
    engine: EngineDep,
    request: Request,
    video: Annotated[UploadFile | None, File(description="mp4, mov, avi, webm or mkv.")] = None,
) -> JSONResponse:
    await check_fields(request, {"video"})
    if video is None:
        raise Problem(400, "send the video in a 'video' field", kind="missing-field", field="video")
    path = await save_video(video, "video", state.settings.tmp_dir)
    timings = Timings()

    def track(checkpoint) -> dict:
        with timings.stage("pose2d"):
            return engine.track(path, checkpoint=checkpoint).to_dict()

    try:
        tracks = await run_for_client(state, request, track)
    finally:  # off the loop: unlinking a 90 MB file is not free
        await asyncio.to_thread(remove_upload, path)
    return JSONResponse(tracks, headers={"Server-Timing": timings.header()})
