"""Response models: what each JSON endpoint answers, for the OpenAPI schema (and examples).

The routers build their documents as plain dicts and answer them as JSONResponse, so these
models document the JSON rather than produce it (FastAPI does not re-serialise a Response)
and the bytes on the wire stay exactly what the handlers wrote (validating through a model
would, for one, turn model.json's `"fps": 30` in /version into `30.0`). Field order here is
the key order of those documents; tests/service/test_responses.py checks real answers
against them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.json_schema import JsonDict, SkipJsonSchema


def _drop_default(schema: JsonDict) -> None:
    schema.pop("default", None)


def left_out_unless(description: str, **kwargs: Any) -> Any:
    """A member that is absent (never null) where it does not apply.

    Typed `X | SkipJsonSchema[None]` with this default: the schema says "X, not required".
    """
    return Field(None, description=description, json_schema_extra=_drop_default, **kwargs)


# --------------------------------------------------------------------------- errors


class Problem(BaseModel):
    """An RFC 9457 problem document (`application/problem+json`): every error looks so."""

    # RFC 9457 allows extension members; the service adds only `field` today.
    model_config = ConfigDict(extra="allow")

    type: str = Field(
        description="A tag URI naming the kind of problem, or `about:blank`.",
        examples=["tag:stylize,2026:problem/invalid-bvh"],
    )
    title: str = Field(description="The HTTP status phrase.", examples=["Unprocessable Content"])
    status: int = Field(description="The HTTP status code.", examples=[422])
    detail: str = Field(
        description="What went wrong, in words a user can act on.",
        examples=["'bvh' is not a readable BVH file: line 12: expected 6 values, got 5"],
    )
    instance: str | SkipJsonSchema[None] = left_out_unless(
        "The path of the request that failed (absent in a job's `error`).", examples=["/transfer"]
    )
    field: str | SkipJsonSchema[None] = left_out_unless(
        "The form or query field concerned, when there is one.", examples=["bvh"]
    )


# --------------------------------------------------------------------------- system


class Health(BaseModel):
    status: Literal["ok"] = Field(description="Always `ok` while the process answers.")


class Readiness(BaseModel):
    status: Literal["ready"] = Field(description="`ready` once the models are loaded.")
    ready_seconds: float | None = Field(
        description="Seconds from start until the models were loaded."
    )


class ModelInfo(BaseModel):
    styles: int = Field(description="Number of library styles.")
    keypoints: str | None = Field(description="The 2D keypoint model.")
    format: str | None = Field(description="Format of the model bundle (model.json).")
    fps: float | None = Field(
        description="Frame rate the model works at, as model.json gives it (may be an integer)."
    )
    iteration: int | None = Field(description="Training iteration of the exported weights.")
    untrained: bool = Field(description="True for a model exported without training (tests only).")


class Version(BaseModel):
    service: str = Field(description="The service's version.")
    python: str = Field(description="The Python version.")
    onnxruntime: str = Field(description="The onnxruntime version.")
    model: ModelInfo | None = Field(description="The loaded model; null while loading.")
    ready: bool = Field(description="Whether the models are loaded.")


class LibraryStyle(BaseModel):
    name: str = Field(description="The style's name, for `style` and `mix`.")


class StyleList(BaseModel):
    styles: list[LibraryStyle] = Field(
        description="The styles the model was trained on, in alphabetical order."
    )


# --------------------------------------------------------------------------- motions


class Motion(BaseModel):
    id: str = Field(description="The motion's id (from its content: the same file, the same id).")
    name: str | None = Field(description="The uploaded file name, for display only.")
    rig: str | None = Field(description="The recognised rig.")
    joints: int | None = Field(description="Number of joints.")
    frames: int | None = Field(description="Number of frames.")
    fps: float | None = Field(description="Frames per second.")
    duration: float | None = Field(description="Length in seconds.")
    up_axis: str | None = Field(description="The file's up axis (X, Y or Z), detected or given.")
    name_map: dict[str, str] | None = Field(
        description="The name map it was stored with (used by every transfer of it), or null."
    )
    size: int = Field(description="Size of the BVH file in bytes.")
    created: float = Field(description="When it was stored, in Unix seconds.")


class MotionList(BaseModel):
    total: int = Field(description="Number of stored motions, over all pages.")
    motions: list[Motion] = Field(description="This page of motions, newest first.")


# --------------------------------------------------------------------------- style codes


class NearestStyle(BaseModel):
    style: str = Field(description="A library style.")
    distance: float = Field(description="Euclidean distance between the codes.")


class StyleSegment(BaseModel):
    start: float = Field(description="Where the stretch starts, seconds of the style clip.")
    end: float = Field(description="Where it ends, seconds of the style clip.")
    id: str = Field(description="Its own stored code's id (a timeline's `style_code_id`).")
    nearest_styles: list[NearestStyle] = Field(description="The closest library styles.")


class StyleCode(BaseModel):
    id: str | None = Field(description="The stored code's id; null for a library style.")
    code: list[float] = Field(description="The style code (the model's style vector).")
    source: str | None = Field(
        description="Where it came from: video, keypoints, bvh, mix or library."
    )
    style: str | SkipJsonSchema[None] = left_out_unless(
        "The library style's name; present only when `source` is library."
    )
    created: float | None = Field(
        description="When it was stored, in Unix seconds; null for a library style."
    )
    nearest_styles: list[NearestStyle] = Field(
        description="The closest library styles, closest first."
    )
    facts: dict[str, Any] = Field(
        description="About the input: frames, fps, width, height, "
        "person_frames, frame_range ([first, stop) frames the code was read from: one "
        "shot, one person, confidently seen, within style_start/style_end) and confidence "
        "(0-1: keypoint confidence times how well the clip's windows agree) for a video "
        "or keypoints; rig, joints, "
        "frames, fps and duration for a BVH; the weights for a mix; "
        "empty for a library style."
    )
    segments: list[StyleSegment] | SkipJsonSchema[None] = left_out_unless(
        "With `segments=true`: the stable stretches of a video (or keypoints) whose style "
        "changes, each with its own stored code; one stretch for a steady clip."
    )


class StyleCodeSummary(BaseModel):
    id: str = Field(description="The stored code's id.")
    source: str | None = Field(description="video, keypoints, bvh or mix.")
    created: float = Field(description="When it was stored, in Unix seconds.")
    nearest_styles: list[NearestStyle] = Field(description="The closest library styles.")


class StyleCodeList(BaseModel):
    total: int = Field(description="Number of stored codes, over all pages.")
    style_codes: list[StyleCodeSummary] = Field(
        description="This page of codes, newest first, without the numbers."
    )


# --------------------------------------------------------------------------- jobs


class Job(BaseModel):
    id: str = Field(description="The job's id.")
    state: Literal["queued", "running", "done", "failed"] = Field(description="Where it is.")
    stage: str = Field(
        description="The stage it is in (the last one, once failed): queued, "
        "running, parse, pose2d, style, transfer, write or done."
    )
    progress: float = Field(description="From 0 to 1.")
    error: Problem | None = Field(description="Why it failed: a problem document.")
    result: str | None = Field(description="Link to the stylized BVH once done.")
    created: float = Field(description="When it was submitted, in Unix seconds.")
    finished: float | None = Field(description="When it finished, in Unix seconds.")
    expires: float | None = Field(description="When its result is deleted, in Unix seconds.")


# --------------------------------------------------------------------------- glTF


class GltfDocument(BaseModel):
    """A glTF 2.0 document (POST /transfer with format=gltf): the joints as nodes, a skin
    and mesh, one animation; its buffer is embedded as a data: URI. See the glTF 2.0 spec."""

    model_config = ConfigDict(extra="allow")

    asset: dict[str, Any] = Field(description='{"version": "2.0", "generator": "stylize"}.')
    nodes: list[dict[str, Any]] = Field(description="One node per joint, then the mesh's.")
    skins: list[dict[str, Any]] = Field(description="One skin listing every joint node.")
    animations: list[dict[str, Any]] = Field(description="One animation: TRS channels.")


# --------------------------------------------------------------------------- 2D keypoints


class Tracks(BaseModel):
    """The tracks JSON of `stylize pose2d`: one entry per decoded frame of the video."""

    fps: float = Field(description="The video's frame rate.")
    width: int = Field(description="Frame width in pixels.")
    height: int = Field(description="Frame height in pixels.")
    model: str = Field(description="The keypoint model.")
    joints: list[str] = Field(description="Keypoint names, in the order of each frame's entries.")
    frames: list[list[list[float]] | None] = Field(
        description="Per frame, [x, y, confidence] per keypoint in source pixels (0, 0, 0 "
        "for a missing one); null where no person was found."
    )
    person_found: list[bool] = Field(description="Per frame, whether a person was found.")
    interpolated: list[bool] = Field(
        description="Per frame, whether its keypoints fill a short gap (low confidence)."
    )
    times: list[float] = Field(
        description="Per frame, its timestamp in seconds (variable frame rates keep theirs)."
    )


# --------------------------------------------------------------------------- request examples


def multipart_examples(examples: dict[str, dict]) -> dict:
    """A route's openapi_extra: named examples of its multipart request body.

    Each example is {"summary", "value"}; in a value, a file field's text stands for the
    file uploaded there. FastAPI documents form fields one by one; this shows a whole form.
    """
    return {"requestBody": {"content": {"multipart/form-data": {"examples": examples}}}}
