"""One configuration object for data, networks, losses and training.

The network sizes are the ones the paper's authors published with their code; the training
length and batch size are chosen to fit about 75 minutes on a 2-core CPU (see model/README.md).
A run's config is saved as JSON next to its checkpoints, and `stylize train --config FILE`
reads such a JSON file (any subset of the fields; the rest keep these defaults).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any


@dataclass
class Config:
    # Data (section 4 of the paper: T = 32 windows, step 8, 30 fps).
    window: int = 32
    step: int = 8
    fps: int = 30
    test_fraction: float = 0.1  # of the takes of every (style, content) pair
    split_seed: int = 1234

    # Content encoder E_C: conv (kernel 8, stride 2) to 144 channels with IN, one IN res block.
    content_channels: int = 144
    content_kernel: int = 8
    content_resblocks: int = 1
    # Style encoders E_S^3D / E_S^2D: two strided convs, 96 then 144 channels, global max pool.
    style_channels: tuple[int, ...] = (96, 144)
    style_kernel: int = 8
    # E_S^2D's widths where they differ from E_S^3D's (`stylize train-2d --channels`); the
    # last is the code size and must equal style_channels[-1]. () = style_channels.
    style2d_channels: tuple[int, ...] = ()
    # MLP from the style code to the AdaIN parameters.
    mlp_dims: tuple[int, ...] = (144, 192, 256)
    # Decoder F: AdaIN res block(s), then x2 upsampling + conv (kernel 8) to rotations.
    decoder_resblocks: int = 1
    decoder_kernel: int = 8
    # x2 upsampling in F: "linear" (default) or "nearest" (the authors' code; makes steps).
    decoder_upsample: str = "linear"
    # Discriminator D (FUNIT-style): conv, 2 x (2 act-first res blocks + avg pool 3/2),
    # 2 more res blocks, conv to |S| outputs.
    disc_channels: tuple[int, ...] = (96, 144)
    disc_kernel: int = 6
    disc_pool: int = 3
    disc_pool_stride: int = 2
    leaky_slope: float = 0.2
    # What D reads: "positions" (the paper's figure: the FK positions of a clip) or
    # "velocities" (the authors' code: the first frame, then frame-to-frame differences,
    # scaled to the positions' spread), where jitter stands out; "both": the two stacked
    # as channels (the posture from the positions, the jitter from the velocities).
    disc_input: str = "positions"

    # Losses (equations 3-8).
    alpha_adv: float = 1.0
    alpha_reg: float = 0.5
    alpha_joint: float = 0.3
    alpha_trip: float = 0.3
    triplet_margin: float = 5.0
    position_weight: float = 1.0  # content loss on FK positions next to rotations (section 3.2)
    # Share of the batch whose eq. 3 style input is the content window itself (the rest: another
    # window of its style, the paper's case, where the take's own posture cannot be known and
    # the best answer is the style's typical one; model/README.md, "Where the posture goes").
    same_window_share: float = 0.25
    # Draw that other window from another take than the content's (in styles with more than
    # one): dataset-1 styles have about 9 training takes, so a plain draw is the content's own
    # take 12-15 % of the time, where a code of the take (not of the style) reconstructs it.
    other_take: bool = False
    # 2D projections of every style window for E_S^2D and the joint embedding (eq. 6); 0
    # trains E_S^3D alone, the 2D encoder being fitted to it afterwards (`stylize train-2d`,
    # as the bundled E_S^2D is): the 3D codes then keep what a camera does not see.
    num_projections: int = 5
    # Share of the training windows (content, same-style and style inputs alike) read as
    # their left-right mirror images (model/training/mirror.py), their style label kept: the
    # same performance by someone of the other handedness. 0 = off (the paper); 0.5 cost
    # held-out style accuracy (model/README.md, "Where the held-out style accuracy goes").
    mirror_share: float = 0.0
    # Tempo range of the style encoder's inputs (not of D's real windows): each same-style and
    # style window is read at a rate drawn log-uniformly from it (1.25: 25 % faster), so a
    # code does not hang on the tempo of the few takes a dataset-1 style has. (1, 1) = off.
    style_speed_range: tuple[float, float] = (1.0, 1.0)
    # Trunk pitch offsets (model/training/posture.py; not in the paper): a share of the
    # content windows, with the other window of their style that eq. 3 codes, have their
    # trunk turned forward or back by one angle drawn uniformly from this range (degrees;
    # positive leans forward; the chest turns by it, the neck's lean over the hips by about
    # half), so a take's own code must decode to its own lean and F must produce postures
    # beyond the training styles'. (0, 0) = off.
    posture_pitch_range_deg: tuple[float, float] = (0.0, 0.0)
    posture_pitch_share: float = 0.5
    # Not in the paper (issue 10), 0 = off: the output's energy above the walk's frequencies
    # (losses.temporal_smoothness of output minus content, FK positions of both decodes),
    # and the output's planted feet at the content's height (losses.planted_foot_height, cm).
    alpha_smooth: float = 0.0
    smooth_sigma: float = 1.0  # frames at `fps`
    alpha_foot: float = 0.0
    yaw_range_deg: float = 90.0
    scale_range: tuple[float, float] = (0.8, 1.2)

    # Optimisation. The paper trains 300k iterations at lr 1e-4; on this 2-core CPU we get
    # about 12-18k in two hours, and at 1e-4 the generator was still no better than the mean
    # pose after 250 iterations (5x the rate learnt visibly faster, see model/README.md).
    # So: 5x the paper's rate, then a linear decay to lr_final_fraction.
    lr: float = 5e-4
    lr_dis: float = 5e-4
    # "linear": constant, then the decay over the last (1 - lr_decay_start) of `iterations`
    # (a run of declared length). "constant": constant until the decay is started explicitly
    # (lr_decay_from > 0), then lr_decay_iterations of linear decay and the floor after it:
    # a lineage (model/training/lineage.py) that goes on across machines never ends by itself.
    lr_schedule: str = "linear"
    lr_decay_start: float = 0.5  # "linear": fraction of `iterations` after which it decays
    lr_decay_from: int = 0  # "constant": the iteration the final decay starts at; 0 = not yet
    lr_decay_iterations: int = 40000  # "constant": the final decay's length
    lr_final_fraction: float = 0.1
    weight_decay: float = 1e-4
    batch_size: int = 32
    iterations: int = 32000
    seed: int = 0
    # One thread: on this shared 2-core machine two torch threads ran 2-6x slower per
    # iteration than one whenever another process was busy (OpenMP threads wait on each other).
    num_threads: int = 1
    device: str = "auto"  # auto: CUDA when present, else CPU
    # Network arithmetic: "bf16" runs the convolutions and linears under bfloat16 autocast
    # (2-3x faster on CPUs with AMX/AVX512-BF16 and on GPUs; weights, optimiser, FK and
    # losses stay float32), "fp32" everything in float32. "auto": bf16 where supported.
    precision: str = "auto"
    # torch.compile the forward kinematics (its hundreds of small per-joint ops fused): 12 % more
    # iterations/s at batch 32 on a 2-core AVX2 CPU after a compile of about 50 s. Off by
    # default: every new batch shape compiles again (tests, short runs); the networks
    # themselves ran slower compiled (model/README.md, "Training speed").
    compile_fk: bool = False
    time_limit_minutes: float = 0.0  # > 0: stop (with a checkpoint) after this much wall time
    # An exported model folder whose ONNX weights start E_C, E_S^3D, E_S^2D and F (the
    # discriminator and the optimisers start afresh): continues a model when its training
    # checkpoint is gone. Empty: random initialisation. A resumed checkpoint overrides it.
    init_from: str = ""
    # Iterations at the start that update D alone (G frozen): a discriminator started afresh
    # on a trained generator catches up before G is pushed by it (model/README.md).
    dis_warmup_iterations: int = 0
    # R1 penalty on D (not in the paper; in the authors' code, after FUNIT): this weight times
    # the mean squared gradient of D's real scores with respect to its real input, added to
    # D's loss. It keeps D smooth around the real clips, so it cannot separate them from the
    # translations outright (model/README.md, "A run twice as long"). 0: off.
    r1_weight: float = 0.0

    # A run stops (its last checkpoint kept) when a logged generator loss is not finite or
    # above this many times the median of its last 50 logged values: a GAN that has blown up
    # does not come back (model/README.md, "Where the held-out style accuracy goes"). 0: never.
    divergence_factor: float = 100.0

    # Not in the paper (FUNIT's test-time generator): a moving average of the generator's
    # weights, updated after every generator step with this decay (ramped up from 0 over the
    # first iterations, so early checkpoints are not held at their random start); checkpoints
    # keep both, and `stylize export` writes the average unless told `--live-weights`. It
    # follows the weights over ~1 / (1 - decay) iterations, averaging out the swings a GAN's
    # updates make between checkpoints. 0 = off.
    ema_decay: float = 0.0

    # Bookkeeping.
    checkpoint_every: int = 250
    keep_every: int = 2000  # also keep a numbered copy of these checkpoints
    log_every: int = 10
    cache_dir: str = "cache"
    run_dir: str = "runs/default"

    def __post_init__(self) -> None:
        if not 0.0 <= self.same_window_share <= 1.0:
            raise ValueError(f"same_window_share must be in [0, 1], got {self.same_window_share}")
        if not 0.0 <= self.mirror_share <= 1.0:
            raise ValueError(f"mirror_share must be in [0, 1], got {self.mirror_share}")
        lo, hi = self.style_speed_range
        if not 0.5 <= lo <= 1.0 <= hi <= 2.0:
            raise ValueError(
                f"style_speed_range must hold 1 within [0.5, 2], got {self.style_speed_range}"
            )
        if self.mirror_share > 0 and (lo, hi) != (1.0, 1.0):
            raise ValueError("style_speed_range reads unmirrored windows: use mirror_share 0")
        if self.lr_schedule not in ("linear", "constant"):
            raise ValueError(
                f"lr_schedule must be 'linear' or 'constant', got {self.lr_schedule!r}"
            )
        if self.lr_decay_from < 0 or self.lr_decay_iterations < 1:
            raise ValueError(
                "lr_decay_from must be 0 or more and lr_decay_iterations 1 or more, got "
                f"{self.lr_decay_from} and {self.lr_decay_iterations}"
            )
        lo, hi = self.posture_pitch_range_deg
        if not -60.0 <= lo <= hi <= 60.0 or not 0.0 <= self.posture_pitch_share <= 1.0:
            raise ValueError(
                "posture_pitch_range_deg must be LO <= HI within [-60, 60] and "
                f"posture_pitch_share in [0, 1], got {self.posture_pitch_range_deg} and "
                f"{self.posture_pitch_share}"
            )
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(f"ema_decay must be in [0, 1), got {self.ema_decay}")
        if self.num_projections < 0:
            raise ValueError(f"num_projections must be 0 or more, got {self.num_projections}")
        if self.disc_input not in ("positions", "velocities", "both"):
            raise ValueError(
                f"disc_input must be 'positions', 'velocities' or 'both', got {self.disc_input!r}"
            )
        # the smoothness loss pads each window by 3 sigma on both sides (reflected)
        if self.alpha_smooth > 0 and not 0 < 3 * self.smooth_sigma < self.window - 1:
            raise ValueError(
                f"smooth_sigma must be above 0 and below {(self.window - 1) / 3:.1f} frames "
                f"(3 sigma within a {self.window}-frame window), got {self.smooth_sigma}"
            )
        from model.runtime.inference import MIN_FRAMES

        # each strided conv halves the clip; its reflection padding needs more frames than
        # it pads, down to the shortest clip inference accepts
        for name, widths in (("style_channels", self.style_channels),
                             ("style2d_channels", self.style2d_channels)):  # fmt: skip
            if widths and MIN_FRAMES // 2 ** (len(widths) - 1) <= (self.style_kernel - 1) // 2:
                raise ValueError(
                    f"{name}: {len(widths)} strided convs leave too few frames of a "
                    f"{MIN_FRAMES}-frame clip for kernel {self.style_kernel}"
                )
        if self.style2d_channels and self.style2d_channels[-1] != self.style_channels[-1]:
            raise ValueError(
                f"style2d_channels must end with the code size {self.style_channels[-1]} "
                f"(style_channels[-1]), got {list(self.style2d_channels)}"
            )

    def lr_scale(self, iteration: int) -> float:
        """Multiplier of lr / lr_dis at an iteration (1, then linear decay to the floor)."""
        start: float
        length: float
        if self.lr_schedule == "constant":
            start, length = self.lr_decay_from, self.lr_decay_iterations
            if start <= 0 or iteration <= start:
                return 1.0
        else:
            start = self.lr_decay_start * self.iterations
            length = self.iterations - start
            if iteration <= start or length <= 0:
                return 1.0
        done = min(1.0, (iteration - start) / length)
        return 1.0 - done * (1.0 - self.lr_final_fraction)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Config:
        known = {f.name: f for f in fields(cls)}
        unknown = set(data) - set(known)
        if unknown:
            raise ValueError(f"unknown config fields: {sorted(unknown)}")
        values: dict[str, Any] = {}
        for name, value in data.items():
            default = getattr(cls, name, None)
            values[name] = tuple(value) if isinstance(default, tuple) else value
        return cls(**values)

    @classmethod
    def load(cls, path: str | Path) -> Config:
        return cls.from_dict(json.loads(Path(path).read_text()))

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")
