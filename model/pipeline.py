"""A style transfer from the input files to the output file, in the order the data flows.

    read_motion / load_motion    BVH -> Motion (the content, or a style example)
    track_video                  video -> Tracks (pose2d: a keypoint model on every frame)
    read_keypoints               OpenPose / COCO / tracks JSON -> Tracks
    style_from_tracks            Tracks -> Style (E_S^2D code, velocity factor)
    style_from_motion            Motion -> Style (E_S^3D code, velocity factor)
    style_segments_from_tracks   Tracks whose style changes -> stable stretches, a Style
                                 each (model/runtime/segments.py); timeline_from_stretches
                                 makes a content's timeline of them
    library_style, mix_styles    named or stored styles -> Style
    TimedStyle                   a segment of a style timeline (a list of them: a Style
                                 that changes over the clip, model/runtime/timeline.py)
    transfer                     content Motion + Style + TransferOptions -> stylized Motion,
                                 in the content's rig, up axis and frame time (the network
                                 steps: model/runtime/transfer.py; around them: trimming, the
                                 up axis, the content's own joints, contact heights, in_place)
    variations                   content + Style -> N transfers, each with its own path
                                 of codes sampled within the style's training spread and
                                 its own timing (model/runtime/variations.py);
                                 iter_variations makes them one at a time
    bvh_bytes / save_bvh         Motion -> BVH
    output_bytes                 Motion -> BVH, or glTF (.glb / .gltf: motion/gltf.py)
    extended                     a cyclic content prolonged (motion/cycles.py) and
                                 performed with a chain of variations
    zip_bytes, ZipOutput         several outputs -> one zip (variations), reproducible

The service (service/engine.py) and the command line (model/cli.py) both run
these; the networks are in model/runtime, the keypoints come from pose2d.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import pose2d
from model.options import TransferOptions
from model.runtime import segments
from model.runtime.errors import ModelInputError
from model.runtime.inference import MIN_FRAMES, Stylizer
from model.runtime.timeline import DEFAULT_BLEND, Segment, Timeline
from model.runtime.variations import (
    DEFAULT_NOISE,
    MAX_VARIATIONS,
    ContentNoise,
    check_amount,
    check_count,
    check_noise,
    check_timing,
    knot_count,
    source_frames,
    variation_codes,
    variation_knots,
)
from motion import bvh, cycles, rigs, up_axis
from motion import rotations as R
from motion.contacts import foot_contacts
from motion.errors import InputError, RigError
from motion.foot_cleanup import fix_foot_contacts
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion
from motion.velocity import retime
from pose2d.detector import KeypointModel
from pose2d.joints import STYLE_JOINTS
from pose2d.tracks import Tracks
from pose2d.video import DEFAULT_MAX_SECONDS


@dataclass(frozen=True)
class Style:
    code: np.ndarray  # (144,) float32 style code z_s
    velocity: float | None  # its global velocity factor V (paper eq. 2), None when unknown
    # From 2D tracks only: how sure the code is (0..1, model/runtime/aggregate.py) and the
    # [first, stop) frames of the tracks it was read from (pose2d/selection.py).
    confidence: float | None = None
    frame_range: tuple[int, int] | None = None


@dataclass(frozen=True)
class TimedStyle:
    """One segment of a style timeline: the style from `start` seconds of the (trimmed)
    content until the next segment, crossfaded into over `blend` seconds around its start."""

    start: float
    style: Style
    blend: float = DEFAULT_BLEND


# --- inputs ---------------------------------------------------------------------------------


def read_motion(
    data: bytes, *, max_joints: int = bvh.MAX_JOINTS, max_frames: int = bvh.MAX_FRAMES
) -> Motion:
    return bvh.loads(data, max_joints=max_joints, max_frames=max_frames)


def load_motion(path: Path) -> Motion:
    return bvh.load(path)


def track_video(
    video: Path,
    detector: KeypointModel | None = None,
    max_seconds: float = DEFAULT_MAX_SECONDS,
    **options,
) -> Tracks:
    """2D keypoints of the main person, per video frame (default: the bundled BlazePose);
    options: pose2d.track_video's (max_pixels, checkpoint, ...)."""
    return pose2d.track_video(video, model=detector, max_seconds=max_seconds, **options)


def track_video_and_cuts(
    video: Path, detector: KeypointModel | None = None, **options
) -> tuple[Tracks, list[int]]:
    """track_video, and the video's shot cuts (pose2d.shot_cuts) from the same decode."""
    differences = pose2d.FrameDifferences()
    return track_video(video, detector, each_frame=differences.add, **options), differences.cuts()


def read_keypoints(path: Path, fps: float | None = 30.0) -> Tracks:
    return pose2d.read_keypoints(path, fps=fps)


def clip_tracks(
    tracks: Tracks, start: float | None, end: float | None, what: str = "keypoints"
) -> tuple[Tracks, tuple[int, int]]:
    """(the tracks between start and end seconds, their [first, stop) frames); an
    InputError (field style_start) when no frame is left."""
    times = np.asarray(tracks.times, dtype=np.float64)
    keep = np.ones(len(times), dtype=bool)
    if start is not None:
        keep &= times >= start - 1e-6
    if end is not None:
        keep &= times <= end + 1e-6
    index = np.flatnonzero(keep)
    if len(index) == 0:
        error = InputError(
            f"style_start/style_end leave no frame of the {what} "
            f"({times[-1] if len(times) else 0:.2f} s long)"
        )
        error.field = "style_start"
        raise error
    first, stop = int(index[0]), int(index[-1]) + 1
    if (first, stop) == (0, len(times)):
        return tracks, (0, len(times))
    clipped = tracks.select(slice(first, stop))
    return replace(clipped, times=clipped.times - clipped.times[0]), (first, stop)


def video_cuts(video: Path, first: int = 0, stop: int | None = None) -> list[int]:
    """Shot cuts of a video (pose2d.shot_cuts) as frames of its [first, stop) part."""
    return cuts_within(pose2d.shot_cuts(video), first, stop)


def cuts_within(cuts: list[int], first: int = 0, stop: int | None = None) -> list[int]:
    """A video's shot cuts as frames of its [first, stop) part."""
    return [c - first for c in cuts if first < c < (stop or 1 << 62)]


# --- style --------------------------------------------------------------------------------


def style_from_tracks(stylizer: Stylizer, tracks: Tracks, cuts: list[int] | None = None) -> Style:
    """E_S^2D code and velocity factor of 2D tracks from any source, read from the frames
    that show the style (pose2d.select_frames: one shot, one person, confidently seen;
    `cuts`: shot cuts of the video, pose2d.shot_cuts) as a robust mean of window codes."""
    selection = pose2d.select_frames(tracks, cuts or ())
    if selection.frames == 0:
        raise ModelInputError("too little usable motion: no frame shows the person clearly")
    used = tracks.select(slice(selection.first, selection.stop))
    pixels, confidence = _style_input(stylizer, used)
    if len(pixels) < MIN_FRAMES:
        left = ", ".join(f"{k}: {v}" for k, v in selection.left_out.items())
        raise ModelInputError(
            f"too little usable motion: {selection.frames} frames "
            f"({len(pixels) / stylizer.fps:.2f} s) show the person in one shot, the model "
            f"needs {MIN_FRAMES / stylizer.fps:.2f} s" + (f" (left out: {left})" if left else "")
        )
    positions = stylizer.positions_2d(pixels, confidence > 0, STYLE_JOINTS)
    code = stylizer.code_2d_windows(positions, confidence)
    return Style(
        code.code,
        stylizer.velocity_2d(positions),
        confidence=code.confidence,
        frame_range=(selection.first, selection.stop),
    )


def _style_input(stylizer: Stylizer, tracks: Tracks) -> tuple[np.ndarray, np.ndarray]:
    """pose2d.style_input of the tracks at the model's frame rate: (pixels, confidence)."""
    try:
        return pose2d.style_input(_without_unseen_keypoints(tracks), fps=stylizer.fps)
    except KeyError as exc:
        raise ModelInputError(f"the tracks lack a joint the style encoder needs: {exc}") from exc


@dataclass(frozen=True)
class StyleStretch:
    """A stable stretch of a style clip whose style changes: seconds from its first frame."""

    start: float
    end: float
    style: Style


def style_segments_from_tracks(stylizer: Stylizer, tracks: Tracks) -> list[StyleStretch]:
    """The stable stretches of 2D tracks whose style may change (model/runtime/segments.py:
    per-window codes, change points refined to the frame), each with its own E_S^2D code of
    all its frames; one stretch for a steady clip."""
    pixels, confidence = _style_input(stylizer, tracks)
    positions = stylizer.positions_2d(pixels, confidence > 0, STYLE_JOINTS)
    codes, centres = segments.window_codes(stylizer, positions)
    shortest = max(stylizer.window, segments.WINDOW)
    points = segments.change_points(codes, int(np.ceil(shortest / segments.STEP)))
    cuts = [segments.refine(stylizer, positions, segments.midway(centres, k)) for k in points]
    out = []
    for first, stop in segments.stretches(len(positions), centres, points, cuts):
        # Each stretch read as a whole clip is (style_from_tracks: the robust window mean).
        part = positions[first:stop]
        code = stylizer.code_2d_windows(part, confidence[first:stop])
        style = Style(code.code, stylizer.velocity_2d(part), confidence=code.confidence)
        out.append(StyleStretch(first / stylizer.fps, stop / stylizer.fps, style))
    return out


def timeline_from_stretches(
    stretches: list[StyleStretch], duration: float, shortest: float, blend: float = DEFAULT_BLEND
) -> list[TimedStyle]:
    """A timeline for a content of `duration` seconds that follows the stretches in
    proportion (a stretch over the first third of the style clip holds over the first third
    of the content). A stretch that would last less than `shortest` seconds (one network
    window) on the content is left out: its neighbour before it holds on."""
    total = stretches[-1].end if stretches else 0.0
    scale = duration / total if total > 0 else 0.0
    out: list[TimedStyle] = []
    for k, stretch in enumerate(stretches):
        start = 0.0 if k == 0 else round(stretch.start * scale, 3)
        end = duration if k == len(stretches) - 1 else stretch.end * scale
        if out and (end - start < shortest or start - out[-1].start < shortest):
            continue
        out.append(TimedStyle(start, stretch.style, blend))
    # The blends may not be longer than the segments they join.
    lengths = [b.start - a.start for a, b in zip(out[:-1], out[1:], strict=True)]
    lengths.append(duration - out[-1].start if out else 0.0)
    return [
        replace(t, blend=min(t.blend, lengths[k - 1], lengths[k])) if k else t
        for k, t in enumerate(out)
    ]


def style_from_motion(
    stylizer: Stylizer, motion: Motion, name_map=None, up: str | None = None
) -> Style:
    """E_S^3D code and velocity factor of a 3D style example in any mapped rig and up axis."""
    rigs.joint_map(motion.skeleton, name_map)  # the rig's error first
    axis = up_axis.detect(motion, name_map, up).axis
    code, velocity = stylizer.style_from_motion(up_axis.to_y_up(motion, axis), name_map)
    return Style(code, velocity)


def library_style(stylizer: Stylizer, name: str) -> Style:
    return Style(stylizer.library_code(name), stylizer.library_velocity(name))


def mix_styles(stylizer: Stylizer, styles: list[Style], weights: list[float]) -> Style:
    """The weighted mix of styles (section 5.4); V is the weighted mean of the known ones."""
    code = stylizer.mix([s.code for s in styles], weights)
    known = [
        (s.velocity, w) for s, w in zip(styles, weights, strict=True) if s.velocity is not None
    ]
    total = sum(w for _, w in known)
    velocity = sum(v * w for v, w in known) / total if known and total > 0 else None
    return Style(code, velocity)


# --- transfer -------------------------------------------------------------------------------


def transfer(
    stylizer: Stylizer,
    content: Motion,
    style: Style | list[TimedStyle],
    options: TransferOptions | None = None,
    *,
    noise: ContentNoise | None = None,
) -> tuple[Motion, dict]:
    """The content performed in the style, in its own rig, up axis and frame time, and an
    info dict (ms per step, velocity factors, warp factor, foot contacts, up axis, frames).
    `style` may be a timeline (TimedStyle segments, model/runtime/timeline.py): the style
    then changes over the clip, its times counted from `options.start`. noise: a
    variation's content noise (model/runtime/variations.py), None for none.

    Around the networks' steps (model/runtime/transfer.py): the content is trimmed to
    start/end and turned Y-up; afterwards the joints the canonical rig lacks get the
    content's own rotations back, the feet their contact heights, the root its travel
    removed (in_place), and the result its own up axis.
    """
    options = options or TransferOptions()
    code: np.ndarray | Timeline
    if isinstance(style, Style):
        code, velocity = style.code, style.velocity
    else:
        if options.velocity_warp:
            error = InputError("velocity_warp cannot follow a style timeline; turn it off")
            error.field = "velocity_warp"
            raise error
        code = Timeline(tuple(Segment(s.start, s.style.code, s.blend) for s in style))
        velocity = None
    return _transfer(stylizer, content, code, velocity, options, noise)


def _transfer(
    stylizer: Stylizer,
    content: Motion,
    code: np.ndarray | Timeline,
    velocity: float | None,
    options: TransferOptions,
    noise: ContentNoise | None = None,
) -> tuple[Motion, dict]:
    """transfer, for a code or a Timeline of codes, with the style's velocity factor V (and
    a variation's content noise)."""
    name_map = options.name_map
    rigs.joint_map(content.skeleton, name_map)  # an unmappable rig is the first error
    axis = up_axis.detect(content, name_map, options.up_axis)
    first, stop = frame_range(content, options.start, options.end)
    work = up_axis.to_y_up(trim(content, first, stop), axis.axis)
    out, info = stylizer.transfer(
        work,
        code,
        strength=options.strength,
        posture=options.keep_posture,
        foot_fix=options.foot_fix,
        velocity_warp=options.velocity_warp,
        style_velocity=velocity,
        name_map=name_map,
        noise=noise,
    )
    out = keep_own_joints(out, work, name_map)
    if options.foot_fix and out.num_frames == work.num_frames:
        out = keep_contact_heights(out, work, name_map)
    if options.in_place:
        out = remove_travel(out, name_map)
    out = up_axis.from_y_up(out, axis.axis, content.skeleton)
    info.update(up_axis=axis.axis, up_axis_source=axis.source, frame_range=[first, stop])
    return out, info


def frame_range(motion: Motion, start: float | None, end: float | None) -> tuple[int, int]:
    """[first, stop) frames of the content between start and end seconds (None: its ends)."""
    first = 0 if start is None else int(round(start * motion.fps))
    stop = (
        motion.num_frames
        if end is None
        else min(motion.num_frames, int(round(end * motion.fps)) + 1)
    )
    if first >= motion.num_frames:
        error = InputError(f"start {start:g} s is past the content's end ({motion.duration:.3f} s)")
        error.field = "start"
        raise error
    if stop - first < 2:
        error = InputError("start and end leave fewer than 2 frames of the content")
        error.field = "end"
        raise error
    return first, stop


def end_note(motion: Motion, end: float | None) -> str | None:
    """What to tell the user when `end` lies past the content's end: the content is then
    used up to its end (frame_range), which is not what was asked. None when it is within."""
    if end is None or end <= motion.duration + 1e-6:
        return None
    return (
        f"end {end:g} s is past the content's end ({motion.duration:.3f} s, "
        f"{motion.num_frames} frames): the content is used up to its end"
    )


def trim(motion: Motion, first: int, stop: int) -> Motion:
    if (first, stop) == (0, motion.num_frames):
        return motion
    return motion.copy(
        rotations=motion.rotations[first:stop],
        root_translation=motion.root_translation[first:stop],
        translations=None if motion.translations is None else motion.translations[first:stop],
    )


def own_joints(skeleton, name_map=None) -> list[int]:
    """Joints outside the canonical rig with no mapped joint below them: fingers, twist
    bones, end joints. The retargeting leaves them in their reference pose."""
    mapped = set(rigs.joint_map(skeleton, name_map).values())
    drives = np.zeros(skeleton.num_joints, dtype=bool)
    for j in range(skeleton.num_joints - 1, -1, -1):
        if j in mapped:
            drives[j] = True
        if drives[j] and skeleton.parents[j] >= 0:
            drives[skeleton.parents[j]] = True
    return [j for j in range(skeleton.num_joints) if not drives[j]]


def keep_own_joints(out: Motion, content: Motion, name_map=None) -> Motion:
    """The output with the content's own local rotations on its own joints (own_joints),
    sampled at the output's frames (which a velocity warp may have retimed)."""
    joints = own_joints(content.skeleton, name_map)
    if not joints:
        return out
    rotations = content.rotations[:, joints]
    if out.num_frames != content.num_frames:
        source = np.linspace(0, content.num_frames - 1, out.num_frames)
        lo = np.floor(source).astype(int)
        hi = np.minimum(lo + 1, content.num_frames - 1)
        q = R.make_continuous(rotations)
        rotations = R.slerp(q[lo], q[hi], (source - lo)[:, None, None])
    fixed = out.copy()
    fixed.rotations[:, joints] = rotations
    return fixed


def keep_contact_heights(out: Motion, content: Motion, name_map=None) -> Motion:
    """The output's feet pinned again in the content's own rig, at the content's heights.

    The cleanup in the canonical rig already pins them; the two rigs' feet differ in
    shape (ankle height, toe length), so after retargeting a foot can stand up to ~1.5 cm
    off. A rig whose legs have joints between hip, knee and ankle keeps the first pass only.
    """
    try:
        contacts = foot_contacts(content, name_map)
        found = rigs.joint_map(content.skeleton, name_map)
        joints = [found.get(n, found[n.replace("Toes", "Foot")]) for n in rigs.FOOT_JOINTS]
        positions, _ = forward_kinematics(content)
        return fix_foot_contacts(out, contacts, name_map, heights=positions[:, joints, 1])
    except RigError:
        return out


def remove_travel(out: Motion, name_map=None) -> Motion:
    """The output with the hips' horizontal travel removed (they stay over their first
    frame's place; height and turning are kept)."""
    hips = rigs.joint_map(out.skeleton, name_map)["Hips"]
    positions, glob = forward_kinematics(out)
    travel = positions[:, hips] - positions[:1, hips]
    travel[:, 1] = 0.0
    fixed = out.copy()
    skeleton = out.skeleton
    if hips == 0 or skeleton.has_position_channels(0) or fixed.translations is None:
        fixed.root_translation = fixed.root_translation - travel
        if fixed.translations is not None:
            fixed.translations[:, 0] = fixed.root_translation
    else:  # the hips carry the travel in their own position channels
        parent = skeleton.parents[hips]
        fixed.translations[:, hips] -= R.rotate(R.inverse(glob[:, parent]), travel)
    return fixed


def variations(
    stylizer: Stylizer,
    content: Motion,
    style: Style,
    options: TransferOptions | None = None,
    *,
    count: int,
    seed: int = 0,
    amount: float = 1.0,
    timing: float = 1.0,
    noise: float = DEFAULT_NOISE,
) -> list[tuple[Motion, dict]]:
    """`count` different performances of the content in the style (model/runtime/
    variations.py). Each one's code moves through codes sampled around the style's within
    the spread of its nearest library style's training windows (`amount` scales it), one
    every ~2 s, crossfaded over the whole time between them (a style timeline of knots);
    and each one keeps its own time (`timing`, 0 turns it off): a walk starts at another
    point of its stride, continuing its cycle past the content's end by as much, and every
    content's pace drifts by up to 5 %; and each one moves a little differently from stride
    to stride (`noise`, 0 turns it off: ContentNoise). A variation has as many frames as
    the plain transfer. Same seed, same motions."""
    return list(
        iter_variations(
            stylizer,
            content,
            style,
            options,
            count=count,
            seed=seed,
            amount=amount,
            timing=timing,
            noise=noise,
        )
    )


def iter_variations(
    stylizer: Stylizer,
    content: Motion,
    style: Style,
    options: TransferOptions | None = None,
    *,
    count: int,
    seed: int = 0,
    amount: float = 1.0,
    timing: float = 1.0,
    noise: float = DEFAULT_NOISE,
) -> Iterator[tuple[Motion, dict]]:
    """variations' motions one at a time, each made when it is asked for, so that a caller
    that writes each one out holds one variation, not `count`. The arguments are checked
    here, before the first is asked for."""
    options = options or TransferOptions()
    check_count(count)
    check_amount(amount)
    check_timing(timing)
    check_noise(noise)
    nearest = stylizer.nearest_styles(style.code, k=1)
    if not nearest:
        raise ModelInputError("the model has no style library to take a spread from")
    directions, scales = stylizer.library.spread(nearest[0][0])
    name_map = options.name_map
    rigs.joint_map(content.skeleton, name_map)
    axis = up_axis.detect(content, name_map, options.up_axis)
    first, stop = frame_range(content, options.start, options.end)
    work = up_axis.to_y_up(trim(content, first, stop), axis.axis)
    stride = cycles.stride_frames(work, name_map) if timing > 0 else None
    # The knots' timeline over the clip's span (first to last frame): at the model's 30 fps
    # the clip lasts at least that long, so its last segment is never shorter than a blend.
    span = (work.num_frames - 1) * work.frame_time
    knots = knot_count(span)
    plain = options.model_copy(update={"start": None, "end": None, "up": axis.axis.lower()})
    spread_of = nearest[0][0]

    def each() -> Iterator[tuple[Motion, dict]]:  # a generator: the checks above run now
        for i in range(count):
            codes = variation_knots(style.code, directions, scales, seed, i, knots, amount)
            source = source_frames(work.num_frames, seed, i, timing, stride)
            performed = work
            if timing > 0:
                # (the drift ends at 0 to within rounding: no frame past the end for it)
                longer = cycles.prolong(work, int(np.ceil(source[-1] - 1e-6)) + 1, name_map)
                performed = retime(longer, source)
            performed = up_axis.from_y_up(performed, axis.axis, content.skeleton)
            own_noise = ContentNoise(noise, (seed, i, 2)) if noise > 0 else None
            motion, info = _transfer(
                stylizer, performed, knot_timeline(codes, span), style.velocity, plain, own_noise
            )
            info.update(
                variation=i,
                seed=int(seed),
                spread_of=spread_of,
                knots=knots,
                noise=float(noise),
                timing={
                    "phase_frames": round(float(source[0]), 3),
                    "stride_frames": stride,
                    "pace_range": _pace_range(source),
                },
                frame_range=[first, stop],
            )
            yield motion, info

    return each()


def knot_timeline(codes: np.ndarray, seconds: float) -> np.ndarray | Timeline:
    """A variation's knots (K, 144) over a clip of `seconds`: K equal segments, each change
    crossfaded over a whole segment, so the code is always on its way from one knot to the
    next (one knot: that code)."""
    if len(codes) == 1:
        return codes[0]
    step = seconds / len(codes)
    return Timeline(tuple(Segment(k * step, c, step if k else 0.0) for k, c in enumerate(codes)))


def _pace_range(source: np.ndarray) -> list[float]:
    """[slowest, fastest] frames of content a frame of `source` advances (rounded, for info)."""
    pace = np.diff(source)
    return [round(float(pace.min()), 4), round(float(pace.max()), 4)] if len(pace) else [1.0, 1.0]


EXTEND_SEGMENT_SECONDS = 3.0  # one variation per this many seconds of an extended clip


def extended(
    stylizer: Stylizer,
    content: Motion,
    style: Style,
    options: TransferOptions | None = None,
    *,
    seconds: float,
    seed: int = 0,
    amount: float = 1.0,
    timing: float = 1.0,
    noise: float = DEFAULT_NOISE,
) -> tuple[Motion, dict]:
    """A cyclic content (a walk, a run) prolonged to `seconds` (motion/cycles.py: its cycle
    repeated, each repeat continuing from where the last one ended) and performed in the
    style with a chain of variations over it: a new variation every ~3 s, crossfaded over
    1 s (a style timeline), so the repeats are not performed alike; and at a pace that
    drifts slowly by up to 5 % x `timing` over the whole clip (variations.source_frames,
    without a phase), so the repeats of its loop last up to 5 % longer or shorter than the
    content's; and with a content noise over the whole clip (`noise`, ContentNoise), so no
    repeat moves quite like the last. Same seed, same motion."""
    options = options or TransferOptions()
    check_timing(timing)
    check_noise(noise)
    name_map = options.name_map
    rigs.joint_map(content.skeleton, name_map)
    axis = up_axis.detect(content, name_map, options.up_axis)
    first, stop = frame_range(content, options.start, options.end)
    work = up_axis.to_y_up(trim(content, first, stop), axis.axis)
    long, loop = cycles.extend(work, seconds, name_map)
    if timing > 0:
        # (the timing draw of a variation no request can have: index MAX_VARIATIONS)
        source = source_frames(long.num_frames, seed, MAX_VARIATIONS, timing)
        long = retime(long, source)
    long = up_axis.from_y_up(long, axis.axis, content.skeleton)
    count = int(min(MAX_VARIATIONS, max(1, np.ceil(seconds / EXTEND_SEGMENT_SECONDS))))
    nearest = stylizer.nearest_styles(style.code, k=1)
    if not nearest:
        raise ModelInputError("the model has no style library to take a spread from")
    directions, scales = stylizer.library.spread(nearest[0][0])
    codes = variation_codes(style.code, directions, scales, count, seed, amount)
    step = long.duration / count
    timeline = [
        TimedStyle(round(k * step, 3), Style(code, style.velocity), min(1.0, step / 2))
        for k, code in enumerate(codes)
    ]
    plain = options.model_copy(update={"start": None, "end": None, "up": axis.axis.lower()})
    # (the noise draw of a variation no request can have, as for the timing)
    own_noise = ContentNoise(noise, (seed, MAX_VARIATIONS, 2)) if noise > 0 else None
    out, info = transfer(stylizer, long, timeline, plain, noise=own_noise)
    info.update(
        extend={
            **loop,
            "seconds": float(seconds),
            "variations": count,
            "seed": seed,
            "noise": float(noise),
        },
        timing={"pace_range": _pace_range(source)} if timing > 0 else None,
    )
    info["frame_range"] = [first, stop]
    return out, info


# --- output ---------------------------------------------------------------------------------


def bvh_bytes(motion: Motion) -> bytes:
    return bvh.dumps(motion).encode()


FORMATS = ("bvh", "glb", "gltf")
MEDIA_TYPES = {
    "bvh": "text/plain; charset=utf-8",
    "glb": "model/gltf-binary",
    "gltf": "model/gltf+json",
}


def format_for(path: str) -> str:
    """The output format a file name asks for: its suffix's, bvh for '-' or a name without
    one; another suffix (.fbx, say) is refused rather than given BVH text under its name."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix or path == "-":
        return "bvh"
    if suffix not in FORMATS:
        known = ", ".join(f".{f}" for f in FORMATS)
        raise InputError(f"{path}: no output format for .{suffix} files; write {known}")
    return suffix


def output_bytes(motion: Motion, fmt: str = "bvh", up: str | None = None) -> bytes:
    """The output file: BVH in the motion's own axis, or glTF (Y-up, metres, as glTF
    requires) with `up` the motion's up axis (None: detected)."""
    if fmt == "bvh":
        return bvh_bytes(motion)
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    from motion import gltf, units

    axis = up or up_axis.detect(motion).axis
    y_up = up_axis.to_y_up(motion, axis)
    scale = units.metres_per_unit(y_up)
    return gltf.glb_bytes(y_up, scale) if fmt == "glb" else gltf.gltf_bytes(y_up, scale)


def variation_name(index: int, fmt: str) -> str:
    return f"variation_{index + 1:02d}.{fmt}"


def zip_bytes(files: Iterable[tuple[str, bytes]]) -> bytes:
    """A zip of (name, data) files, the same bytes for the same files (fixed timestamps)."""
    archive = ZipOutput()
    for name, data in files:
        archive.add(name, data)
    return archive.getvalue()


class ZipOutput:
    """A zip built in memory one file at a time (zip_bytes' bytes), so that each file's
    data can go once it is compressed in: variations are written one by one."""

    def __init__(self) -> None:
        import io
        import zipfile

        self._zipfile = zipfile
        self._buffer = io.BytesIO()
        self._archive = zipfile.ZipFile(self._buffer, "w", zipfile.ZIP_DEFLATED)

    def add(self, name: str, data: bytes) -> None:
        info = self._zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
        info.compress_type = self._zipfile.ZIP_DEFLATED
        info.external_attr = 0o644 << 16
        self._archive.writestr(info, data)

    def getvalue(self) -> bytes:
        """The zip's bytes (no file can be added after)."""
        self._archive.close()
        return self._buffer.getvalue()


def save_bvh(motion: Motion, path: Path) -> None:
    bvh.save(motion, path)


def _without_unseen_keypoints(tracks: Tracks) -> Tracks:
    """The tracks without keypoints the detector never found (e.g. the far ear in a side
    view), so that pose2d's joint table falls back to its next recipe (the nose for the
    head) instead of leaving that style joint empty for the whole clip."""
    seen = np.isfinite(tracks.keypoints[..., 0]) & (np.nan_to_num(tracks.keypoints[..., 2]) > 0)
    keep = np.flatnonzero(seen.any(axis=0))
    if len(keep) == len(tracks.joints):
        return tracks
    return replace(
        tracks, joints=tuple(tracks.joints[i] for i in keep), keypoints=tracks.keypoints[:, keep]
    )
