"""Training loop: sampling, the generator and discriminator updates, checkpoints, CSV log.

A run lives in one folder (Config.run_dir, e.g. runs/default/):
    config.json      the Config used
    model.json       what inference needs to interpret inputs (see CONTRACT.md)
    stats.npz        normalisation statistics and the FK skeleton
    checkpoint.pt    latest state (networks, their moving average when Config.ema_decay > 0,
                     optimisers, RNGs, iteration); resumable
    checkpoint_<N>.pt  numbered copies every Config.keep_every iterations
    log.csv          every loss, averaged over each Config.log_every iterations
    losses.png       the loss curves
"""

from __future__ import annotations

import copy
import csv
import json
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from model.training import losses as L
from model.training import posture
from model.training.config import Config
from model.training.data import Prepared, save_stats
from model.training.fk import ForwardKinematics
from model.training.networks import Discriminator, Generator

log = logging.getLogger(__name__)

LOSS_NAMES = ("total", "con", "adv", "reg", "joint", "trip", "smooth", "foot", "dis", "r1")
FOOT_JOINTS = ("Foot_L", "Toes_L", "Foot_R", "Toes_R")


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def use_bf16(precision: str, device: torch.device) -> bool:
    """Whether the networks run under bfloat16 autocast (Config.precision)."""
    if precision not in ("auto", "bf16", "fp32"):
        raise ValueError(f"precision must be auto, bf16 or fp32, got {precision!r}")
    if precision == "fp32":
        return False
    if device.type == "cuda":
        return precision == "bf16" or torch.cuda.is_bf16_supported()
    supported = torch.backends.mkldnn.is_available() and torch.cpu._is_avx512_bf16_supported()
    if precision == "bf16" and not supported:
        raise ValueError("precision bf16: this CPU has no bfloat16 support; use fp32")
    return supported


def _adam_options(device: torch.device) -> dict:
    # The fused kernel makes Adam's step several times cheaper on CPU (it was ~15% of an
    # iteration); same update rule.
    return {"fused": True} if device.type in ("cpu", "cuda") else {}


def dims_of(prepared: Prepared) -> dict:
    j = len(prepared.meta["joints"])
    return {
        "content_channels": 4 * j,
        "pos3d_channels": 3 * j,
        "pos2d_channels": 2 * len(prepared.stats["joints2d"]),
        "num_styles": len(prepared.styles),
    }


def build_networks(cfg: Config, dims: dict) -> tuple[Generator, Discriminator]:
    gen = Generator(dims["content_channels"], dims["pos3d_channels"], dims["pos2d_channels"], cfg)
    dis = Discriminator(dims["pos3d_channels"], dims["num_styles"], cfg)
    return gen, dis


def model_description(cfg: Config, prepared: Prepared) -> dict:
    """model.json: everything inference needs besides the weights and stats.npz."""
    joints = prepared.meta["joints"]
    return {
        "format": "stylize-model/1",
        "paper": "Aberman et al. 2020, Unpaired Motion Style Transfer from Video to Animation",
        "config": cfg.to_dict(),
        "dims": dims_of(prepared),
        "fps": cfg.fps,
        "window": cfg.window,
        "step": cfg.step,
        "rotation_joints": joints,
        "position_joints": joints,
        "style2d_joints": [joints[i] for i in prepared.stats["joints2d"]],
        "parents": [int(p) for p in prepared.parents],
        "styles": prepared.styles,
        "style_merge": prepared.meta["style_merge"],
        "contents": prepared.meta["contents"],
        "stats": "stats.npz",
        "representation": "model/runtime/representation.py; see model/CONTRACT.md",
        "data_license": "CC BY-NC 4.0 (Bandai Namco Research Motion datasets)",
    }


def generator_weights_from(model_dir: Path, dims: dict) -> dict:
    """The generator state_dict of an exported model folder, checked against `dims`."""
    from model.training.onnx_import import load_generator_from_onnx

    gen, description = load_generator_from_onnx(model_dir)
    keys = ("content_channels", "pos3d_channels", "pos2d_channels")
    theirs, ours = ({k: d[k] for k in keys} for d in (description["dims"], dims))
    if theirs != ours:
        raise ValueError(f"{model_dir}: its networks read {theirs}, this data {ours}")
    return gen.state_dict()


def ema_decay_at(decay: float, updates: int) -> float:
    """The moving average's decay after `updates` generator steps: ramped up as (1 + n) /
    (10 + n) until it reaches `decay`, so the random start weighs nothing after a few
    hundred steps."""
    return min(decay, (1 + updates) / (10 + updates))


@torch.no_grad()
def update_moving_average(average: torch.nn.Module, live: torch.nn.Module, decay: float) -> None:
    """average <- decay * average + (1 - decay) * live, parameter by parameter; buffers
    (none in these networks today) are copied as they are."""
    torch._foreach_lerp_(
        [p for p in average.parameters()], [p for p in live.parameters()], 1.0 - decay
    )
    for a, b in zip(average.buffers(), live.buffers(), strict=True):
        a.copy_(b)


def _mirror_images(prepared: Prepared, chunk: int = 50000) -> tuple[np.ndarray, np.ndarray]:
    """The content features and 3D positions of every frame, mirrored (mirror.py)."""
    from model.training import mirror

    names, ref = list(prepared.meta["joints"]), prepared.stats["content_reference"]
    reflections = mirror.local_reflections(prepared.parents, prepared.offsets, names, ref)
    features = np.concatenate(
        [
            mirror.features(
                prepared.features[i : i + chunk], prepared.parents, reflections, names, ref
            )
            for i in range(0, len(prepared.features), chunk)
        ]
    )
    return features, mirror.positions(prepared.positions, names)


def _take_style2d_widths(cfg: Config, model_dir: Path) -> None:
    """A run that starts from an exported model builds that model's E_S^2D: its widths
    (`style2d_channels`, from `stylize train-2d --channels`) unless the config names them."""
    source = Config.from_dict(json.loads((model_dir / "model.json").read_text())["config"])
    theirs = tuple(source.style2d_channels or source.style_channels)
    if not cfg.style2d_channels:
        cfg.style2d_channels = () if theirs == tuple(cfg.style_channels) else theirs
    elif tuple(cfg.style2d_channels) != theirs:
        raise ValueError(
            f"{model_dir}: its E_S^2D has widths {list(theirs)}, the config's "
            f"style2d_channels {list(cfg.style2d_channels)}"
        )


class Trainer:
    def __init__(self, cfg: Config, prepared: Prepared, device: torch.device | None = None):
        self.cfg = cfg
        self.device = device or pick_device(cfg.device)
        self.prepared = prepared
        self.dims = dims_of(prepared)
        dev = self.device
        torch.manual_seed(cfg.seed)

        st = prepared.stats
        self.features = torch.as_tensor(prepared.features, device=dev)
        self.positions = torch.as_tensor(prepared.positions, device=dev)
        if cfg.mirror_share > 0:
            f_mirror, p_mirror = _mirror_images(prepared)
            self.features_mirrored = torch.as_tensor(f_mirror, device=dev)
            self.positions_mirrored = torch.as_tensor(p_mirror, device=dev)
        self.c_mean = torch.as_tensor(st["content_mean"], device=dev)
        self.c_std = torch.as_tensor(st["content_std"], device=dev)
        self.p_mean = torch.as_tensor(st["pos3d_mean"], device=dev)
        self.p_std = torch.as_tensor(st["pos3d_std"], device=dev)
        self.q_mean = torch.as_tensor(st["pos2d_mean"], device=dev)
        self.q_std = torch.as_tensor(st["pos2d_std"], device=dev)
        self.joints2d = torch.as_tensor(st["joints2d"], device=dev)
        fk = ForwardKinematics(prepared.parents, prepared.offsets).to(dev)
        self.fk: Callable[..., torch.Tensor] = (
            torch.compile(fk, dynamic=False) if cfg.compile_fk else fk
        )
        names = list(prepared.meta["joints"])
        self.parents = [int(q) for q in prepared.parents]
        self.trunk = [names.index(n) for n in posture.TRUNK] if self.pitches_posture else []
        self.c_reference = torch.as_tensor(st["content_reference"], device=dev)
        if cfg.alpha_foot > 0 and not set(FOOT_JOINTS) <= set(names):
            raise ValueError(f"alpha_foot needs the joints {FOOT_JOINTS} in the data's rig")
        self.feet = [names.index(n) for n in FOOT_JOINTS] if cfg.alpha_foot > 0 else []

        # Training windows grouped by style: every style is sampled equally often, however
        # few clips it has (dataset-1 styles have ~100 windows, dataset-2 styles ~5000).
        train = ~prepared.window_is_test
        self.starts = prepared.windows[:, 1]
        wstyles = prepared.window_styles()
        self.by_style = [
            np.flatnonzero(train & (wstyles == s)) for s in range(len(prepared.styles))
        ]
        self.styles_present = np.array([s for s, w in enumerate(self.by_style) if len(w)])
        self.take_of_window = prepared.windows[:, 0]
        self.take_end = prepared.clip_starts[1:][self.take_of_window]  # per window
        self.takes_in_style = [len(np.unique(self.take_of_window[w])) for w in self.by_style]

        if cfg.init_from:
            _take_style2d_widths(cfg, Path(cfg.init_from))
        self.gen, self.dis = build_networks(cfg, self.dims)
        if cfg.init_from:
            self.gen.load_state_dict(generator_weights_from(Path(cfg.init_from), self.dims))
        if self.dis.reads_velocities:
            self.dis.velocity_scale.fill_(self._velocity_scale(np.flatnonzero(train)))
        self.gen.to(dev)
        self.dis.to(dev)
        self.gen_average: Generator | None = None
        if cfg.ema_decay > 0:
            self.gen_average = copy.deepcopy(self.gen).requires_grad_(False)
        self.average_updates = 0
        adam = _adam_options(self.device)
        self.opt_gen = torch.optim.Adam(
            self.gen.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, **adam
        )
        self.opt_dis = torch.optim.Adam(
            self.dis.parameters(), lr=cfg.lr_dis, weight_decay=cfg.weight_decay, **adam
        )
        self.bf16 = use_bf16(cfg.precision, self.device)
        self.rng = np.random.default_rng(cfg.seed)
        self.torch_rng = torch.Generator(device="cpu").manual_seed(cfg.seed)
        self.iteration = 0
        self.windows_seen = 0  # content windows trained on (iterations x their batch sizes)

    # --- representations ----------------------------------------------------------------
    def window(
        self, idx: np.ndarray, mirrored: np.ndarray | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Content features (B, T, 4J) and 3D positions (B, T, J, 3) of windows idx; where
        `mirrored` (B,) is true, of their mirror images."""
        frames = torch.as_tensor(
            self.starts[idx][:, None] + np.arange(self.cfg.window), device=self.device
        )
        f, p = self.features[frames], self.positions[frames]
        if mirrored is not None and mirrored.any():
            flip = torch.as_tensor(mirrored, device=self.device)
            f[flip] = self.features_mirrored[frames[flip]]
            p[flip] = self.positions_mirrored[frames[flip]]
        return f, p

    def stretched_positions(self, idx: np.ndarray, rates: np.ndarray) -> torch.Tensor:
        """3D positions (B, T, J, 3) of windows idx read at `rates` (B,) frames per frame from
        their first frame, linearly between frames, held at their take's last frame."""
        t = self.starts[idx][:, None] + np.arange(self.cfg.window) * rates[:, None]
        t = np.minimum(t, self.take_end[idx][:, None] - 1)
        lo = np.floor(t).astype(np.int64)
        hi = np.minimum(lo + 1, self.take_end[idx][:, None] - 1)
        w = torch.as_tensor(t - lo, dtype=self.positions.dtype, device=self.device)[..., None, None]
        p_lo, p_hi = self.positions[torch.as_tensor(np.stack([lo, hi]), device=self.device)]
        return (1 - w) * p_lo + w * p_hi

    def style_rates(self, b: int) -> np.ndarray | None:
        """Config.style_speed_range: a rate per window, log-uniform; None when off (no random
        numbers drawn, so runs without it repeat as before)."""
        lo, hi = self.cfg.style_speed_range
        if lo == hi == 1.0:
            return None
        return np.exp(self.rng.uniform(np.log(lo), np.log(hi), size=b))

    @property
    def pitches_posture(self) -> bool:
        return tuple(self.cfg.posture_pitch_range_deg) != (0.0, 0.0)

    def posture_angles(self, b: int) -> torch.Tensor | None:
        """Config.posture_pitch_range_deg: a trunk pitch per content window in radians (0
        for the windows outside posture_pitch_share); None when off (no random numbers
        drawn, so runs without it repeat as before)."""
        if not self.pitches_posture:
            return None
        lo, hi = self.cfg.posture_pitch_range_deg
        pitched = self.rng.random(b) < self.cfg.posture_pitch_share
        angles = np.where(pitched, self.rng.uniform(lo, hi, size=b), 0.0)
        return torch.as_tensor(np.radians(angles), dtype=torch.float32, device=self.device)

    def pitch_features(self, features: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
        """Content features (B, T, 4J) with the trunk pitched (posture.py), in the features'
        sign convention."""
        q = features.reshape(*features.shape[:2], -1, 4)
        turned = posture.pitch_rotations(q, self.parents, self.trunk, angles)
        return posture.align_hemisphere(turned, self.c_reference).reshape(features.shape)

    def _velocity_scale(self, windows: np.ndarray) -> float:
        """1 / the spread of frame-to-frame differences of normalised positions (of up to
        2,000 of these windows, evenly picked): D's velocity input at the positions' scale."""
        picked = windows[np.linspace(0, len(windows) - 1, min(len(windows), 2000)).astype(int)]
        _, p = self.window(picked)
        return float(1.0 / self.norm_pos3d(p).diff(dim=2).std())

    def norm_content(self, f):  # (B, T, 4J) -> (B, 4J, T)
        return ((f - self.c_mean) / self.c_std).transpose(1, 2)

    def rotations(self, y):  # network output (B, 4J, T) -> quaternions (B, T, J, 4)
        f = y.transpose(1, 2) * self.c_std + self.c_mean
        return f.reshape(f.shape[0], f.shape[1], -1, 4)

    def norm_pos3d(self, p):  # (B, T, J, 3) -> (B, 3J, T)
        return ((p.flatten(2) - self.p_mean) / self.p_std).transpose(1, 2)

    def norm_pos2d(self, p):  # (B, T, J2, 2) -> (B, 2J2, T)
        return ((p.flatten(2) - self.q_mean) / self.q_std).transpose(1, 2)

    def encode_style(self, positions: torch.Tensor):
        """z_s = mean of E_S^3D and E_S^2D over K random weak-perspective projections;
        E_S^3D's code alone when K = 0 (E_S^2D is then fitted afterwards, `train-2d`)."""
        cfg, n, k = self.cfg, positions.shape[0], self.cfg.num_projections
        z3 = self.gen.style_encoder_3d(self.norm_pos3d(positions))
        if k == 0:
            return z3, z3, None
        yaw_max = np.radians(cfg.yaw_range_deg)
        yaw = (torch.rand(k * n, generator=self.torch_rng) * 2 - 1) * yaw_max
        lo, hi = cfg.scale_range
        scale = lo + (hi - lo) * torch.rand(k * n, generator=self.torch_rng)
        p2 = positions[:, :, self.joints2d].repeat(k, 1, 1, 1)
        proj = L.weak_perspective(p2, yaw.to(self.device), scale.to(self.device))
        z2 = self.gen.style_encoder_2d(self.norm_pos2d(proj)).view(k, n, -1)
        return 0.5 * (z3 + z2.mean(0)), z3, z2

    # --- one iteration ------------------------------------------------------------------
    def autocast(self):
        """bfloat16 autocast for the networks when Config.precision says so (see use_bf16);
        everything computed outside it (FK, losses) stays float32."""
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    def sample(self, b: int):
        """Content m (style s); another clip n of style s (m itself for a share of the batch,
        Config.same_window_share: the plain reconstruction case of eq. 3; with
        Config.other_take, the others are of another take than m's); a style input x of style
        t != s."""
        rng = self.rng
        styles = self.styles_present
        s = rng.choice(styles, size=b)
        t = np.array([rng.choice(styles[styles != si]) for si in s])
        pick = lambda st: np.array([rng.choice(self.by_style[i]) for i in st])  # noqa: E731
        m, n = pick(s), pick(s)
        if self.cfg.other_take:
            n = np.array([self.other_take_window(*smn) for smn in zip(s, m, n, strict=True)])
        n = np.where(rng.random(b) < self.cfg.same_window_share, m, n)
        return m, n, pick(t), s, t

    def other_take_window(self, style: int, m: int, n: int) -> int:
        """n, or where it is of m's take, a window of that style drawn again until it is of
        another take (kept as it is in a style of one take)."""
        take = self.take_of_window
        while take[n] == take[m] and self.takes_in_style[style] > 1:
            n = self.rng.choice(self.by_style[style])
        return n

    def mirror_flags(self, m: np.ndarray, n: np.ndarray, b: int):
        """Which of the content, same-style and style windows are read mirrored
        (Config.mirror_share each); n is mirrored with m where it is m itself. None when off
        (no random numbers drawn, so runs without mirroring repeat as before)."""
        if self.cfg.mirror_share <= 0:
            return None, None, None
        flip_m, flip_n, flip_x = self.rng.random((3, b)) < self.cfg.mirror_share
        return flip_m, np.where(n == m, flip_m, flip_n), flip_x

    def step(self, rewarm: bool = False) -> dict:
        """One iteration of both updates. `rewarm`: at a learning rate of 0, so only Adam's
        moment estimates move (a lineage restored without them, lineage.py); the iteration,
        the windows seen and the moving average stay where they are."""
        cfg, dev = self.cfg, self.device
        b = cfg.batch_size
        # a function of the iteration: resume-safe
        scale = 0.0 if rewarm else cfg.lr_scale(self.iteration)
        for group in self.opt_gen.param_groups:
            group["lr"] = cfg.lr * scale
        for group in self.opt_dis.param_groups:
            group["lr"] = cfg.lr_dis * scale
        im, in_, ix, s, t = self.sample(b)
        flip_m, flip_n, flip_x = self.mirror_flags(im, in_, b)
        f_m, p_m = self.window(im, flip_m)
        _, p_n = self.window(in_, flip_n)
        _, p_x = self.window(ix, flip_x)
        style_n, style_x = p_n, p_x  # E_S's inputs; D reads p_x as it is
        rates = self.style_rates(2 * b)
        if rates is not None:
            style_n = self.stretched_positions(in_, rates[:b])
            style_x = self.stretched_positions(ix, rates[b:])
        angles = self.posture_angles(b)
        if angles is not None:  # the content and eq. 3's same-style input lean alike
            f_m = self.pitch_features(f_m, angles)
            p_m = posture.pitch_positions(p_m, self.parents, self.trunk, angles)
            style_n = posture.pitch_positions(style_n, self.parents, self.trunk, angles)
        s = torch.as_tensor(s, device=dev)
        t = torch.as_tensor(t, device=dev)

        m = self.norm_content(f_m)
        with self.autocast():
            z, z3, z2 = self.encode_style(torch.cat([p_m, style_n, style_x]))
            code = self.gen.content_encoder(m)
            # Decode twice: with the same-style code (eq. 3) and with the target style's.
            out = self.gen.decoder(code.repeat(2, 1, 1), torch.cat([z[b : 2 * b], z[2 * b :]]))
        z, z3, out = z.float(), z3.float(), out.float()
        z_m, z_n, z_x = z.split(b)
        out_fk = self.fk(self.rotations(out))  # (2B, T, J, 3), root at the origin
        out_pos = self.norm_pos3d(out_fk)
        target_pos = self.norm_pos3d(p_m)
        fake = out_pos[b:]

        # Discriminator update (eq. 4): real style inputs x of their style t, translations to
        # t; one forward over both halves (D has no batch statistics, so this is exact).
        zero = torch.zeros((), device=dev)  # a loss computed only when it is weighted
        real = self.norm_pos3d(p_x)
        if cfg.r1_weight > 0:
            real.requires_grad_(True)
        with self.autocast():
            scores, feats = self.dis(torch.cat([real, fake.detach()]))
        real_scores, fake_scores = scores.float().split(b)
        real_feat = feats[:b].float()
        loss_dis = L.discriminator_adversarial(real_scores, t, fake_scores, t)
        loss_r1 = zero
        if cfg.r1_weight > 0:
            loss_r1 = L.r1_penalty(real_scores, t, real)
        self.opt_dis.zero_grad(set_to_none=True)
        (loss_dis + cfg.r1_weight * loss_r1).backward()
        self.opt_dis.step()

        # Generator update (eq. 8).
        self.dis.requires_grad_(False)
        with self.autocast():
            fake_scores, fake_feat = self.dis(fake)
        fake_scores, fake_feat = fake_scores.float(), fake_feat.float()
        self.dis.requires_grad_(True)
        loss_con = L.content_consistency(out[:b], m, out_pos[:b], target_pos, cfg.position_weight)
        loss_adv = L.generator_adversarial(fake_scores, t)
        loss_reg = L.feature_matching(fake_feat, t, real_feat, t, self.dims["num_styles"])
        loss_joint = zero if z2 is None else L.joint_embedding(z3, z2.float())
        loss_trip = L.triplet(z_m, z_n, z_x, cfg.triplet_margin)
        loss_smooth = loss_foot = zero
        if cfg.alpha_smooth > 0:
            diff = out_pos - target_pos.repeat(2, 1, 1)
            loss_smooth = L.temporal_smoothness(diff, cfg.smooth_sigma)
        if cfg.alpha_foot > 0:
            feet_up = (slice(None), slice(None), self.feet, 1)  # root-relative heights
            loss_foot = L.planted_foot_height(out_fk[feet_up], p_m[feet_up].repeat(2, 1, 1))
        total = (
            loss_con
            + cfg.alpha_adv * loss_adv
            + cfg.alpha_reg * loss_reg
            + cfg.alpha_joint * loss_joint
            + cfg.alpha_trip * loss_trip
            + cfg.alpha_smooth * loss_smooth
            + cfg.alpha_foot * loss_foot
        )
        if self.iteration >= cfg.dis_warmup_iterations:
            self.opt_gen.zero_grad(set_to_none=True)
            total.backward()
            self.opt_gen.step()
            if self.gen_average is not None and not rewarm:
                decay = ema_decay_at(cfg.ema_decay, self.average_updates)
                update_moving_average(self.gen_average, self.gen, decay)
                self.average_updates += 1
        if not rewarm:
            self.iteration += 1
            self.windows_seen += b
        values = (
            *(total, loss_con, loss_adv, loss_reg, loss_joint, loss_trip),
            *(loss_smooth, loss_foot, loss_dis, loss_r1),
        )
        return {k: float(v.detach()) for k, v in zip(LOSS_NAMES, values, strict=True)}

    # --- checkpoints --------------------------------------------------------------------
    def state(self) -> dict:
        return {
            "iteration": self.iteration,
            "windows_seen": self.windows_seen,
            "config": self.cfg.to_dict(),
            "dims": self.dims,
            "styles": self.prepared.styles,
            "generator": self.gen.state_dict(),
            **(
                {}
                if self.gen_average is None
                else {
                    "generator_average": self.gen_average.state_dict(),
                    "average_updates": self.average_updates,
                }
            ),
            "discriminator": self.dis.state_dict(),
            "opt_gen": self.opt_gen.state_dict(),
            "opt_dis": self.opt_dis.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": self.torch_rng.get_state(),
            "torch_global_rng": torch.get_rng_state(),
        }

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(".tmp")
        torch.save(self.state(), tmp)
        os.replace(tmp, path)  # atomic: a kill never leaves a half-written checkpoint

    def load(self, path: Path) -> None:
        st = torch.load(path, map_location=self.device, weights_only=False)
        self.gen.load_state_dict(st["generator"])
        if self.gen_average is not None:
            # a run that turns the average on at a resume starts it from the live weights
            self.gen_average.load_state_dict(st.get("generator_average", st["generator"]))
            self.average_updates = int(st.get("average_updates", 0))
        self.dis.load_state_dict(st["discriminator"])
        self.opt_gen.load_state_dict(st["opt_gen"])
        self.opt_dis.load_state_dict(st["opt_dis"])
        self.rng.bit_generator.state = st["rng"]
        self.torch_rng.set_state(st["torch_rng"])
        torch.set_rng_state(st["torch_global_rng"])
        self.iteration = st["iteration"]
        self.windows_seen = int(st.get("windows_seen", self.iteration * self.cfg.batch_size))


def load_generator(
    checkpoint: str | Path, device: str = "cpu", live: bool = False
) -> tuple[Generator, dict]:
    """The trained generator (E_C, E_S^3D, E_S^2D, F) of a checkpoint, in eval mode: the
    moving average of its weights where the run kept one (Config.ema_decay), unless `live`
    (the weights as the last step left them)."""
    st = torch.load(checkpoint, map_location=device, weights_only=False)
    cfg = Config.from_dict(st["config"])
    gen, _ = build_networks(cfg, st["dims"])
    average = st.get("generator_average")
    gen.load_state_dict(st["generator"] if live or average is None else average)
    gen.eval()
    return gen, st


# --- the loop ---------------------------------------------------------------------------


def _read_log(path: Path, up_to: int) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as fh:
        return [r for r in csv.DictReader(fh) if int(r["iteration"]) <= up_to]


def plot_losses(log_path: Path, out_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _read_log(log_path, 1 << 62)
    if not rows:
        return
    it = np.array([int(r["iteration"]) for r in rows])
    fig, axes = plt.subplots(4, 3, figsize=(14, 13))
    for ax in axes.flat[len(LOSS_NAMES) :]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, LOSS_NAMES, strict=False):
        # logs of runs older than a loss have no value for it
        y = np.array([float(r.get(name) or "nan") for r in rows])
        ax.plot(it, y, lw=0.6, alpha=0.4)
        if len(y) >= 20:  # a running mean to read the trend
            k = max(5, len(y) // 50)
            ax.plot(it[k - 1 :], np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.5)
        ax.set_title(name)
        ax.set_xlabel("iteration")
    fig.tight_layout()
    fig.savefig(out_path, dpi=90)
    plt.close(fig)


class TrainingDiverged(RuntimeError):
    """A run's losses blew up (Config.divergence_factor); its last checkpoint is kept."""


def _stop_if_diverged(total: float, recent: list, factor: float, it: int, ckpt: Path) -> None:
    """Raise before a diverged step is saved (Config.divergence_factor)."""
    if factor <= 0:
        return
    median = float(np.median(recent)) if len(recent) >= 10 else None
    if not np.isfinite(total):
        why = f"generator loss {total}"
    elif median is not None and total > factor * median:
        why = (
            f"generator loss {total:.4g}, {total / median:.0f} times the median of the "
            f"last {len(recent)} logs"
        )
    else:
        return
    kept = f"{ckpt} is kept" if ckpt.exists() else "no checkpoint was saved"
    raise TrainingDiverged(
        f"training diverged at iteration {it}: {why} (Config.divergence_factor {factor:g}); {kept}"
    )


def train(
    cfg: Config,
    prepared: Prepared,
    resume: bool = False,
    progress: bool = True,
    run_dir: Path | None = None,
) -> Trainer:
    from tqdm import tqdm

    torch.set_num_threads(cfg.num_threads)
    run = Path(run_dir or cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(cfg, prepared)
    ckpt = run / "checkpoint.pt"
    if resume and ckpt.exists():
        trainer.load(ckpt)
        log.info("resumed from %s at iteration %d", ckpt, trainer.iteration)
    elif resume:
        log.info("no checkpoint in %s: starting afresh", run)
    cfg.save(run / "config.json")
    (run / "model.json").write_text(json.dumps(model_description(cfg, prepared), indent=1) + "\n")
    save_stats(prepared, run / "stats.npz")

    log_path = run / "log.csv"
    rows = _read_log(log_path, trainer.iteration)  # drop rows after the checkpoint
    fields = ["iteration", "elapsed_s", "it_per_s", *LOSS_NAMES]
    with open(log_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    elapsed0 = float(rows[-1]["elapsed_s"]) if rows else 0.0

    bar = tqdm(
        total=cfg.iterations,
        initial=trainer.iteration,
        disable=not progress,
        mininterval=10,
        dynamic_ncols=True,
    )
    sums = dict.fromkeys(LOSS_NAMES, 0.0)
    count, t_start, t_log = 0, time.time(), time.time()
    recent = [float(r["total"]) for r in rows[-50:]]  # logged generator losses
    while trainer.iteration < cfg.iterations:
        values = trainer.step()
        for k, v in values.items():
            sums[k] += v
        count += 1
        bar.update(1)
        it = trainer.iteration
        if it % cfg.log_every == 0 or it == cfg.iterations:
            now = time.time()
            row = {k: round(sums[k] / count, 6) for k in LOSS_NAMES}
            row.update(
                iteration=it,
                elapsed_s=round(elapsed0 + now - t_start, 2),
                it_per_s=round(count / max(now - t_log, 1e-9), 3),
            )
            with open(log_path, "a", newline="") as fh:
                csv.DictWriter(fh, fieldnames=fields).writerow(row)
            bar.set_postfix({k: f"{row[k]:.3f}" for k in LOSS_NAMES[1:]})
            sums = dict.fromkeys(LOSS_NAMES, 0.0)
            count, t_log = 0, now
            _stop_if_diverged(row["total"], recent, cfg.divergence_factor, it, ckpt)
            recent = [*recent[-49:], row["total"]]
        limit_s = 60 * cfg.time_limit_minutes
        out_of_time = limit_s > 0 and time.time() - t_start > limit_s
        if it % cfg.checkpoint_every == 0 or it == cfg.iterations or out_of_time:
            trainer.save(ckpt)
            if it % cfg.keep_every == 0:
                trainer.save(run / f"checkpoint_{it}.pt")
            plot_losses(log_path, run / "losses.png")
        if out_of_time:
            log.info("time limit reached: stopped at iteration %d (checkpoint saved)", it)
            break
    bar.close()
    return trainer
