"""The losses added for issue 10 (not in the paper), the discriminator warm-up and its R1
penalty."""

import math

import numpy as np
import pytest
import torch

from model.training import losses as L

pytestmark = pytest.mark.torch


def _trajectory(freq_hz: float, fps: int = 30, frames: int = 64) -> torch.Tensor:
    t = torch.arange(frames, dtype=torch.float32) / fps
    return torch.sin(2 * math.pi * freq_hz * t).view(1, 1, -1)


def test_smoothness_penalises_jitter_not_the_walk():
    walk = _trajectory(1.0)  # a stride
    jitter = 0.05 * _trajectory(10.0)
    # a stride of amplitude 1 costs less than 3% of its size, a 10 Hz shake most of its own
    assert L.temporal_smoothness(walk) < 0.03 * walk.abs().mean()
    assert L.temporal_smoothness(jitter) > 0.8 * jitter.abs().mean()
    # a constant trajectory, edges included, costs nothing
    assert float(L.temporal_smoothness(torch.ones(2, 3, 32))) < 1e-6


def test_planted_foot_height_only_counts_planted_frames():
    # one foot: planted at 0 cm for the first half, swinging 20 cm up in the second
    content = torch.cat([torch.zeros(8), torch.full((8,), 20.0)]).view(1, 16, 1)
    weights = L.contact_weights(content)
    assert torch.equal(weights[0, :8, 0], torch.ones(8)) and weights[0, 8:].sum() == 0
    # an output that lifts the swing higher is not penalised; one planted lower is
    higher_swing = content + torch.cat([torch.zeros(8), torch.full((8,), 10.0)]).view(1, 16, 1)
    assert float(L.planted_foot_height(higher_swing, content)) == 0.0
    sunk = content - 10.0
    assert abs(float(L.planted_foot_height(sunk, content)) - 10.0) < 1e-5
    # each joint against its own lowest height: an ankle planted 7.5 cm above its toes counts
    ankle_and_toes = torch.cat([content + 7.5, content], dim=2)
    weights = L.contact_weights(ankle_and_toes)
    assert torch.equal(weights[0, :8], torch.ones(8, 2))


def test_r1_penalty_is_the_squared_input_gradient_of_the_real_style_score():
    # a linear D: style s scores x . w_s, so the gradient of a real clip of style s is w_s
    w = torch.tensor([[1.0, 2.0, 0.0], [0.0, 0.0, 3.0]])  # 2 styles, inputs of 3 values
    x = torch.randn(4, 3, requires_grad=True)
    labels = torch.tensor([0, 1, 1, 0])
    penalty = L.r1_penalty(x @ w.T, labels, x)
    assert float(penalty) == pytest.approx((5.0 + 9.0 + 9.0 + 5.0) / 4)
    # a D whose scores do not depend on its input costs nothing
    assert float(L.r1_penalty(x[:, :2] * 0, labels, x)) == 0.0


def test_bad_smoothing_widths_are_refused():
    from model.training.config import Config

    for sigma in (0.0, -1.0, 11.0):
        with pytest.raises(ValueError, match="smooth_sigma"):
            Config(alpha_smooth=1.0, smooth_sigma=sigma)
    Config(alpha_smooth=0.0, smooth_sigma=0.0)  # unused: not checked


def _tiny_data(tmp_path):
    """12 clips of the real data (the repository's subset), prepared; one torch thread."""
    from model.training.config import Config
    from model.training.data import load, prepare
    from motion.paths import bandai_subset_dir

    out = tmp_path / "tiny.npz"
    prepare(Config(), shared=bandai_subset_dir(), out=out, limit=12, progress=False)
    torch.set_num_threads(1)
    return load(out)


@pytest.mark.slow
def test_dis_warmup_leaves_the_generator_untouched(tmp_path):
    from model.training.config import Config
    from model.training.train import Trainer

    prepared = _tiny_data(tmp_path)
    cfg = Config(
        batch_size=4, iterations=4, dis_warmup_iterations=2, alpha_smooth=1.0, alpha_foot=1.0
    )
    cfg.run_dir = str(tmp_path / "run")
    tr = Trainer(cfg, prepared)
    before = [p.detach().clone() for p in tr.gen.parameters()]
    dis_before = [p.detach().clone() for p in tr.dis.parameters()]
    values = [tr.step() for _ in range(2)]
    assert all(torch.equal(a, b) for a, b in zip(before, tr.gen.parameters(), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(dis_before, tr.dis.parameters(), strict=True))
    tr.step()
    assert not all(torch.equal(a, b) for a, b in zip(before, tr.gen.parameters(), strict=True))
    assert all(np.isfinite(v["smooth"]) and np.isfinite(v["foot"]) for v in values)


@pytest.mark.slow
def test_the_r1_penalty_changes_the_discriminator_update(tmp_path):
    from model.training.config import Config
    from model.training.train import Trainer

    prepared = _tiny_data(tmp_path)

    def one_step(r1_weight: float):
        tr = Trainer(Config(batch_size=4, r1_weight=r1_weight, run_dir=str(tmp_path)), prepared)
        return tr.step(), [p.detach().clone() for p in tr.dis.parameters()]

    plain, plain_dis = one_step(0.0)
    penalised, penalised_dis = one_step(10.0)
    assert plain["r1"] == 0.0 and penalised["r1"] > 0  # logged only when it weighs
    assert penalised["dis"] == pytest.approx(plain["dis"])  # the same batch, the same D
    assert not all(torch.equal(a, b) for a, b in zip(plain_dis, penalised_dis, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("disc_input", ["velocities", "both"])
def test_a_velocity_discriminator_trains_and_resumes_with_its_scale(tmp_path, disc_input):
    from model.training.config import Config
    from model.training.train import Trainer

    prepared = _tiny_data(tmp_path)
    cfg = Config(batch_size=4, disc_input=disc_input, run_dir=str(tmp_path))
    tr = Trainer(cfg, prepared)
    scale = float(tr.dis.velocity_scale)
    # frame differences of normalised positions are a small part of their spread
    assert scale > 2
    values = tr.step()
    assert all(np.isfinite(v) for v in values.values())
    resumed = Trainer(cfg, prepared)
    resumed.dis.velocity_scale.fill_(1.0)
    tr.save(tmp_path / "checkpoint.pt")
    resumed.load(tmp_path / "checkpoint.pt")
    assert float(resumed.dis.velocity_scale) == scale


@pytest.mark.slow
def test_without_projections_only_e_s_3d_codes_the_style(tmp_path):
    """num_projections 0: E_S^3D's code drives F alone, no joint loss, E_S^2D is untouched
    (it is fitted afterwards by train-2d)."""
    from model.training.config import Config
    from model.training.train import Trainer

    tr = Trainer(
        Config(batch_size=4, num_projections=0, run_dir=str(tmp_path)), _tiny_data(tmp_path)
    )
    before = [p.detach().clone() for p in tr.gen.style_encoder_2d.parameters()]
    values = tr.step()
    assert values["joint"] == 0.0
    assert all(np.isfinite(v) for v in values.values())
    after = list(tr.gen.style_encoder_2d.parameters())
    assert all(torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert any(p.grad is not None for p in tr.gen.style_encoder_3d.parameters())
    with pytest.raises(ValueError, match="num_projections"):
        Config(num_projections=-1)


@pytest.mark.slow
def test_same_window_share_sets_how_often_eq3_reads_the_content_itself(tmp_path):
    """Config.same_window_share: the share of the batch whose same-style input n is the
    content window m itself (the rest another window of its style)."""
    from model.training.config import Config
    from model.training.train import Trainer

    data = _tiny_data(tmp_path)
    for share in (0.0, 1.0):
        tr = Trainer(Config(batch_size=64, same_window_share=share, run_dir=str(tmp_path)), data)
        m, n, x, s, t = tr.sample(64)
        same = np.mean(m == n)
        assert same == 1.0 if share == 1.0 else same < 0.5  # by chance only at 0
        assert (s != t).all()
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="same_window_share"):
            Config(same_window_share=bad)


@pytest.mark.slow
def test_other_take_draws_the_same_style_window_from_another_take(prepared_data, tmp_path):
    """Config.other_take: eq. 3's other window of the content's style (n != m) is never of
    the content's take where the style has another; without it, it sometimes is."""
    from model.training.config import Config
    from model.training.train import Trainer

    def same_take_share(tr):
        m, n, x, s, t = tr.sample(256)
        take = tr.take_of_window
        several = np.array([tr.takes_in_style[si] > 1 for si in s])
        other = (n != m) & several
        assert other.sum() > 50 and (s == tr.prepared.window_styles()[n]).all()
        return np.mean(take[n[other]] == take[m[other]])

    cfg = dict(batch_size=256, same_window_share=0.25, run_dir=str(tmp_path))
    assert same_take_share(Trainer(Config(**cfg), prepared_data)) > 0.05
    assert same_take_share(Trainer(Config(**cfg, other_take=True), prepared_data)) == 0.0


@pytest.mark.slow
def test_style_speed_range_reads_the_style_inputs_at_other_tempos(prepared_data, tmp_path):
    """Config.style_speed_range: E_S's windows read at a drawn rate, between frames linearly,
    held at the take's last frame; off, no numbers are drawn."""
    from model.training.config import Config
    from model.training.train import Trainer

    tr = Trainer(Config(style_speed_range=(0.8, 1.25), run_dir=str(tmp_path)), prepared_data)
    idx = np.arange(len(prepared_data.windows))[:: max(1, len(prepared_data.windows) // 40)]
    _, plain = tr.window(idx)
    same = tr.stretched_positions(idx, np.ones(len(idx)))
    assert torch.equal(same, plain)
    twice = tr.stretched_positions(idx, np.full(len(idx), 2.0))
    start, end = tr.starts[idx], tr.take_end[idx]
    for i in range(len(idx)):
        frames = np.minimum(start[i] + 2 * np.arange(tr.cfg.window), end[i] - 1)
        assert torch.equal(twice[i], tr.positions[torch.as_tensor(frames)])
    half = tr.stretched_positions(idx[:1], np.array([0.5]))
    f0 = int(start[0])
    mid = 0.5 * (tr.positions[f0] + tr.positions[f0 + 1])
    assert torch.allclose(half[0, 1], mid) and torch.equal(half[0, 2], tr.positions[f0 + 1])
    rates = tr.style_rates(4000)
    assert 0.8 <= rates.min() < 0.82 and 1.23 < rates.max() <= 1.25
    assert abs(np.log(rates).mean()) < 0.02  # as often faster as slower
    values = tr.step()
    assert all(np.isfinite(v) for v in values.values())
    assert Trainer(Config(run_dir=str(tmp_path / "off")), prepared_data).style_rates(8) is None
    for bad in ((1.1, 1.2), (0.3, 1.0), (1.0, 2.5)):
        with pytest.raises(ValueError, match="style_speed_range"):
            Config(style_speed_range=bad)
    with pytest.raises(ValueError, match="mirror_share"):
        Config(style_speed_range=(0.8, 1.25), mirror_share=0.5)
