"""Trunk pitch offsets: the same take leaning further forward or back (a training augmentation).

Measured (docs/where-the-style-goes.md): the decoder F only produces the trunk postures of
the training styles. It decodes a walk that leans 30 degrees, coded by its own style code,
at -2 to +7 degrees, and adds about half of a style's lean even on the training actor; E_C's
code carries no static posture. So a posture must come from the style code, and F has
only ever been asked for the few the data holds.

This turns a window's trunk about the body's lateral axis (x in the facing-aligned frame:
+Z forward, +Y up, x the body's left), half the angle at the spine and half at the chest:
the chest and everything above it turn by the whole angle, the legs are unchanged, and the
neck's lean over the hips (motion/metrics.py) changes by about half the angle on the
Bandai rig, whose first spine bone does not turn. Config.
posture_pitch_range_deg applies one angle to a content window and to the other window of
its style that eq. 3 codes (train.py): a leaning take's own code must then decode to its
own lean. The style windows of the translation and D's real windows are left as they are.

Both views of a window are turned: its local rotations (E_C's input and eq. 3's rotation
target) and its 3D positions (the style encoder's input and the position target);
forward kinematics of the turned rotations gives the turned positions (tested).
"""

from __future__ import annotations

import torch

from model.training.fk import quat_multiply

TRUNK = ("Spine", "Chest")  # each turns by half the angle, the spine first


def _about_x(angles: torch.Tensor) -> torch.Tensor:
    """(...) angles in radians -> (..., 4) quaternions (w, x, y, z) about +x."""
    half = 0.5 * angles
    zero = torch.zeros_like(half)
    return torch.stack([torch.cos(half), torch.sin(half), zero, zero], dim=-1)


def _conjugate(q: torch.Tensor) -> torch.Tensor:
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=q.device)


def _globals(rotations: torch.Tensor, parents: list[int], upto: int) -> list[torch.Tensor]:
    """Global rotations (..., 4) of joints 0..upto (parents come before children)."""
    glob: list[torch.Tensor] = []
    for j in range(upto + 1):
        p = parents[j]
        glob.append(rotations[..., j, :] if p < 0 else quat_multiply(glob[p], rotations[..., j, :]))
    return glob


def pitch_rotations(
    rotations: torch.Tensor, parents: list[int], trunk: list[int], angles: torch.Tensor
) -> torch.Tensor:
    """Local rotations (B, T, J, 4) with the trunk pitched by `angles` (B,) radians.

    A world turn R at joint j keeps j's parent and changes j's local rotation to
    G_p^-1 R G_p L_j (G_p the parent's global rotation). The turns of the trunk's joints are
    all about the same world axis, so they commute and G_p can be the unturned one.
    """
    out = rotations.clone()
    glob = _globals(rotations, parents, max(parents[j] for j in trunk))
    turn = _about_x(angles / len(trunk))[:, None, :].expand(*rotations.shape[:2], 4)
    for j in trunk:
        g = glob[parents[j]]
        local_turn = quat_multiply(quat_multiply(_conjugate(g), turn), g)
        out[..., j, :] = quat_multiply(local_turn, rotations[..., j, :])
    return out


def subtree(parents: list[int], root: int) -> list[int]:
    """`root` and every joint below it."""
    inside = {root}
    for j, p in enumerate(parents):
        if p in inside:
            inside.add(j)
    return sorted(inside)


def pitch_positions(
    positions: torch.Tensor, parents: list[int], trunk: list[int], angles: torch.Tensor
) -> torch.Tensor:
    """Joint positions (B, T, J, 3) with the trunk pitched by `angles` (B,) radians: each
    trunk joint's subtree turned about that joint's (already turned) position."""
    out = positions.clone()
    c = torch.cos(angles / len(trunk))[:, None, None]
    s = torch.sin(angles / len(trunk))[:, None, None]
    for j in trunk:
        moved = subtree(parents, j)
        pivot = out[:, :, j : j + 1]
        rel = out[:, :, moved] - pivot
        y, z = rel[..., 1], rel[..., 2]
        # about +x: y -> y cos - z sin, z -> y sin + z cos (+Y up turns toward +Z forward)
        turned = torch.stack([rel[..., 0], c * y - s * z, s * y + c * z], dim=-1)
        out[:, :, moved] = pivot + turned
    return out


def align_hemisphere(rotations: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """Each quaternion (..., J, 4) flipped to a non-negative dot with reference (J, 4), the
    content features' sign convention (model/runtime/representation.py)."""
    sign = torch.where((rotations * reference).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    return rotations * sign
