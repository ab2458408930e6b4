"""A style transfer from the input files to the output file, in the order the data flows.

    read_motion / load_motion    BVH -> Motion (the content, or a style example)
    track_video                  video -> Tracks (pose2d: a keypoint model on every frame)
    read_keypoints               OpenPose / COCO / tracks JSON -> Tracks
    style_from_tracks            Tracks -> Style (E_S^2D code, velocity factor)
    style_from_motion            Motion -> Style (E_S^3D code, velocity factor)
    library_style, mix_styles    named or stored styles -> Style
    transfer                     content Motion + Style -> stylized Motion, in the content's
                                 rig (the steps: model/runtime/transfer.py)
    bvh_bytes / save_bvh         Motion -> BVH

The service (service/engine.py) and the command line (model/runtime/cli.py) both run
these; the networks are in model/runtime, the keypoints come from pose2d.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import pose2d
from model.runtime.errors import ModelInputError
from model.runtime.inference import Stylizer
from motion import bvh
from motion.skeleton import Motion
from pose2d.detector import KeypointModel
from pose2d.joints import STYLE_JOINTS
from pose2d.tracks import Tracks
from pose2d.video import DEFAULT_MAX_SECONDS


@dataclass(frozen=True)
class Style:
    code: np.ndarray  # (144,) float32 style code z_s
    velocity: float | None  # its global velocity factor V (paper eq. 2), None when unknown


@dataclass(frozen=True)
class TransferOptions:
    strength: float = 1.0  # 0 keeps the content's own style, 1 applies the target's
    foot_fix: bool = True  # pin the feet during the content's contacts (section 3.1)
    velocity_warp: bool = True  # warp time to the style's velocity (eq. 2)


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


def read_keypoints(path: Path, fps: float = 30.0) -> Tracks:
    return pose2d.read_keypoints(path, fps=fps)


# --- style --------------------------------------------------------------------------------


def style_from_tracks(stylizer: Stylizer, tracks: Tracks) -> Style:
    """E_S^2D code and velocity factor of 2D tracks from any source."""
    try:
        pixels, confidence = pose2d.style_input(_without_unseen_keypoints(tracks), fps=stylizer.fps)
    except KeyError as exc:
        raise ModelInputError(f"the tracks lack a joint the style encoder needs: {exc}") from exc
    positions = stylizer.positions_2d(pixels, confidence > 0, STYLE_JOINTS)
    return Style(stylizer.code_2d(positions), stylizer.velocity_2d(positions))


def style_from_motion(stylizer: Stylizer, motion: Motion) -> Style:
    """E_S^3D code and velocity factor of a 3D style example in any mapped rig."""
    code, velocity = stylizer.style_from_motion(motion)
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
    stylizer: Stylizer, content: Motion, style: Style, options: TransferOptions = TransferOptions()
) -> tuple[Motion, dict]:
    """The content performed in the style, in its own rig and frame time, and an info dict
    (ms per step, velocity factors, warp factor, foot contacts)."""
    return stylizer.transfer(
        content,
        style.code,
        strength=options.strength,
        foot_fix=options.foot_fix,
        velocity_warp=options.velocity_warp,
        style_velocity=style.velocity,
    )


# --- output ---------------------------------------------------------------------------------


def bvh_bytes(motion: Motion) -> bytes:
    return bvh.dumps(motion).encode()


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
