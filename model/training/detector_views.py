"""What a keypoint detector sees of a 3D training window: the "detector-v1" 2D style input.

E_S^2D was first trained on weak-perspective projections of the rig's own joints (the root
at the rig's Hips joint, the neck at its Neck joint). A detector sees something else: its
hip keypoints sit at the thigh heads (the hip centre is their midpoint), its neck is the
midpoint of the shoulders, its head is the midpoint of the ears, the camera is a
perspective camera at some height and pitch, and every keypoint carries the detector's own
error. `detector_views` renders training windows that way, in pixels, and then prepares
them exactly as inference prepares tracks (`Stylizer.positions_2d`): the recipes of
pose2d.joints on the keypoint names, gaps filled, root-relative, scaled by the body's 2D
size. numpy only; the random draws come from one numpy Generator.

The per-keypoint error is measured (`measure_noise`): BlazePose on the sample clip against
the OpenPose keypoints its authors computed, after one scale + translation and frame offset
(pose2d.compare), as a share of the torso length; it is stored in detector_noise.json.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from model.runtime import representation as rep
from model.training import mirror
from motion import rotations as R
from pose2d.joints import STYLE_JOINTS, recipe_for

NOISE_FILE = Path(__file__).resolve().parent / "detector_noise.json"

# Detector keypoint -> the rig joint it sits on (positions_3d joint names). The ears and
# the toe tips are placed from the head's orientation and the foot (see keypoints_from_rig).
KEYPOINT_JOINTS = {
    "left_shoulder": "UpperArm_L",
    "right_shoulder": "UpperArm_R",
    "left_elbow": "LowerArm_L",
    "right_elbow": "LowerArm_R",
    "left_wrist": "Hand_L",
    "right_wrist": "Hand_R",
    "left_hip": "UpperLeg_L",
    "right_hip": "UpperLeg_R",
    "left_knee": "LowerLeg_L",
    "right_knee": "LowerLeg_R",
    "left_ankle": "Foot_L",
    "right_ankle": "Foot_R",
}
KEYPOINTS = (*KEYPOINT_JOINTS, "left_ear", "right_ear", "left_foot_index", "right_foot_index")
# Ears: this far (cm) from the rig's Head joint along the head's own up axis (its local +X,
# the bone direction of the rig) and this far to each side; toe tips: this share of the
# ankle-to-ball vector beyond the ball of the foot (the rig's Toes joint).
EAR_UP_CM = 7.5
EAR_SIDE_CM = 7.0
TOE_TIP = 0.5
# Left/right pairs a detector may swap.
SWAP_PAIRS = (("left_wrist", "right_wrist"), ("left_elbow", "right_elbow"),
              ("left_ankle", "right_ankle"), ("left_knee", "right_knee"),
              ("left_foot_index", "right_foot_index"))  # fmt: skip


@dataclass(frozen=True)
class Cameras:
    """Ranges of the random perspective cameras (cm, degrees, pixels)."""

    yaw_deg: float = 90.0  # about the person, from in front
    distance: tuple[float, float] = (250.0, 800.0)
    height: tuple[float, float] = (50.0, 230.0)  # above the ground
    focal_px: tuple[float, float] = (700.0, 2200.0)
    pitch_jitter_deg: float = 4.0  # around looking at the hips
    roll_deg: float = 4.0
    fps: tuple[float, float] = (23.976, 30.0)  # the source frame rate, resampled to 30


@dataclass(frozen=True)
class Noise:
    """Keypoint error: per keypoint std (one coordinate) as a share of the torso length."""

    sigma: dict[str, float]
    scale: float = 1.0  # multiplies every sigma (a draw per window in [0.5, 1.5] x this)
    outliers: float = 0.01  # share of keypoint observations with a gross error
    swaps: float = 0.005  # share of frames where a left/right pair is swapped
    dropouts: float = 0.02  # share of keypoint observations missing
    occlusions: float = 0.1  # share of windows with one keypoint missing for 3-10 frames
    missing_frames: float = 0.03  # share of frames without any keypoint

    @classmethod
    def load(cls, path: Path = NOISE_FILE) -> Noise:
        data = json.loads(Path(path).read_text())
        return cls(sigma={k: float(v) for k, v in data["sigma_torso"].items()})

    def std(self, name: str) -> float:
        return self.sigma.get(name, float(np.median(list(self.sigma.values()))))


def head_up(features: np.ndarray, parents: np.ndarray, joints) -> np.ndarray:
    """(..., 3) the Head joint's up axis (its local +X) in the facing-aligned frame, from
    content features (..., 4J) (the root relative to the facing, as positions_3d uses)."""
    q = R.normalize(np.asarray(features, dtype=np.float64).reshape(*features.shape[:-1], -1, 4))
    head = list(joints).index("Head")
    chain = [head]
    while parents[chain[-1]] >= 0:
        chain.append(int(parents[chain[-1]]))
    g = q[..., chain[-1], :]
    for j in reversed(chain[:-1]):
        g = R.multiply(g, q[..., j, :])
    axis = np.broadcast_to(np.array([1.0, 0.0, 0.0]), g.shape[:-1] + (3,))
    return R.rotate(g, axis)


def mirrored(positions: np.ndarray, up: np.ndarray, joints) -> tuple[np.ndarray, np.ndarray]:
    """The left-right mirror image of 3D style positions (..., J, 3) and head up axes
    (..., 3) in the facing-aligned frame (x is the body's left): x negated, the _L and _R
    joints swapped. The same performance by someone of the other handedness."""
    return mirror.positions(positions, joints), up * mirror.WORLD_FLIP.astype(np.asarray(up).dtype)


def keypoints_from_rig(positions: np.ndarray, up: np.ndarray, joints) -> np.ndarray:
    """(..., K, 3) the KEYPOINTS of 3D style positions (..., J, 3) and head up axes (..., 3)."""
    names = list(joints)
    out = [positions[..., names.index(KEYPOINT_JOINTS[k]), :] for k in KEYPOINT_JOINTS]
    head = positions[..., names.index("Head"), :]
    side = (
        positions[..., names.index("UpperArm_L"), :] - positions[..., names.index("UpperArm_R"), :]
    )
    side = side - np.sum(side * up, -1, keepdims=True) * up
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-6)
    centre = head + EAR_UP_CM * up
    out += [centre + EAR_SIDE_CM * side, centre - EAR_SIDE_CM * side]
    for s in ("L", "R"):
        foot = positions[..., names.index(f"Foot_{s}"), :]
        toes = positions[..., names.index(f"Toes_{s}"), :]
        out.append(toes + TOE_TIP * (toes - foot))
    return np.stack(out, axis=-2)


def project(points: np.ndarray, rng: np.random.Generator, cams: Cameras, hips_height: float):
    """Perspective pixels (B, T, K, 2), image y down, of root-relative points (B, T, K, 3)
    (facing-aligned: +Z forward, +Y up) with the root hips_height above the ground, one
    random camera per window."""
    b = len(points)
    yaw = np.radians(rng.uniform(-cams.yaw_deg, cams.yaw_deg, b))
    dist = rng.uniform(*cams.distance, b)
    height = rng.uniform(*cams.height, b) - hips_height  # relative to the root
    focal = rng.uniform(*cams.focal_px, b)
    centre = np.stack([dist * np.sin(yaw), height, dist * np.cos(yaw)], -1)
    forward = -centre / np.linalg.norm(centre, axis=-1, keepdims=True)  # looks at the root
    pitch = np.radians(rng.normal(0, cams.pitch_jitter_deg, b))
    forward = forward + pitch[:, None] * np.array([0.0, 1.0, 0.0])
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    up = np.cross(right, forward)
    roll = np.radians(
        np.clip(rng.normal(0, cams.roll_deg, b), -3 * cams.roll_deg, 3 * cams.roll_deg)
    )
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    right, up = c * right + s * up, c * up - s * right
    rel = points - centre[:, None, None]
    x = np.einsum("btkc,bc->btk", rel, right)
    y = np.einsum("btkc,bc->btk", rel, up)
    z = np.einsum("btkc,bc->btk", rel, forward)
    z = np.maximum(z, 1.0)
    f = focal[:, None, None]
    return np.stack([640.0 + f * x / z, 360.0 - f * y / z], -1)


def _lerp_frames(x: np.ndarray, at: np.ndarray) -> np.ndarray:
    """x (B, T, ...) at fractional frame indices `at` (N,) along axis 1, clamped."""
    at = np.clip(at, 0, x.shape[1] - 1)
    lo = np.floor(at).astype(int)
    hi = np.minimum(lo + 1, x.shape[1] - 1)
    w = (at - lo).reshape((1, -1) + (1,) * (x.ndim - 2))
    return (1 - w) * x[:, lo] + w * x[:, hi]


def _ar1(rng: np.random.Generator, shape: tuple, rho: np.ndarray) -> np.ndarray:
    """Unit-variance AR(1) noise along axis 1 of `shape` (B, T, ...), rho (B,) per window."""
    white = rng.standard_normal(shape)
    r = rho.reshape((-1,) + (1,) * (len(shape) - 2))
    out = np.empty(shape)
    out[:, 0] = white[:, 0]
    for t in range(1, shape[1]):
        out[:, t] = r * out[:, t - 1] + np.sqrt(1 - r**2) * white[:, t]
    return out


def detector_views(
    positions: np.ndarray,
    up: np.ndarray,
    joints,
    rng: np.random.Generator,
    noise: Noise | None,
    scale_reference: float,
    cams: Cameras = Cameras(),
    hips_height: float = 94.0,
) -> np.ndarray:
    """2D style positions (B, T, J2, 2) float32 of 3D windows (B, T, J, 3) as a detector at
    a random camera sees them, prepared exactly as inference prepares tracks: pose2d's
    recipes for the style joints (a joint is seen when all its keypoints are), then
    representation.style_positions_from_pixels. noise None: exact keypoints."""
    pixels, seen = detector_pixels(positions, up, joints, rng, noise, cams, hips_height)
    out = np.empty(pixels.shape[:2] + (len(STYLE_JOINTS), 2), np.float32)
    recipes = [recipe_for(j, KEYPOINTS) for j in STYLE_JOINTS]
    style_px = np.stack([pixels[:, :, list(r)].mean(2) for r in recipes], 2)
    style_seen = np.stack([seen[:, :, list(r)].all(2) for r in recipes], 2)
    for i in range(len(pixels)):
        s = style_seen[i]
        s[:, ~s.any(0)] = True  # a keypoint never seen in a window: keep the noisy guess
        out[i] = rep.style_positions_from_pixels(style_px[i], s, STYLE_JOINTS, scale_reference)
    return out


def detector_pixels(
    positions: np.ndarray,
    up: np.ndarray,
    joints,
    rng: np.random.Generator,
    noise: Noise | None,
    cams: Cameras = Cameras(),
    hips_height: float = 94.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(pixels (B, T, K, 2) at 30 fps, image y down, seen (B, T, K)) of the KEYPOINTS of 3D
    windows (B, T, J, 3) with head up axes (B, T, 3): one random camera per window, the
    source video's frame rate, keypoint noise, swaps, dropouts and missing frames, then
    pose2d's linear resampling to 30 fps."""
    b, t = positions.shape[:2]
    kp3 = keypoints_from_rig(positions, up, joints)
    # The source video's frame rate: the detector sees frames at fps_src, pose2d resamples
    # its tracks to the model's 30 fps by linear interpolation.
    fps_src = rng.uniform(*cams.fps) if noise is not None else 30.0
    n_src = int(np.floor((t - 1) * fps_src / 30.0)) + 1
    phase = rng.uniform(0, 30.0 / fps_src) if noise is not None else 0.0
    src_at = phase + np.arange(n_src) * 30.0 / fps_src
    pixels = project(_lerp_frames(kp3, src_at), rng, cams, hips_height)
    seen = np.ones(pixels.shape[:3], bool)
    if noise is not None:
        names = list(KEYPOINTS)
        shoulders = pixels[:, :, [names.index("left_shoulder"), names.index("right_shoulder")]]
        hips = pixels[:, :, [names.index("left_hip"), names.index("right_hip")]]
        torso = np.asarray(
            np.median(np.linalg.norm(shoulders.mean(2) - hips.mean(2), axis=-1), axis=1)
        )  # (B,) pixels
        sigma = np.array([noise.std(k) for k in KEYPOINTS]) * noise.scale
        level = np.asarray(rng.uniform(0.5, 1.5, b))[:, None, None] * torso[:, None, None]
        rho = np.asarray(rng.uniform(0.0, 0.9, b))
        err = _ar1(rng, pixels.shape, rho) * (sigma[None, None, :] * level)[..., None]
        gross = rng.random(pixels.shape[:3]) < noise.outliers
        err += gross[..., None] * rng.normal(0, 0.25, pixels.shape) * torso[:, None, None, None]
        pixels = pixels + err
        for a, c in SWAP_PAIRS:
            swap = rng.random((b, n_src)) < noise.swaps
            ia, ic = names.index(a), names.index(c)
            pa, pc = pixels[:, :, ia].copy(), pixels[:, :, ic].copy()
            pixels[:, :, ia] = np.where(swap[..., None], pc, pa)
            pixels[:, :, ic] = np.where(swap[..., None], pa, pc)
        seen &= rng.random(seen.shape) >= noise.dropouts
        seen &= (rng.random((b, n_src)) >= noise.missing_frames)[..., None]
        for i in np.flatnonzero(rng.random(b) < noise.occlusions):
            k, length = rng.integers(len(names)), rng.integers(3, 11)
            first = rng.integers(0, max(1, n_src - length))
            seen[i, first : first + length, k] = False
    # Back to 30 fps, as pose2d resamples tracks.
    frame_at = (np.arange(t) * fps_src / 30.0) - phase * fps_src / 30.0
    pixels30 = _lerp_frames(pixels, frame_at)
    seen30 = _lerp_frames(seen.astype(np.float64), frame_at) > 0.999
    return pixels30, seen30


def measure_noise(ours, reference) -> dict:
    """Per keypoint error of `ours` (BlazePose Tracks) against `reference` (OpenPose Tracks
    of the same clip): the std of one coordinate's residual, in torso lengths, after one
    scale + translation and frame offset (pose2d.compare.agreement)."""
    from pose2d.compare import agreement

    names = tuple(k for k in KEYPOINTS if k in ours.joints and k in reference.joints)
    fit = agreement(ours, reference, joints=names)
    # mean |error| of a 2D isotropic Gaussian = sigma * sqrt(pi / 2)
    sigma = {
        k: fit.per_joint_error[k] / np.sqrt(np.pi / 2) / fit.median_torso
        for k in names
        if np.isfinite(fit.per_joint_error[k])  # a keypoint the reference never found
    }
    return {
        "what": "BlazePose (pose2d, bundled) against the authors' OpenPose keypoints of "
        "data/samples/video/27_Tennage_Hooligan.mp4: per keypoint std of one "
        "coordinate of the residual, as a share of the median torso length",
        "frame_offset": fit.offset,
        "median_torso_px": fit.median_torso,
        "pck_0.2": fit.pck,
        "sigma_torso": sigma,
    }
