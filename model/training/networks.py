"""The networks of section 3 (figure 3): E_C, E_S^3D, E_S^2D, the MLP, decoder F and D.

All are 1D temporal convolutions over (N, C, T) tensors with reflection padding and
LeakyReLU(0.2), so every one of them accepts any clip length (even T; see CONTRACT.md).
Sizes come from model.training.config.Config (the authors' published settings by default).
"""

from __future__ import annotations

import torch
from torch import nn


def conv(c_in: int, c_out: int, kernel: int, stride: int = 1, bias: bool = True) -> nn.Sequential:
    """Reflection-padded conv: length T -> T (stride 1) or T/2 (stride 2, even T)."""
    total = kernel - stride
    return nn.Sequential(
        nn.ReflectionPad1d((total // 2, total - total // 2)),
        nn.Conv1d(c_in, c_out, kernel, stride=stride, bias=bias),
    )


class InstanceNorm(nn.Module):
    """Per-sample, per-channel normalisation over time (no learned affine)."""

    def __init__(self, eps: float = 1e-5):
        super().__init__()
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Statistics in float32 even under bfloat16 autocast: a variance in bf16 has only
        # ~3 significant digits. The next conv casts back.
        x = x.float()
        mean = x.mean(dim=2, keepdim=True)
        var = (x - mean).pow(2).mean(dim=2, keepdim=True)
        return (x - mean) / torch.sqrt(var + self.eps)


class AdaIN(nn.Module):
    """Instance norm whose per-channel scale and shift come from the style code (via MLP).

    The decoder sets `params` (N, 2c) before each forward: first c = shift (mean),
    next c = scale (std). Temporally invariant, so it only alters non-temporal statistics.
    """

    def __init__(self, channels: int):
        super().__init__()
        self.channels = channels
        self.norm = InstanceNorm()
        self.params: torch.Tensor | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.params is None:
            raise RuntimeError("AdaIN.params unset: the decoder sets them before each forward")
        shift = self.params[:, : self.channels].unsqueeze(2)
        scale = self.params[:, self.channels :].unsqueeze(2)
        return self.norm(x) * scale + shift


class ResBlock(nn.Module):
    """x + (conv, norm, lrelu, conv, norm)(x), with IN or AdaIN as the norm."""

    def __init__(self, channels: int, kernel: int, norm: str, slope: float):
        super().__init__()
        make = (lambda: AdaIN(channels)) if norm == "adain" else InstanceNorm
        self.body = nn.Sequential(
            conv(channels, channels, kernel),
            make(),
            nn.LeakyReLU(slope),
            conv(channels, channels, kernel),
            make(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class ContentEncoder(nn.Module):
    """E_C: rotations (N, 4J, T) -> temporal content code (N, 144, T/2), stripped by IN."""

    def __init__(self, in_channels: int, cfg):
        super().__init__()
        c, k, s = cfg.content_channels, cfg.content_kernel, cfg.leaky_slope
        layers = [conv(in_channels, c, k, stride=2), InstanceNorm(), nn.LeakyReLU(s)]
        layers += [ResBlock(c, k, "in", s) for _ in range(cfg.content_resblocks)]
        self.model = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x)


class StyleEncoder(nn.Module):
    """E_S^3D / E_S^2D: joint positions (N, dJ, T) -> style code (N, 144), any length."""

    def __init__(self, in_channels: int, cfg, channels: tuple[int, ...] = ()):
        super().__init__()
        layers, c_in = [], in_channels
        for c in channels or cfg.style_channels:
            layers += [conv(c_in, c, cfg.style_kernel, stride=2), nn.LeakyReLU(cfg.leaky_slope)]
            c_in = c
        self.model = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x).amax(dim=2)  # global max pool over time


class MLP(nn.Module):
    """Style code -> all AdaIN parameters of the decoder (144 -> 192 -> 256 -> sum 2c)."""

    def __init__(self, out_dim: int, cfg):
        super().__init__()
        dims = list(cfg.mlp_dims)
        layers = []
        for a, b in zip(dims[:-1], dims[1:], strict=True):
            layers += [nn.Linear(a, b), nn.LeakyReLU(cfg.leaky_slope)]
        layers.append(nn.Linear(dims[-1], out_dim))
        self.model = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.model(z)


class Decoder(nn.Module):
    """F: (content code (N, 144, T/2), style code (N, 144)) -> rotations (N, 4J, T).

    AdaIN residual block(s) at 144 channels, then x2 upsampling and a conv to the rig's
    rotation channels. Includes the MLP that maps the style code to AdaIN parameters.
    Upsampling is linear by default: nearest (the authors' choice) repeats every frame of the
    half-rate code, and the conv after it does not fully hide those steps (stepwise,
    jittery curves at 30 fps; model/README.md).
    """

    def __init__(self, out_channels: int, cfg):
        super().__init__()
        c, k, s = cfg.content_channels, cfg.decoder_kernel, cfg.leaky_slope
        blocks = [ResBlock(c, k, "adain", s) for _ in range(cfg.decoder_resblocks)]
        self.resblocks = nn.Sequential(*blocks)
        self.up = nn.Sequential(
            nn.Upsample(scale_factor=2, mode=cfg.decoder_upsample), conv(c, out_channels, k)
        )
        self.adains = [m for m in self.resblocks.modules() if isinstance(m, AdaIN)]
        self.mlp = MLP(sum(2 * m.channels for m in self.adains), cfg)

    def forward(self, content: torch.Tensor, style: torch.Tensor) -> torch.Tensor:
        params = self.mlp(style)
        start = 0
        for m in self.adains:
            m.params = params[:, start : start + 2 * m.channels]
            start += 2 * m.channels
        return self.up(self.resblocks(content))


class ActFirstResBlock(nn.Module):
    """FUNIT's activation-first residual block: shortcut + conv(lrelu(conv(lrelu(x))))."""

    def __init__(self, c_in: int, c_out: int, kernel: int, slope: float):
        super().__init__()
        hidden = min(c_in, c_out)
        self.body = nn.Sequential(
            nn.LeakyReLU(slope),
            conv(c_in, hidden, kernel),
            nn.LeakyReLU(slope),
            conv(hidden, c_out, kernel),
        )
        self.shortcut = nn.Conv1d(c_in, c_out, 1, bias=False) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.shortcut(x) + self.body(x)


def velocity_view(x: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(N, C, T) positions -> the first frame, then each frame's difference from the one
    before times `scale` (same shape): what the authors' D reads."""
    return torch.cat([x[:, :, :1], x.diff(dim=2) * scale], dim=2)


class Discriminator(nn.Module):
    """D: 3D positions (N, 3J, T) -> one real/fake score per style (N, |S|).

    conv; per stage two act-first res blocks and an average pool (3, stride 2); two more
    res blocks; conv to |S| outputs, averaged over time. `features` is D_f, the last
    feature before the prediction layer, averaged over time (feature matching, eq. 5).
    With cfg.disc_input "velocities" it reads `velocity_view` of the positions, the
    differences scaled by the buffer `velocity_scale` (set from the data by the trainer);
    with "both", the positions and that view stacked as channels (its first conv reads
    twice the channels; the rest of D is the same).
    """

    velocity_scale: torch.Tensor

    def __init__(self, in_channels: int, num_styles: int, cfg):
        super().__init__()
        k, s = cfg.disc_kernel, cfg.leaky_slope
        self.reads_positions = cfg.disc_input in ("positions", "both")
        self.reads_velocities = cfg.disc_input in ("velocities", "both")
        if self.reads_velocities:
            self.register_buffer("velocity_scale", torch.ones(()))
        views = int(self.reads_positions) + int(self.reads_velocities)
        layers: list[nn.Module] = [conv(views * in_channels, in_channels, k)]
        chans = [in_channels] + list(cfg.disc_channels)
        for a, b in zip(chans[:-1], chans[1:], strict=True):
            layers += [
                ActFirstResBlock(a, a, k, s),
                ActFirstResBlock(a, b, k, s),
                nn.AvgPool1d(
                    cfg.disc_pool,
                    cfg.disc_pool_stride,
                    padding=cfg.disc_pool // 2,
                    count_include_pad=False,
                ),
            ]
        layers += [ActFirstResBlock(chans[-1], chans[-1], k, s) for _ in range(2)]
        self.body = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.LeakyReLU(s), nn.Conv1d(chans[-1], num_styles, 1))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(scores (N, |S|), features D_f (N, C))."""
        if self.reads_velocities:
            velocities = velocity_view(x, self.velocity_scale)
            x = torch.cat([x, velocities], dim=1) if self.reads_positions else velocities
        h = self.body(x)
        return self.head(h).mean(dim=2), h.mean(dim=2)


class Generator(nn.Module):
    """The motion translator G = F(E_C(m) | E_S(n)) with both style encoders."""

    def __init__(self, content_channels: int, pos3d_channels: int, pos2d_channels: int, cfg):
        super().__init__()
        self.content_encoder = ContentEncoder(content_channels, cfg)
        self.style_encoder_3d = StyleEncoder(pos3d_channels, cfg)
        self.style_encoder_2d = StyleEncoder(pos2d_channels, cfg, cfg.style2d_channels)
        self.decoder = Decoder(content_channels, cfg)

    def forward(self, content: torch.Tensor, style_code: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.content_encoder(content), style_code)
