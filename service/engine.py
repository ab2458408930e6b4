"""The work behind the endpoints: parse, track, encode, transfer. Runs on the worker pool.

An :class:`Engine` holds the loaded models (the style transfer network and the 2D keypoint
model) and the store, and runs model/pipeline.py's steps on them. Every method here is
blocking and CPU-bound; the routers only validate the form and hand prepared inputs over to
a worker. Errors are domain errors (service/errors.py, motion.errors.InputError with the
form field set); service/problems.py turns them into HTTP answers.
"""

from __future__ import annotations

import math
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import pose2d
from model import pipeline
from model.options import TransferOptions
from model.runtime.timings import Timings
from model.runtime.variations import DEFAULT_NOISE
from motion import rigs
from motion.errors import InputError
from pose2d.video import probe
from service.errors import UnknownId, UnknownStyle, UnusableInput, about_field
from service.settings import Settings
from service.storage import Store

__all__ = ["CODE_DTYPE", "Engine", "Style", "StyleSource", "Timings", "TransferResult"]

CODE_DTYPE = np.dtype("<f4")  # stored style codes: little-endian float32


@dataclass
class StyleSource:
    """Exactly one of these is set (mix may come with an uploaded video or style_bvh)."""

    video: Path | None = None
    keypoints: Path | None = None  # OpenPose zip, tracks JSON or COCO-17 JSON
    keypoints_fps: float = 30.0
    style_bvh: bytes | None = None
    code_id: str | None = None
    style: str | None = None
    mix: dict[str, float] | None = None  # name or code id (or "input") -> weight
    name_map: dict[str, str] | None = None  # style_bvh's rig (POST /style-code's name_map)
    style_start: float | None = None  # seconds of the video / keypoints to use
    style_end: float | None = None
    up: str | None = None  # style_bvh's up axis, None: detected
    timeline: list[dict] | None = None  # model/options.py TimelineEntry dicts
    auto_timeline: bool = False  # the video's (or keypoints') own stretches as the timeline
    owner: str = ""  # the tenant: stored codes are looked up and stored as its
    # When set (a job's id), computed codes are stored under ids derived from it, so a job
    # that runs twice (redelivered after its worker died) keeps one code, not two.
    id_seed: str | None = None

    # The fields a stored job keeps as JSON (its uploads are files in the job's folder).
    JOB_FIELDS = (
        "keypoints_fps", "code_id", "style", "mix", "name_map", "style_start", "style_end",
        "up", "timeline", "auto_timeline", "owner",
    )  # fmt: skip

    def job_files(self) -> dict[str, bytes | Path]:
        """The uploads by their names in a job's folder (bytes to write, paths to move)."""
        files: dict[str, bytes | Path] = {}
        if self.style_bvh is not None:
            files["style.bvh"] = self.style_bvh
        if self.video is not None:
            files["video"] = self.video
        if self.keypoints is not None:
            files["keypoints" + self.keypoints.suffix] = self.keypoints
        return files

    def job_fields(self) -> dict:
        return {name: getattr(self, name) for name in self.JOB_FIELDS}

    @classmethod
    def from_job(cls, spec: dict, folder: Path) -> StyleSource:
        """The style of a stored job (its spec's fields, the uploads in its folder). The
        folder is named by the job's id: a job run again stores its codes again under the
        same ids, not as new ones."""
        files = {name: folder / name for name in spec["files"]}
        keypoints = next((p for n, p in files.items() if n.startswith("keypoints")), None)
        fields = {name: spec[name] for name in cls.JOB_FIELDS if spec.get(name) is not None}
        return cls(
            video=files.get("video"),
            keypoints=keypoints,
            style_bvh=files["style.bvh"].read_bytes() if "style.bvh" in files else None,
            id_seed=folder.name,
            **fields,
        )


@dataclass
class Style:
    code: np.ndarray
    velocity: float | None  # the style's global velocity factor (paper eq. 2), if known
    code_id: str | None  # the stored code's id, None for a plain library style
    source: str
    facts: dict = field(default_factory=dict)


@dataclass
class TransferResult:
    data: bytes  # the output file (BVH, GLB or glTF: `format`)
    style: Style
    info: dict
    content_facts: dict
    format: str = "bvh"
    variations: int = 0  # > 0: data is a zip of that many files

    @property
    def media_type(self) -> str:
        return "application/zip" if self.variations else pipeline.MEDIA_TYPES[self.format]


Progress = Callable[[str, float], None]


def _no_progress(stage: str, fraction: float) -> None:
    pass


def _no_checkpoint() -> None:
    pass


def _checked(progress: Progress, checkpoint: Callable[[], None]) -> Progress:
    """progress() that first passes the checkpoint: every stage boundary is one."""
    if checkpoint is _no_checkpoint:
        return progress

    def report(stage: str, fraction: float) -> None:
        checkpoint()
        progress(stage, fraction)

    return report


class Engine:
    def __init__(self, settings: Settings, store: Store, stylizer, keypoint_model=None):
        self.settings = settings
        self.store = store
        self.stylizer = stylizer
        self.keypoint_model = keypoint_model
        self.styles = list(stylizer.styles)
        self._pose2d_fps = 40.0  # frames per second, a running estimate for job progress

    def model_info(self) -> dict:
        description = getattr(self.stylizer, "description", None) or {}
        export = description.get("export", {})
        return _jsonable(
            {
                "styles": len(self.styles),
                "keypoints": getattr(self.keypoint_model, "name", None),
                "format": description.get("format"),
                "fps": description.get("fps"),
                "iteration": export.get("iteration"),
                "untrained": bool(export.get("untrained", False)),
            }
        )

    # -- lookups (the routers call these too, to answer 404 before any upload is read) ----

    def require_motion(self, motion_id: str, owner: str = ""):
        record = self.store.get("motion", motion_id, owner=owner)
        if record is None:
            raise UnknownId(
                f"no stored motion with id '{motion_id}'; see GET /motions", field="motion_id"
            )
        return record

    def require_code(self, code_id: str, field_name: str = "style_code_id", owner: str = ""):
        record = self.store.get("style_code", code_id, owner=owner)
        if record is None:
            raise UnknownId(
                f"no stored style code with id '{code_id}'; see GET /style-codes", field=field_name
            )
        return record

    def require_style(self, name: str) -> None:
        if name not in self.styles:
            raise UnknownStyle(
                f"no library style {name!r}; the styles are: " + ", ".join(self.styles),
                field="style",
            )

    def require_mix_keys(
        self, mix: dict[str, float], owner: str = "", field_name: str = "mix"
    ) -> None:
        for key in mix:
            if (
                (key != "input" or field_name != "mix")
                and key not in self.styles
                and (self.store.get("style_code", key, owner=owner) is None)
            ):
                prefix = "" if field_name == "mix" else f"{field_name}: "
                raise UnknownId(
                    f"{prefix}mix names {key!r}, which is neither a library style "
                    "(GET /styles) nor a stored style code id",
                    field=field_name,
                )

    # -- content ------------------------------------------------------------------------

    def parse_bvh(self, data: bytes, field_name: str):
        return parse_bvh(data, field_name, self.settings)

    def motion_facts(
        self, motion, *, require_rig: bool = False, field_name: str = "bvh", name_map=None
    ) -> dict:
        return motion_facts(
            motion, require_rig=require_rig, field_name=field_name, name_map=name_map
        )

    def stored_motion_bytes(self, motion_id: str, owner: str = "") -> bytes:
        return self.store.read(self.require_motion(motion_id, owner))

    # -- style --------------------------------------------------------------------------

    def track(
        self,
        video: Path,
        progress: Progress = _no_progress,
        checkpoint: Callable[[], None] | None = None,
        each_frame: Callable[[np.ndarray], None] | None = None,
    ):
        ticker = self._pose2d_ticker(video, progress) if progress is not _no_progress else None
        start = time.perf_counter()
        try:
            with about_field("video"):
                tracks = pipeline.track_video(
                    video,
                    self.keypoint_model,
                    max_seconds=self.settings.max_video_seconds,
                    max_pixels=self.settings.max_video_pixels,
                    checkpoint=checkpoint,
                    each_frame=each_frame,
                )
        finally:
            if ticker:
                ticker.set()
        fps = len(tracks) / max(time.perf_counter() - start, 1e-6)
        self._pose2d_fps = 0.7 * self._pose2d_fps + 0.3 * fps
        return tracks

    def _pose2d_ticker(self, video: Path, progress: Progress) -> threading.Event:
        """Job progress through pose estimation, the long stage, estimated from the frame
        count and the frame rate recent videos were tracked at (pose2d reports none)."""
        done = threading.Event()
        try:
            frames = probe(
                video,
                max_seconds=self.settings.max_video_seconds,
                max_pixels=self.settings.max_video_pixels,
            ).frame_count
        except InputError:
            return done  # track_video will say what is wrong
        expected = frames / self._pose2d_fps
        start = time.perf_counter()

        def tick() -> None:
            while not done.wait(0.2):
                share = min(0.95, (time.perf_counter() - start) / max(expected, 1e-3))
                try:
                    progress("pose2d", 0.05 + 0.55 * share)
                except Exception:  # cancelled: the tracking itself stops at its checkpoint
                    return

        threading.Thread(target=tick, daemon=True, name="stylize-progress").start()
        return done

    def read_keypoints(self, path: Path, fps: float):
        with about_field("keypoints"):
            tracks = pipeline.read_keypoints(path, fps=fps)
        seconds = len(tracks) / float(tracks.fps)
        if seconds > self.settings.max_video_seconds + 1e-6:
            raise UnusableInput(
                f"'keypoints' cover {seconds:.1f} s, over the limit of "
                f"{self.settings.max_video_seconds:g} s",
                field="keypoints",
            )
        if not np.any(tracks.person_found):
            raise UnusableInput("'keypoints' hold no person in any frame", field="keypoints")
        return tracks

    def library_code(self, name: str) -> np.ndarray:
        self.require_style(name)
        return np.asarray(self.stylizer.library_code(name), dtype=np.float32)

    def library_style(self, name: str) -> Style:
        code = self.library_code(name)
        velocity = self.stylizer.library_velocity(name)
        return Style(code, velocity, None, "library", {"style": name})

    def stored_code(
        self, code_id: str, field_name: str = "style_code_id", owner: str = ""
    ) -> Style:
        record = self.require_code(code_id, field_name, owner)
        code = np.frombuffer(self.store.read(record), dtype=CODE_DTYPE).astype(np.float32)
        return Style(code, record.meta.get("velocity"), record.id, record.meta.get("source", "?"))

    def style_from_upload(
        self,
        src: StyleSource,
        timings: Timings,
        progress: Progress,
        checkpoint: Callable[[], None] = _no_checkpoint,
    ) -> Style:
        """The style of an uploaded video, keypoints or style BVH, stored so it can be
        reused by id."""
        if src.video is not None or src.keypoints is not None:
            style, source, facts, _ = self._style_of_upload(src, timings, progress, checkpoint)
            return self._store_code(
                style.code, style.velocity, source, facts, src.owner, src.id_seed
            )
        assert src.style_bvh is not None  # the callers pass an upload: video, keypoints or BVH
        with timings.stage("parse_style"):
            motion = self.parse_bvh(src.style_bvh, "style_bvh")
        with timings.stage("style"), about_field("style_bvh"):
            progress("style", 0.3)
            style = pipeline.style_from_motion(self.stylizer, motion, src.name_map, src.up)
        return self._store_code(
            style.code, style.velocity, "bvh", self.motion_facts(motion), src.owner, src.id_seed
        )

    def _upload_tracks(
        self, src: StyleSource, timings: Timings, progress: Progress, checkpoint
    ) -> tuple:
        """(tracks between style_start and style_end, "video" or "keypoints", [first, stop)
        frames of the upload they are, the video's shot cuts in them or None for keypoints)."""
        differences = None
        if src.video is not None:
            field_name = "video"
            with timings.stage("pose2d"):
                progress("pose2d", 0.05)
                differences = pose2d.FrameDifferences()  # cuts from this decode, not a second
                tracks = self.track(src.video, progress, checkpoint, differences.add)
        else:
            assert src.keypoints is not None  # the callers pass a video or keypoints
            field_name = "keypoints"
            with timings.stage("keypoints"):
                tracks = self.read_keypoints(src.keypoints, src.keypoints_fps)
        tracks, used = _clip_tracks(tracks, src.style_start, src.style_end, field_name)
        cuts = None if differences is None else pipeline.cuts_within(differences.cuts(), *used)
        return tracks, field_name, used, cuts

    def _style_of_upload(
        self, src: StyleSource, timings: Timings, progress: Progress, checkpoint, stretches=False
    ) -> tuple:
        """(Style of an uploaded video or keypoints, "video" or "keypoints", its facts, its
        stable stretches: pipeline.style_segments_from_tracks with stretches=True, else [])."""
        tracks, source, used, cuts = self._upload_tracks(src, timings, progress, checkpoint)
        with timings.stage("style"), about_field(source):
            progress("style", 0.6)
            style = pipeline.style_from_tracks(self.stylizer, tracks, cuts)
            parts = pipeline.style_segments_from_tracks(self.stylizer, tracks) if stretches else []
        assert style.frame_range is not None  # style_from_tracks always sets it
        facts = {
            # the frames the code was read from, of the whole upload
            "frame_range": [used[0] + style.frame_range[0], used[0] + style.frame_range[1]],
            "confidence": style.confidence,
            "frames": len(tracks),
            "fps": round(float(tracks.fps), 6),
            "width": tracks.width,
            "height": tracks.height,
            "person_frames": int(np.count_nonzero(tracks.person_found)),
        }
        return style, source, facts, parts

    def style_segments(
        self,
        src: StyleSource,
        timings: Timings,
        progress: Progress = _no_progress,
        checkpoint: Callable[[], None] = _no_checkpoint,
    ) -> tuple[Style, list[tuple[float, float, Style]]]:
        """The whole clip's style and its stable stretches (pipeline.style_segments_from_
        tracks) as (start s, end s, Style), every code stored, of an uploaded video or
        keypoints."""
        progress = _checked(progress, checkpoint)
        whole, source, facts, stretches = self._style_of_upload(
            src, timings, progress, checkpoint, stretches=True
        )
        stored = self._store_code(whole.code, whole.velocity, source, facts, src.owner)
        out = []
        for stretch in stretches:
            part = self._store_code(
                stretch.style.code,
                stretch.style.velocity,
                f"{source}-segment",
                {"start": stretch.start, "end": stretch.end, "of": stored.code_id},
                src.owner,
            )
            out.append((stretch.start, stretch.end, part))
        return stored, out

    def resolve_style(
        self,
        src: StyleSource,
        timings: Timings,
        progress: Progress = _no_progress,
        checkpoint: Callable[[], None] = _no_checkpoint,
    ) -> Style:
        """The style a request names; checkpoint() runs at every stage boundary (and between
        pose2d's frame batches) and may raise to stop the work there."""
        progress = _checked(progress, checkpoint)
        uploaded = None
        if src.video is not None or src.keypoints is not None or src.style_bvh is not None:
            uploaded = self.style_from_upload(src, timings, progress, checkpoint)
            if not src.mix:
                return uploaded
        if src.mix:
            return self._mix(src.mix, uploaded, timings, src.owner, src.id_seed)
        if src.code_id:
            return self.stored_code(src.code_id, owner=src.owner)
        assert src.style is not None  # the router requires exactly one style source
        with timings.stage("style"):
            return self.library_style(src.style)

    def _mix(
        self,
        weights: dict[str, float],
        uploaded: Style | None,
        timings: Timings,
        owner: str,
        id_seed: str | None = None,
    ) -> Style:
        with timings.stage("mix"):
            mixed = self._mixed(weights, uploaded, owner)
        return self._store_code(
            mixed.code, mixed.velocity, "mix", {"mix": dict(weights)}, owner, id_seed
        )

    def _mixed(
        self, weights: dict[str, float], uploaded: Style | None, owner: str, field_name="mix"
    ) -> pipeline.Style:
        parts: list[Style] = []
        for key in weights:
            if key == "input":
                assert uploaded is not None  # the router pairs "input" with an upload
                parts.append(uploaded)
            elif key in self.styles:
                parts.append(self.library_style(key))
            else:
                parts.append(self.stored_code(key, field_name, owner))
        return pipeline.mix_styles(
            self.stylizer,
            [pipeline.Style(p.code, p.velocity) for p in parts],
            list(weights.values()),
        )

    def require_timeline(self, timeline: list[dict], owner: str = "") -> None:
        """404 (field `timeline`) for a segment naming an unknown style, code or mix key,
        before any upload is read."""
        for entry in timeline:
            if entry.get("style") and entry["style"] not in self.styles:
                raise UnknownStyle(
                    f"timeline: no library style {entry['style']!r}; the styles are: "
                    + ", ".join(self.styles),
                    field="timeline",
                )
            if entry.get("style_code_id"):
                self.require_code(entry["style_code_id"], "timeline", owner)
            if entry.get("mix"):
                self.require_mix_keys(entry["mix"], owner, field_name="timeline")

    def resolve_timeline(self, src: StyleSource) -> list[pipeline.TimedStyle]:
        """The segments of a request's style timeline (model/options.py TimelineEntry
        dicts), each with its style resolved; unknown names and ids are 404s naming
        `timeline`."""
        assert src.timeline is not None
        out = []
        self.require_timeline(src.timeline, src.owner)
        for entry in src.timeline:
            if entry.get("style"):
                library = self.library_style(entry["style"])
                style = pipeline.Style(library.code, library.velocity)
            elif entry.get("style_code_id"):
                stored = self.stored_code(entry["style_code_id"], "timeline", src.owner)
                style = pipeline.Style(stored.code, stored.velocity)
            elif entry.get("mix"):
                style = self._mixed(entry["mix"], None, src.owner, "timeline")
            else:
                style = pipeline.Style(np.asarray(entry["code"], dtype=np.float32), None)
            out.append(pipeline.TimedStyle(float(entry["start"]), style, float(entry["blend"])))
        return out

    def _store_code(
        self, code, velocity, source: str, facts: dict, owner: str, id_seed: str | None = None
    ) -> Style:
        code = np.asarray(code, dtype=np.float32).reshape(-1)
        if not np.isfinite(code).all():
            raise UnusableInput(
                "the style code computed from this input is not finite; the "
                "input is probably degenerate (no motion)"
            )
        velocity = None if velocity is None or not math.isfinite(velocity) else float(velocity)
        nearest = self.nearest(code)
        meta = {"source": source, "velocity": velocity, "facts": facts, "nearest_styles": nearest}
        code_id = (
            uuid.uuid5(uuid.NAMESPACE_URL, f"stylize:{id_seed}/{source}").hex if id_seed else None
        )
        record = self.store.put(
            "style_code", code.astype(CODE_DTYPE).tobytes(), meta, id=code_id, owner=owner
        )
        return Style(code, velocity, record.id, source, facts)

    def nearest(self, code, k: int = 3) -> list[dict]:
        return [
            {"style": name, "distance": round(float(d), 6)}
            for name, d in self.stylizer.nearest_styles(code, k=k)
        ]

    # -- transfer -----------------------------------------------------------------------

    def transfer(
        self,
        content: bytes,
        src: StyleSource,
        *,
        options: TransferOptions,
        timings: Timings,
        fmt: str = "bvh",
        progress: Progress = _no_progress,
        checkpoint: Callable[[], None] = _no_checkpoint,
        variations: int | None = None,
        seed: int = 0,
        variation_spread: float = 1.0,
        extend: float | None = None,
        variation_timing: float = 1.0,
        variation_noise: float = DEFAULT_NOISE,
    ) -> TransferResult:
        """The stylized content as `fmt` bytes: in one style, or a timeline of them
        (src.timeline, src.auto_timeline); with `variations`, a zip of that many variations
        (pipeline.variations); with `extend`, the content prolonged to that many seconds
        (pipeline.extended). `seed`, `variation_spread`, `variation_timing` and
        `variation_noise` go with the last two."""
        progress = _checked(progress, checkpoint)
        with timings.stage("parse"):
            progress("parse", 0.01)
            motion = self.parse_bvh(content, "bvh")
            facts = self.motion_facts(motion, require_rig=True, name_map=options.name_map)
            if note := pipeline.end_note(motion, options.end):
                facts = {**facts, "end_note": note}  # the X-Trim-Warning header
        target: pipeline.Style | list[pipeline.TimedStyle]
        if src.auto_timeline:
            target, style = self._auto_timeline(src, motion, options, timings, progress, checkpoint)
        elif src.timeline is not None:
            with timings.stage("style"):
                target = self.resolve_timeline(src)
            style = Style(target[0].style.code, None, None, "timeline", {})
        else:
            style = self.resolve_style(src, timings, progress, checkpoint)
            target = pipeline.Style(style.code, style.velocity)
        if variations is not None:
            assert isinstance(target, pipeline.Style)  # the router refuses a timeline's
            how = (variations, seed, variation_spread, variation_timing, variation_noise)
            return self._variations(
                motion, style, target, options, fmt, how, facts, timings, progress
            )
        with timings.stage("transfer"), about_field("bvh"):
            progress("transfer", 0.7)
            if extend is not None:
                assert isinstance(target, pipeline.Style)  # the router refuses a timeline's
                out, info = pipeline.extended(
                    self.stylizer,
                    motion,
                    target,
                    options,
                    seconds=extend,
                    seed=seed,
                    amount=variation_spread,
                    timing=variation_timing,
                    noise=variation_noise,
                )
            else:
                out, info = pipeline.transfer(self.stylizer, motion, target, options)
        for stage, ms in info["timings_ms"].items():
            if stage != "total":
                timings.detail[f"transfer_{stage}"] = ms / 1000.0
        with timings.stage("write"):
            progress("write", 0.95)
            data = pipeline.output_bytes(out, fmt, info["up_axis"])
        return TransferResult(data, style, _jsonable(info), facts, fmt)

    def _auto_timeline(self, src, motion, options, timings, progress, checkpoint):
        """(the timeline of the uploaded clip's stretches on the content, a Style for the
        headers whose facts list the segments used): pipeline.timeline_from_stretches."""
        whole, stretches = self.style_segments(src, timings, progress, checkpoint)
        with about_field("bvh"):
            first, stop = pipeline.frame_range(motion, options.start, options.end)
        stored = [
            (pipeline.StyleStretch(a, b, pipeline.Style(s.code, s.velocity)), s.code_id)
            for a, b, s in stretches
        ]
        target = pipeline.timeline_from_stretches(
            [stretch for stretch, _ in stored],
            (stop - first) / motion.fps,
            (self.stylizer.window + 1) / self.stylizer.fps,
        )
        ids = {id(stretch.style): code_id for stretch, code_id in stored}
        used = [
            {"start": t.start, "style_code_id": ids[id(t.style)], "blend": round(t.blend, 6)}
            for t in target
        ]
        facts = {**whole.facts, "timeline": used}
        return target, Style(whole.code, None, whole.code_id, "timeline", facts)

    def _variations(
        self, motion, style: Style, target, options, fmt, how, facts, timings, progress
    ) -> TransferResult:
        count, seed, spread, timing, noise = how
        # One variation at a time, written into the zip before the next is made: the memory
        # is one variation's, whatever the count (the zip's compressed bytes aside).
        with timings.stage("transfer"), about_field("bvh"):
            progress("transfer", 0.7)
            outs = pipeline.iter_variations(
                self.stylizer,
                motion,
                target,
                options,
                count=count,
                seed=seed,
                amount=spread,
                timing=timing,
                noise=noise,
            )
        archive = pipeline.ZipOutput()
        first: dict = {}
        for i in range(count):
            with timings.stage("transfer"), about_field("bvh"):
                if i:
                    progress("transfer", 0.7 + 0.25 * i / count)
                out, info = next(outs)
            with timings.stage("write"):
                archive.add(
                    pipeline.variation_name(i, fmt),
                    pipeline.output_bytes(out, fmt, info["up_axis"]),
                )
            first = first or info
            del out
        with timings.stage("write"):
            progress("write", 0.95)
            data = archive.getvalue()
        info = {
            **first,
            "variations": count,
            "seed": seed,
            "variation_spread": spread,
            "variation_timing": timing,
            "variation_noise": noise,
        }
        return TransferResult(data, style, _jsonable(info), facts, fmt, variations=count)


def _clip_tracks(tracks, start: float | None, end: float | None, field_name: str):
    """(tracks between start and end seconds, [first, stop) frames used)."""
    try:
        clipped, used = pipeline.clip_tracks(tracks, start, end, field_name)
    except InputError as exc:
        raise UnusableInput(str(exc), field="style_start") from exc
    return clipped, list(used)


def parse_bvh(data: bytes, field_name: str, settings: Settings):
    """A BVH upload as a Motion, within the configured limits."""
    with about_field(field_name):
        motion = pipeline.read_motion(
            data, max_joints=settings.max_bvh_joints, max_frames=settings.max_bvh_frames
        )
    check_motion_limits(motion, field_name, settings)
    return motion


def check_motion_limits(motion, field_name: str, settings: Settings) -> None:
    """Refuse a parsed motion whose processing would cost more than its size suggests: the
    frame and joint counts are capped by the parser, but resampling follows the duration,
    and huge offsets or positions overflow to inf on the way through the network."""

    def refuse(what: str, limit: str) -> UnusableInput:
        return UnusableInput(f"'{field_name}' {what}, {limit}", field=field_name)

    frame_time = motion.frame_time
    if not settings.min_bvh_frame_time <= frame_time <= settings.max_bvh_frame_time:
        raise refuse(
            f"has Frame Time {frame_time:g} s",
            f"outside the allowed {settings.min_bvh_frame_time:g}..."
            f"{settings.max_bvh_frame_time:g} s (STYLIZE_MIN_BVH_FRAME_TIME, "
            "STYLIZE_MAX_BVH_FRAME_TIME)",
        )
    seconds = motion.num_frames * frame_time
    if seconds > settings.max_bvh_seconds:
        raise refuse(
            f"lasts {seconds:.1f} s ({motion.num_frames} frames of {frame_time:g} s)",
            f"over the limit of {settings.max_bvh_seconds:g} s (STYLIZE_MAX_BVH_SECONDS)",
        )
    offsets = np.abs(motion.skeleton.offsets)
    if offsets.size and not offsets.max() <= settings.max_bvh_offset:
        joint = motion.skeleton.names[int(np.nanargmax(offsets.max(axis=1)))]
        raise refuse(
            f"has OFFSET {offsets.max():g} at joint {joint!r}",
            f"over the limit of {settings.max_bvh_offset:g} units (STYLIZE_MAX_BVH_OFFSET)",
        )
    positions = [motion.root_translation]
    if motion.translations is not None:
        positions.append(motion.translations)
    largest = max(float(np.abs(p).max()) for p in positions)
    if not largest <= settings.max_bvh_position:
        raise refuse(
            f"has a position value of {largest:g}",
            f"over the limit of {settings.max_bvh_position:g} units (STYLIZE_MAX_BVH_POSITION)",
        )


def motion_facts(
    motion, *, require_rig: bool = False, field_name: str = "bvh", name_map=None
) -> dict:
    """Rig, joints, frames, fps, duration; require_rig: a rig the model cannot use is an
    error (RigError), else its rig is None."""
    try:
        rig = rigs.recognise(motion.skeleton, name_map)
    except InputError as exc:
        if require_rig:
            exc.field = field_name
            raise
        rig = None
    return {
        "rig": rig,
        "joints": motion.skeleton.num_joints,
        "frames": motion.num_frames,
        "fps": round(motion.fps, 6),
        "duration": round(motion.duration, 6),
    }


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist() if value.size <= 64 else f"array{value.shape}"
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)
