"""The losses of section 3.2-3.3, equations 3 to 8, on torch tensors.

Content consistency (eq. 3) is applied to the rotations and, through the FK layer, to the
joint positions, both in normalised units. Norms follow the paper: L1 for eqs. 3 and 5,
squared L2 for eqs. 4 and 6, plain L2 distances inside the triplet hinge (eq. 7).
"""

from __future__ import annotations

import math

import torch


def content_consistency(out_rot, target_rot, out_pos, target_pos, position_weight=1.0):
    """Eq. 3: || F(E_C(m^s) | E_S(n^s)) - m^s ||_1, on rotations and FK positions."""
    rot = (out_rot - target_rot).abs().mean()
    pos = (out_pos - target_pos).abs().mean()
    return rot + position_weight * pos


def _pick(scores: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """D^t: the discriminator output of each sample's own style label."""
    return scores.gather(1, labels[:, None])[:, 0]


def discriminator_adversarial(real_scores, real_labels, fake_scores, fake_labels):
    """Eq. 4 for D (multi-class LSGAN): only the output of the clip's style is penalised."""
    real = (_pick(real_scores, real_labels) - 1).pow(2).mean()
    fake = _pick(fake_scores, fake_labels).pow(2).mean()
    return real + fake


def r1_penalty(real_scores, real_labels, real_inputs):
    """Mean over the batch of ||d D_s(x) / d x||^2 for real clips x of style s (R1); the
    graph is kept so that D's update descends it."""
    (grad,) = torch.autograd.grad(
        _pick(real_scores, real_labels).sum(), real_inputs, create_graph=True
    )
    return grad.pow(2).flatten(1).sum(1).mean()


def generator_adversarial(fake_scores, target_labels):
    """Eq. 4 for G: the target style's output of D should call the translation real."""
    return (_pick(fake_scores, target_labels) - 1).pow(2).mean()


def feature_matching(fake_features, target_labels, real_features, real_labels, num_styles):
    """Eq. 5: || D_f(m~^t) - mean of D_f over real clips of style t ||_1.

    The mean runs over the real clips of each style in the batch (the style inputs always
    supply at least one per target style). Real features are constants for G.
    """
    real_features = real_features.detach()
    sums = torch.zeros(
        num_styles, real_features.shape[1], dtype=real_features.dtype, device=real_features.device
    ).index_add_(0, real_labels, real_features)
    counts = torch.bincount(real_labels, minlength=num_styles).clamp_min(1)
    means = sums / counts[:, None].to(sums.dtype)
    return (fake_features - means[target_labels]).abs().mean()


def joint_embedding(code_3d: torch.Tensor, codes_2d: torch.Tensor) -> torch.Tensor:
    """Eq. 6: || E_S^3D(n) - E_S^2D(P(n; p)) ||^2, averaged over the K projections.

    code_3d (N, C); codes_2d (K, N, C).
    """
    return (codes_2d - code_3d.unsqueeze(0)).pow(2).sum(-1).mean()


def triplet(anchor, positive, negative, margin=5.0):
    """Eq. 7: [ ||a - p|| - ||a - n|| + delta ]_+ with a, p of one style, n of another."""
    d_pos = (anchor - positive).norm(dim=-1)
    d_neg = (anchor - negative).norm(dim=-1)
    return torch.relu(d_pos - d_neg + margin).mean()


def weak_perspective(positions: torch.Tensor, yaw: torch.Tensor, scale: torch.Tensor):
    """P(n; p): (N, T, J, 3) -> (N, T, J, 2): yaw about +Y, drop depth, scale.

    Pitch and roll are 0; the local Z axis is the clip's forward direction, which the
    facing-aligned style positions already are (model/runtime/representation.py).
    """
    c = torch.cos(yaw)[:, None, None]
    s = torch.sin(yaw)[:, None, None]
    x = c * positions[..., 0] + s * positions[..., 2]
    return torch.stack([x, positions[..., 1]], dim=-1) * scale[:, None, None, None]


def _gaussian_lowpass(x: torch.Tensor, sigma: float) -> torch.Tensor:
    """x (N, C, T) low-passed along T by a Gaussian of `sigma` frames (edges reflected)."""
    radius = max(1, math.ceil(3 * sigma))
    t = torch.arange(-radius, radius + 1, dtype=x.dtype, device=x.device)
    kernel = torch.exp(-0.5 * (t / sigma) ** 2)
    kernel = (kernel / kernel.sum()).expand(x.shape[1], 1, -1)
    padded = torch.nn.functional.pad(x, (radius, radius), mode="reflect")
    return torch.nn.functional.conv1d(padded, kernel, groups=x.shape[1])


def temporal_smoothness(difference: torch.Tensor, sigma: float = 1.0) -> torch.Tensor:
    """Not in the paper: || d - G_sigma * d ||_1 over time, the part of trajectories (N, C, T)
    above a walk's own frequencies (sigma 1 frame at 30 fps passes 8% at 2 Hz, 42% at 5 Hz,
    89% at 10 Hz). Given output minus content, it is the shake the output adds: a style
    changes posture and stride (low frequencies), the generator's jitter is all high ones
    (model/README.md, "Motion quality")."""
    return (difference - _gaussian_lowpass(difference, sigma)).abs().mean()


def contact_weights(foot_heights: torch.Tensor, band: float = 5.0) -> torch.Tensor:
    """Where a foot joint of the content is planted: 1 at that joint's lowest height in the
    window, falling to 0 `band` above it (the data's units: cm). foot_heights (N, T, F),
    root-relative: the root's own bob (a few cm in a walk) blurs the band's edge."""
    lowest = foot_heights.amin(dim=1, keepdim=True)
    return (1 - (foot_heights - lowest) / band).clamp(0, 1)


def planted_foot_height(out_heights, content_heights, band: float = 5.0) -> torch.Tensor:
    """Not in the paper: the output's foot joints at the content's height (root-relative,
    L1 in the data's units, cm) wherever the content's feet are planted. Inference keeps the
    content's root height, so a planted foot that sits lower than the content's goes below
    the floor and the foot cleanup must lift it (the knees then take up the difference)."""
    w = contact_weights(content_heights.detach(), band)
    return (w * (out_heights - content_heights).abs()).sum() / w.sum().clamp_min(1.0)
