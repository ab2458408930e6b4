"""The network's input and output representations (section 3.1), in numpy only.

Data preparation and torch-free inference both build their inputs here, so training and
serving share one definition. All functions work on the network's rig: the canonical rig of
motion.rigs (22 Bandai joints) without its static `joint_Root`, i.e. 21 joints with root
`Hips` (drop_static_root / add_static_root convert). Layouts, frame-major arrays:

- content features (T, 4J): the local joint rotations as unit quaternions (w, x, y, z),
  joint-major (channel 4j + k), with the root's rotation taken relative to the per-frame
  facing direction (a yaw about +Y) and the root translation dropped. Each quaternion's
  sign is chosen per frame to lie in the hemisphere of a fixed per-joint reference
  (stats.npz `content_reference`, the training data's average rotation of that joint), so
  q and -q never both occur and the choice needs no clip context.
- 3D style positions (T, J, 3): forward kinematics of those rotations with the root at the
  origin, i.e. joint positions relative to the root in the facing-aligned frame (+Z forward,
  +Y up), in centimetres of the canonical skeleton.
- 2D style positions (T, J2, 2): weak-perspective projection of the 3D style positions of
  the style2d joints (model.json; pose2d.joints.STYLE_JOINTS when training): rotate by a
  yaw about +Y, keep (x, y), multiply by a scale.

The networks see these transposed to channels-first (C, T) and normalised with the
statistics saved as stats.npz: (x - mean) / std per channel.
"""

from __future__ import annotations

import numpy as np

from motion import rotations as R
from motion.kinematics import facing_direction, forward_kinematics_arrays, yaw_rotation
from motion.rigs import FACING_JOINTS
from motion.skeleton import Motion, Skeleton


def drop_static_root(motion):
    """A canonical-rig Motion -> the same motion on 21 joints, Hips as the root.

    joint_Root is a static anchor in the canonical rig; its rotation (identity in the
    training data) is folded into Hips, and Hips' world position becomes the root
    translation.
    """
    sk = motion.skeleton
    if sk.names[0] != "joint_Root":
        return motion
    keep = list(range(1, sk.num_joints))
    skel = Skeleton(
        names=tuple(sk.names[j] for j in keep),
        parents=np.array([-1 if sk.parents[j] == 0 else sk.parents[j] - 1 for j in keep]),
        offsets=sk.offsets[keep],
        channels=tuple(sk.channels[j] for j in keep),
        end_sites={j - 1: o for j, o in sk.end_sites.items() if j > 0},
    )
    root_rot = motion.rotations[:, 0]
    local = motion.local_translations()
    rots = motion.rotations[:, keep].copy()
    rots[:, 0] = R.multiply(root_rot, rots[:, 0])
    hips_pos = local[:, 0] + R.rotate(root_rot, local[:, 1])
    return Motion(skel, rots, hips_pos, motion.frame_time)


def add_static_root(rotations: np.ndarray, hips_position: np.ndarray, canonical, frame_time):
    """Inverse of drop_static_root: 21-joint rotations (T, 21, 4) and the Hips path (T, 3)
    -> a Motion on the canonical skeleton (joint_Root identity at the origin)."""
    t = len(rotations)
    rots = np.concatenate([R.identity((t, 1)), rotations], axis=1)
    translations = np.broadcast_to(canonical.offsets, (t, canonical.num_joints, 3)).copy()
    translations[:, 0] = 0.0
    translations[:, 1] = hips_position
    return Motion(canonical, rots, np.zeros((t, 3)), frame_time, translations=translations)


def facing_indices(names) -> tuple[int, int, int, int]:
    """Indices in `names` of the joints that define the facing (hips and shoulders, section
    3.3)."""
    names = list(names)
    return tuple(names.index(n) for n in FACING_JOINTS)


def facing_yaw(positions: np.ndarray, names) -> np.ndarray:
    """(T, 4) per-frame yaw quaternions turning +Z onto the body's forward direction."""
    lh, rh, ls, rs = facing_indices(names)
    return yaw_rotation(facing_direction(positions, lh, rh, ls, rs))


def content_features(
    rotations: np.ndarray,
    parents: np.ndarray,
    offsets: np.ndarray,
    names,
    reference: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Content features (T, 4J) float32 and the per-frame facing yaw (T, 4) they remove.

    rotations: (T, J, 4) local rotations of the canonical rig. The facing is measured on the
    canonical skeleton (offsets), so it depends on the rotations only.
    reference: (J, 4) the hemisphere references (stats `content_reference`); None uses
    w >= 0 (only while the references themselves are being computed).
    """
    rotations = R.normalize(np.asarray(rotations, dtype=np.float64))
    t, j = rotations.shape[:2]
    local = np.broadcast_to(offsets, (t, j, 3)).copy()
    local[:, 0] = 0.0
    positions, _ = forward_kinematics_arrays(parents, rotations, local)
    yaw = facing_yaw(positions, names)
    rel = rotations.copy()
    rel[:, 0] = R.multiply(R.conjugate(yaw), rotations[:, 0])
    rel = align_hemisphere(rel, R.identity((j,)) if reference is None else reference)
    return rel.reshape(t, 4 * j).astype(np.float32), yaw


def align_hemisphere(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip each quaternion (..., J, 4) to have a non-negative dot with reference (J, 4)."""
    dot = np.sum(q * reference, axis=-1, keepdims=True)
    return np.where(dot < 0, -q, q)


def average_rotations(q: np.ndarray) -> np.ndarray:
    """(N, J, 4) -> (J, 4): per joint, the sign-invariant average rotation
    (principal eigenvector of sum q q^T), returned with w >= 0."""
    q = np.asarray(q, dtype=np.float64)
    out = np.empty(q.shape[1:])
    for j in range(q.shape[1]):
        _, vecs = np.linalg.eigh(q[:, j].T @ q[:, j])
        v = vecs[:, -1]
        out[j] = -v if v[0] < 0 else v
    return out


def rotations_from_features(features: np.ndarray, yaw: np.ndarray | None = None) -> np.ndarray:
    """Inverse of content_features: (T, 4J) (de-normalised) -> (T, J, 4) unit quaternions.

    yaw: the (T, 4) facing to put back on the root (the content clip's own facing); None
    leaves the root facing +Z.
    """
    t = features.shape[0]
    q = R.normalize(np.asarray(features, dtype=np.float64).reshape(t, -1, 4))
    if yaw is not None:
        q[:, 0] = R.multiply(yaw, q[:, 0])
    return q


def positions_3d(features: np.ndarray, parents: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """3D style positions (T, J, 3) float32 from content features (T, 4J)."""
    t = features.shape[0]
    q = R.normalize(np.asarray(features, dtype=np.float64).reshape(t, -1, 4))
    local = np.broadcast_to(offsets, q.shape[:2] + (3,)).copy()
    local[:, 0] = 0.0
    positions, _ = forward_kinematics_arrays(parents, q, local)
    return positions.astype(np.float32)


def project_2d(positions: np.ndarray, yaw_rad: float, scale: float) -> np.ndarray:
    """Weak-perspective projection (..., J, 2): yaw about +Y, drop depth, scale."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    x = c * positions[..., 0] + s * positions[..., 2]
    y = positions[..., 1]
    return (scale * np.stack([x, y], axis=-1)).astype(np.float32)


def body_scale_2d(xy: np.ndarray, names) -> float:
    """A length measured on 2D style positions (..., T, J2, 2) that barely depends on the
    view: median over frames of |Hips-Neck| + mean leg length (thigh + shin), which are
    near-vertical segments. Inference divides the training value (stats
    `pos2d_scale_reference`) by this to bring tracks in pixels to the training scale."""
    names = list(names)
    i = {
        n: names.index(n)
        for n in (
            "Hips",
            "Neck",
            "UpperLeg_L",
            "LowerLeg_L",
            "Foot_L",
            "UpperLeg_R",
            "LowerLeg_R",
            "Foot_R",
        )
    }
    seg = lambda a, b: np.linalg.norm(xy[..., i[a], :] - xy[..., i[b], :], axis=-1)  # noqa: E731
    legs = 0.5 * (
        seg("UpperLeg_L", "LowerLeg_L")
        + seg("LowerLeg_L", "Foot_L")
        + seg("UpperLeg_R", "LowerLeg_R")
        + seg("LowerLeg_R", "Foot_R")
    )
    return float(np.median(seg("Hips", "Neck") + legs))


def style_2d_from_tracks(xy: np.ndarray, names, scale_reference: float, y_down: bool = True):
    """2D style positions (T, J2, 2) from image tracks (T, J2, 2) of the style2d joints.

    Image x to the right and y up (flipped if y_down) for a camera in front of the person
    (within 90 degrees of their facing, as in training); root-relative (Hips subtracted per
    frame); scaled so that body_scale_2d matches the training data. Missing joints must be
    filled (interpolated) before.
    """
    xy = np.asarray(xy, dtype=np.float64).copy()
    if y_down:
        xy[..., 1] = -xy[..., 1]
    xy -= xy[:, list(names).index("Hips")][:, None]
    measured = body_scale_2d(xy, names)
    return (xy * (scale_reference / max(measured, 1e-9))).astype(np.float32)


def style_positions_from_pixels(
    pixels: np.ndarray, seen: np.ndarray, names, scale_reference: float
) -> np.ndarray:
    """2D style positions (T, J2, 2) from detected style-joint pixels (T, J2, 2), y down,
    `seen` (T, J2) marking the detected ones (every joint seen at least once): gaps filled
    linearly (ends held), then style_2d_from_tracks. Inference prepares tracks with this
    and detector-format training (model/training/detector_views.py) its rendered views."""
    filled = np.asarray(pixels, dtype=np.float64).copy()
    frames = np.arange(len(filled))
    for j in range(filled.shape[1]):
        valid = np.flatnonzero(seen[:, j])
        if len(valid) < len(filled):  # np.interp holds the ends, as fill_gaps(hold_ends)
            for c in range(filled.shape[2]):
                filled[:, j, c] = np.interp(frames, valid, filled[valid, j, c])
    return style_2d_from_tracks(filled, names, scale_reference)


def normalise(x: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(T, C) frame-major -> (C, T) channels-first, normalised: what the networks take."""
    x = np.asarray(x, dtype=np.float32).reshape(x.shape[0], -1)
    return ((x - mean) / std).T.astype(np.float32)


def denormalise(y: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(C, T) network output -> (T, C) in natural units."""
    return (np.asarray(y, dtype=np.float32).T * std + mean).astype(np.float32)


def channel_stats(x: np.ndarray, min_std: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and std of (N, C) samples; constant channels get std 1."""
    x = np.asarray(x, dtype=np.float64)
    mean = x.mean(0)
    std = x.std(0)
    std = np.where(std < min_std, 1.0, std)
    return mean.astype(np.float32), std.astype(np.float32)
