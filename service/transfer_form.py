"""A transfer request's form (POST /transfer, POST /jobs/transfer): its fields, their checks
against each other and the engine, and the prepared transfer they make (transfer_job.Prepared)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Annotated, Literal

from fastapi import File, Form, Request, UploadFile

from model.options import build, parse_timeline
from model.runtime.transfer import CONTENT_POSTURE, MAX_STRENGTH
from model.runtime.variations import MAX_SEED, MAX_VARIATIONS
from service.dependencies import AppState
from service.engine import Engine, StyleSource
from service.problems import Problem
from service.transfer_job import Prepared
from service.uploads import check_fields, read_bvh, remove_upload, save_keypoints, save_video

MAX_MIX = 8
MAX_EXTEND_SECONDS = 300.0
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
    "keep_posture",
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
    "timeline",
    "variations",
    "seed",
    "variation_spread",
    "extend",
    "variation_timing",
    "variation_noise",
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
    timeline: str | None = None
    variations: int | None = None
    seed: int | None = None
    variation_spread: float | None = None
    extend: float | None = None
    variation_timing: float | None = None
    variation_noise: float | None = None
    keep_posture: float | None = None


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
            le=MAX_STRENGTH,
            allow_inf_nan=False,
            description="0 keeps the content's own style, 1 applies the full target style; "
            f"above 1, up to {MAX_STRENGTH:g}, exaggerates it: the style code goes on past "
            "the target's along the same line (2: twice the step from the content's code), "
            "the content's posture kept as at 1 (`keep_posture`; docs/strength.md).",
        ),
    ] = 1.0,
    keep_posture: Annotated[
        float | None,
        Form(
            ge=0.0,
            le=1.0,
            description="How much of the content's own posture (its lean, its hunch) to keep "
            "against the target style's typical one: 0 the style's, 1 the take's own (the "
            "style's change of posture still applies; the style reads less clearly). "
            f"Default {CONTENT_POSTURE:g}.",
        ),
    ] = None,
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
    timeline: Annotated[
        str | None,
        Form(
            max_length=20000,
            description="Style: a JSON list of segments instead of one style, each "
            '`{"start": seconds, "style": NAME}` (or `"style_code_id"`, or `"mix"`) holding '
            'until the next, with `"blend"`: seconds of crossfade into it around its start '
            "(default 0.5). The first starts at 0; times count from `start`; each segment "
            "must last at least one network window (32 frames at 30 fps, 1.07 s), else 422. "
            "`auto` with a `video` or `keypoints`: the clip's own stable stretches (as POST "
            "/style-code with segments=true finds them), spread over the content in "
            "proportion; the segments used are in `X-Timeline`.",
            examples=['[{"start": 0, "style": "proud"}, {"start": 4, "style": "exhausted"}]'],
        ),
    ] = None,
    variations: Annotated[
        int | None,
        Form(
            ge=1,
            le=MAX_VARIATIONS,
            description="Answer a zip of this many different performances (1-32) of the "
            "content in the style (each file: variation_NN.bvh, or .glb/.gltf with "
            "`format`): each one's code moves through codes sampled within the spread of "
            "the style's training windows (a new one every ~2 s, crossfaded), each keeps its "
            "own time (`variation_timing`) and moves a little differently from stride to "
            "stride (`variation_noise`).",
        ),
    ] = None,
    seed: Annotated[
        int | None,
        Form(ge=0, le=MAX_SEED, description="Seed of `variations`: same seed, same bytes."),
    ] = None,
    variation_spread: Annotated[
        float | None,
        Form(
            ge=0,
            le=2,
            description="How far `variations` stray, in standard deviations of the style's "
            "training windows along each direction (default 1: as far as a typical window; "
            "2 doubles the differences; docs/timeline-variations.md has what it costs).",
        ),
    ] = None,
    extend: Annotated[
        float | None,
        Form(
            gt=0,
            le=MAX_EXTEND_SECONDS,
            description="Prolong a cyclic content (a walk, a run) to this many seconds: its "
            "best loop repeated, each repeat continuing from where the last ended, performed "
            "with a chain of variations of the style (a new one every ~3 s, 1 s crossfades; "
            "`seed`, `variation_spread`, `variation_timing`, `variation_noise` apply). One "
            "style only: not with `timeline` or `variations`.",
        ),
    ] = None,
    variation_timing: Annotated[
        float | None,
        Form(
            ge=0,
            le=1,
            description="How much each of `variations` keeps its own time (default 1; 0: "
            "the content's timing for all). A walk or a run (each foot lands 3 times or more) "
            "starts up to `variation_timing` strides later into the content and continues "
            "its cycle past the end by as much; every content's pace drifts slowly by up to "
            "5 % x `variation_timing`. Each file has as many frames as the plain transfer. "
            "With `extend`: the pace of the prolonged clip drifts by up to 5 % x "
            "`variation_timing`, so the repeats of its loop last up to that much longer or "
            "shorter.",
        ),
    ] = None,
    variation_noise: Annotated[
        float | None,
        Form(
            ge=0,
            le=1,
            description="How differently each of `variations` (or each repeat of `extend`'s "
            "loop) moves from stride to stride (default 0.2; 0: none): a slow noise (0.5 s "
            "time scale) on the content code the decoder reads, this many standard "
            "deviations of each of its channels over the clip. At 0.2 the repeats of an "
            "extended walk differ about as much as the captured walker's own strides do "
            "(docs/timeline-variations.md).",
        ),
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
        timeline,
        variations,
        seed,
        variation_spread,
        extend,
        variation_timing,
        variation_noise,
        keep_posture,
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
        keep_posture=form.keep_posture,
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
    timeline = None
    auto_timeline = (form.timeline or "").strip() == "auto"
    if auto_timeline:
        if uploads not in (["video"], ["keypoints"]) or len(given) != 1 or mix is not None:
            raise Problem(
                400,
                "timeline=auto follows the stretches of one uploaded 'video' or 'keypoints' "
                "and nothing else as the style"
                + (f" (got {', '.join(given + (['mix'] if mix else []))})" if given else ""),
                kind="conflicting-fields" if given else "missing-field",
                field="timeline",
            )
        if form.variations is not None:
            raise Problem(
                400,
                "'variations' of a timeline are not supported; give one style",
                kind="conflicting-fields",
                field="variations",
            )
    elif _present(form, "timeline"):
        timeline = [e.model_dump() for e in parse_timeline(form.timeline)]
        others = given + (["mix"] if mix is not None else [])
        if others:
            raise Problem(
                400,
                f"'timeline' names its styles itself; drop {others[0]!r} (or put it into "
                "a segment)",
                kind="conflicting-fields",
                field=others[0],
            )
        if form.variations is not None:
            raise Problem(
                400,
                "'variations' of a timeline are not supported; give one style",
                kind="conflicting-fields",
                field="variations",
            )
        engine.require_timeline(timeline, owner)
    elif mix is not None:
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
            "'style_code_id', a library 'style', a 'mix' or a 'timeline'"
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
        timeline=timeline,
        auto_timeline=auto_timeline,
        owner=owner,
    )
    for name in ("seed", "variation_spread", "variation_timing", "variation_noise"):
        if getattr(form, name) is not None and form.variations is None and form.extend is None:
            raise Problem(
                400,
                f"'{name}' goes with 'variations' or 'extend'",
                kind="conflicting-fields",
                field=name,
            )
    if form.extend is not None:
        other = next((n for n in ("timeline", "variations") if _present(form, n)), None)
        if other:
            raise Problem(
                400,
                f"'extend' prolongs the content in one style; drop {other!r}",
                kind="conflicting-fields",
                field="extend",
            )
    return Prepared(
        content,
        form.motion_id or None,
        source,
        options,
        form.format,
        form.variations,
        form.seed,
        form.variation_spread,
        form.extend,
        form.variation_timing,
        form.variation_noise,
    )
