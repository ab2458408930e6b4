"""Differentiable forward kinematics in torch (section 3.2: losses on positions too).

Same conventions as motion/kinematics.py: quaternions (w, x, y, z), Hamilton product,
global = parent_global * local, position = parent_position + parent_global.rotate(offset).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def quat_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


class ForwardKinematics(nn.Module):
    """Joint positions (..., J, 3) from local rotations (..., J, 4) of a fixed skeleton."""

    offsets: torch.Tensor  # a registered buffer

    def __init__(self, parents: np.ndarray, offsets: np.ndarray):
        super().__init__()
        self.parents = [int(p) for p in parents]
        self.register_buffer("offsets", torch.as_tensor(np.asarray(offsets), dtype=torch.float32))

    def forward(self, rotations: torch.Tensor, root: torch.Tensor | None = None) -> torch.Tensor:
        """rotations are normalised here (network outputs are not unit length).

        root: (..., 3) root position; None puts the root at the origin.
        """
        # The decoder's output arrives channels-first (the quaternions' axis strided); every
        # per-joint op below is 1.4x faster, forward and backward, on a contiguous copy.
        rotations = rotations.contiguous()
        q = rotations / rotations.norm(dim=-1, keepdim=True).clamp_min(1e-8)
        offsets = self.offsets.to(q.dtype)
        glob: list[torch.Tensor] = []
        pos: list[torch.Tensor] = []
        for j, p in enumerate(self.parents):
            if p < 0:
                glob.append(q[..., j, :])
                pos.append(torch.zeros_like(q[..., j, :3]) if root is None else root)
            else:
                glob.append(quat_multiply(glob[p], q[..., j, :]))
                pos.append(pos[p] + quat_rotate(glob[p], offsets[j].expand_as(pos[p])))
        return torch.stack(pos, dim=-2)
