"""Agreement between two keypoint tracks of the same clip (e.g. ours vs OpenPose).

The reference may come from a rescaled copy of the video and be shifted by a few frames,
so one isotropic scale + translation and one frame offset are fitted (least squares,
offset by the smallest mean error) before measuring. Joints a tracker did not find are
masked. PCK@alpha counts errors under alpha x the clip's median torso length
(mid-shoulders to mid-hips, in the reference mapped into our pixels).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pose2d.tracks import Tracks

# The 13 joints BlazePose, OpenPose BODY_25 and COCO-17 all have.
COMMON_13 = (
    "nose",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)


@dataclass(frozen=True)
class Agreement:
    pck: float  # share of joint observations within alpha x torso
    mean_error: float  # pixels, in `ours`' frame
    median_torso: float  # pixels
    offset: int  # reference frame = our frame + offset
    scale: float  # ours ~ scale * reference + translation
    translation: tuple[float, float]
    pairs: int  # joint observations compared
    per_joint_error: dict[str, float]


def _xy(tracks: Tracks, names: tuple[str, ...]) -> np.ndarray:
    points = np.stack([tracks.joint(name) for name in names], axis=1).astype(np.float64)
    points[points[:, :, 2] <= 0, :2] = np.nan  # confidence 0 marks a joint not found
    return points[:, :, :2]


def _aligned(ours: np.ndarray, reference: np.ndarray, offset: int):
    start, stop = max(0, -offset), min(len(ours), len(reference) - offset)
    return ours[start:stop], reference[start + offset : stop + offset]


def _fit(ours: np.ndarray, reference: np.ndarray):
    """Least-squares scale + translation mapping reference points onto ours."""
    valid = np.isfinite(ours).all(-1) & np.isfinite(reference).all(-1)
    o, r = ours[valid], reference[valid]
    r_mean, o_mean = r.mean(0), o.mean(0)
    scale = np.sum((r - r_mean) * (o - o_mean)) / np.sum((r - r_mean) ** 2)
    return scale, o_mean - scale * r_mean


def agreement(
    ours: Tracks,
    reference: Tracks,
    alpha: float = 0.2,
    max_offset: int = 10,
    joints: tuple[str, ...] = COMMON_13,
) -> Agreement:
    a, b = _xy(ours, joints), _xy(reference, joints)
    best = None
    for offset in range(-max_offset, max_offset + 1):
        o, r = _aligned(a, b, offset)
        if len(o) < 10:
            continue
        scale, shift = _fit(o, r)
        errors = np.linalg.norm(o - (scale * r + shift), axis=-1)
        score = np.nanmean(errors)
        if best is None or score < best[0]:
            best = (score, offset, scale, shift, errors, scale * r + shift)
    if best is None:
        raise ValueError(f"the tracks share under 10 frames at every offset up to {max_offset}")
    _, offset, scale, shift, errors, mapped = best
    index = {name: i for i, name in enumerate(joints)}
    shoulders = (mapped[:, index["left_shoulder"]] + mapped[:, index["right_shoulder"]]) / 2
    hips = (mapped[:, index["left_hip"]] + mapped[:, index["right_hip"]]) / 2
    torso = float(np.nanmedian(np.linalg.norm(shoulders - hips, axis=-1)))
    observed = errors[np.isfinite(errors)]
    return Agreement(
        pck=float(np.mean(observed < alpha * torso)),
        mean_error=float(observed.mean()),
        median_torso=torso,
        offset=offset,
        scale=float(scale),
        translation=(float(shift[0]), float(shift[1])),
        pairs=int(observed.size),
        per_joint_error={name: float(np.nanmean(errors[:, i])) for name, i in index.items()},
    )
