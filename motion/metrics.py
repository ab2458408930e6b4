"""The motion figures an animator sees: smoothness, posture and fidelity of a clip.

The same definitions as `data/tools/motion_metrics.py` (the figures the issues quote), on
the project's own data model, so evaluation and tests report numbers that agree with that
script (tests/motion/test_metrics.py checks it on the samples). All positions are root-relative,
turned so the character faces +Z (facing from hips and shoulders, smoothed over time), in body
heights H (median over frames of the vertical extent), resampled to 30 fps:

- hf: share of joint-velocity energy above 5 Hz (real mocap is typically <= 0.02);
- accel: mean joint acceleration, H/s^2;
- lean_deg: mean forward lean of the neck over the hips, degrees (positive = forward);
- mpjpe: mean joint distance between two clips, frame by frame over the shorter one, in H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

FPS = 30.0
HF_CUTOFF_HZ = 5.0
# Names of the joints the figures need, per rig family (same table as the shared script).
ALIASES = {
    "hips": ("Hips", "pelvis", "hip", "mixamorig:Hips"),
    "neck": ("Neck", "Neck1", "neck_01", "mixamorig:Neck"),
    "lleg": ("LeftUpLeg", "UpperLeg_L", "thigh_l", "LeftHip", "mixamorig:LeftUpLeg"),
    "rleg": ("RightUpLeg", "UpperLeg_R", "thigh_r", "RightHip", "mixamorig:RightUpLeg"),
    "larm": ("LeftArm", "UpperArm_L", "upperarm_l", "LeftShoulder", "mixamorig:LeftArm"),
    "rarm": ("RightArm", "UpperArm_R", "upperarm_r", "RightShoulder", "mixamorig:RightArm"),
}


@dataclass(frozen=True)
class Figures:
    frames_30fps: int
    hf: float
    accel: float
    lean_deg: float

    def as_dict(self) -> dict:
        return {
            "frames_30fps": self.frames_30fps,
            "hf": self.hf,
            "accel": self.accel,
            "lean_deg": self.lean_deg,
        }


def find_joint(names, key: str) -> int:
    names = list(names)
    for n in ALIASES[key]:
        if n in names:
            return names.index(n)
    raise ValueError(f"no {key} joint among {names[:8]}...")


def resample_positions(positions: np.ndarray, fps: float, rate: float = FPS) -> np.ndarray:
    """(T, J, 3) at `fps` -> at `rate` (30 fps), linear interpolation per coordinate."""
    t = np.arange(len(positions)) / fps
    tn = np.arange(0, t[-1] + 1e-9, 1.0 / rate)
    flat = positions.reshape(len(positions), -1)
    out = np.stack([np.interp(tn, t, flat[:, k]) for k in range(flat.shape[1])], 1)
    return out.reshape(len(tn), *positions.shape[1:])


def _gaussian_smooth(x: np.ndarray, sigma: float = 15) -> np.ndarray:
    r = int(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    xp = np.pad(x, [(r, r)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 0, xp)


def local_positions(positions: np.ndarray, names, fps: float, rate: float = FPS) -> np.ndarray:
    """World positions (T, J, 3) -> root-relative, facing +Z, in body heights, at `rate`."""
    pos = resample_positions(np.asarray(positions, dtype=np.float64), fps, rate)
    height = np.median(pos[..., 1].max(1) - pos[..., 1].min(1))
    across = (pos[:, find_joint(names, "lleg")] - pos[:, find_joint(names, "rleg")]) + (
        pos[:, find_joint(names, "larm")] - pos[:, find_joint(names, "rarm")]
    )
    fwd = np.cross(across, [0, 1.0, 0])
    fwd[:, 1] = 0
    fwd = _gaussian_smooth(fwd)
    yaw = np.arctan2(fwd[:, 0], fwd[:, 2])
    rel = pos - pos[:, find_joint(names, "hips")][:, None]
    c, s = np.cos(-yaw)[:, None], np.sin(-yaw)[:, None]
    out = rel.copy()
    out[..., 0] = c * rel[..., 0] + s * rel[..., 2]
    out[..., 2] = -s * rel[..., 0] + c * rel[..., 2]
    return out / height


def lean_deg(loc: np.ndarray, top: int, base: int) -> float:
    """Mean forward lean (degrees, positive = forward) of joint `top` over joint `base` in
    local positions (T, J, 3) facing +Z."""
    d = loc[:, top] - loc[:, base]
    return float(np.degrees(np.arctan2(d[:, 2], d[:, 1])).mean())


def figures_of_local(loc: np.ndarray, names, rate: float = FPS) -> Figures:
    """HF share, mean acceleration and lean of local positions (T, J, 3) at `rate` fps."""
    v = np.diff(loc, axis=0) * rate
    f = np.fft.rfftfreq(len(v), 1 / rate)
    e = np.abs(np.fft.rfft(v - v.mean(0), axis=0)) ** 2
    acc = np.linalg.norm(np.diff(loc, 2, axis=0), axis=-1) * rate**2
    lean = lean_deg(loc, find_joint(names, "neck"), find_joint(names, "hips"))
    return Figures(
        len(loc), float(e[f > HF_CUTOFF_HZ].sum() / e.sum()), float(acc.mean()), float(lean)
    )


def motion_local(motion: Motion, rate: float = FPS) -> np.ndarray:
    positions, _ = forward_kinematics(motion)
    return local_positions(positions, motion.skeleton.names, motion.fps, rate)


def figures(motion: Motion, rate: float = FPS) -> Figures:
    """The figures of one clip (any Y-up rig the ALIASES know), analysed at `rate` fps: 30
    as the shared script does; the clip's own rate shows what 30 fps hides (a kink at every
    key of an upsampled clip is energy above 5 Hz only at the higher rate)."""
    return figures_of_local(motion_local(motion, rate), motion.skeleton.names, rate)


def mpjpe(a: Motion, b: Motion) -> float:
    """Mean per-joint distance of b from a, in body heights (same joints, any frame rate)."""
    la, lb = motion_local(a), motion_local(b)
    if la.shape[1] != lb.shape[1]:
        raise ValueError("the two clips have different joint counts")
    n = min(len(la), len(lb))
    return float(np.linalg.norm(la[:n] - lb[:n], axis=-1).mean())
