"""A style transfer from the input files to the output file, in the order the data flows.

    read_motion / load_motion    BVH -> Motion (the content, or a style example)
    track_video                  video -> Tracks (pose2d: a keypoint model on every frame)
    read_keypoints               OpenPose / COCO / tracks JSON -> Tracks
    style_from_tracks            Tracks -> Style (E_S^2D code, velocity factor)
    style_from_motion            Motion -> Style (E_S^3D code, velocity factor)
    library_style, mix_styles    named or stored styles -> Style
    transfer                     content Motion + Style + TransferOptions -> stylized Motion,
                                 in the content's rig, up axis and frame time (the network
                                 steps: model/runtime/transfer.py; around them: trimming, the
                                 up axis, the content's own joints, contact heights, in_place)
    bvh_bytes / save_bvh         Motion -> BVH
    output_bytes                 Motion -> BVH, or glTF (.glb / .gltf: motion/gltf.py)

The service (service/engine.py) and the command line (model/cli.py) both run
these; the networks are in model/runtime, the keypoints come from pose2d.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import pose2d
from model.options import TransferOptions
from model.runtime.errors import ModelInputError
from model.runtime.inference import MIN_FRAMES, Stylizer
from motion import bvh, rigs, up_axis
from motion import rotations as R
from motion.contacts import foot_contacts
from motion.errors import InputError, RigError
from motion.foot_cleanup import fix_foot_contacts
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion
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
    return [c - first for c in pose2d.shot_cuts(video) if first < c < (stop or 1 << 62)]


# --- style --------------------------------------------------------------------------------


def style_from_tracks(stylizer: Stylizer, tracks: Tracks, cuts: list[int] | None = None) -> Style:
    """E_S^2D code and velocity factor of 2D tracks from any source, read from the frames
    that show the style (pose2d.select_frames: one shot, one person, confidently seen;
    `cuts`: shot cuts of the video, pose2d.shot_cuts) as a robust mean of window codes."""
    selection = pose2d.select_frames(tracks, cuts or ())
    if selection.frames == 0:
        raise ModelInputError("too little usable motion: no frame shows the person clearly")
    used = tracks.select(slice(selection.first, selection.stop))
    try:
        pixels, confidence = pose2d.style_input(_without_unseen_keypoints(used), fps=stylizer.fps)
    except KeyError as exc:
        raise ModelInputError(f"the tracks lack a joint the style encoder needs: {exc}") from exc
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
    stylizer: Stylizer, content: Motion, style: Style, options: TransferOptions | None = None
) -> tuple[Motion, dict]:
    """The content performed in the style, in its own rig, up axis and frame time, and an
    info dict (ms per step, velocity factors, warp factor, foot contacts, up axis, frames).

    Around the networks' steps (model/runtime/transfer.py): the content is trimmed to
    start/end and turned Y-up; afterwards the joints the canonical rig lacks get the
    content's own rotations back, the feet their contact heights, the root its travel
    removed (in_place), and the result its own up axis.
    """
    options = options or TransferOptions()
    name_map = options.name_map
    rigs.joint_map(content.skeleton, name_map)  # an unmappable rig is the first error
    axis = up_axis.detect(content, name_map, options.up_axis)
    first, stop = frame_range(content, options.start, options.end)
    work = up_axis.to_y_up(trim(content, first, stop), axis.axis)
    out, info = stylizer.transfer(
        work,
        style.code,
        strength=options.strength,
        foot_fix=options.foot_fix,
        velocity_warp=options.velocity_warp,
        style_velocity=style.velocity,
        name_map=name_map,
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
    """The output format a file name asks for (bvh for '-' or an unknown suffix)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    return suffix if suffix in FORMATS else "bvh"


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
