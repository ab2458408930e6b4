"""Shapes and length independence of the networks; torch FK against motion's numpy FK."""

import numpy as np
import pytest
import torch

from model.training.config import Config  # noqa: E402
from model.training.fk import ForwardKinematics  # noqa: E402
from model.training.networks import (  # noqa: E402
    ContentEncoder,
    Decoder,
    Discriminator,
    Generator,
    StyleEncoder,
    velocity_view,
)
from motion import rotations as R  # noqa: E402
from motion.kinematics import forward_kinematics_arrays  # noqa: E402

pytestmark = pytest.mark.torch

CFG = Config()
C_IN, P3, P2, S = 84, 63, 34, 16


@pytest.fixture(autouse=True)
def _threads():
    torch.set_num_threads(1)
    torch.manual_seed(0)


@pytest.mark.parametrize("t", [16, 32, 60, 64, 100, 600])
def test_shapes_any_length(t):
    gen = Generator(C_IN, P3, P2, CFG).eval()
    x = torch.randn(2, C_IN, t)
    with torch.no_grad():
        code = gen.content_encoder(x)
        z3 = gen.style_encoder_3d(torch.randn(2, P3, t))
        z2 = gen.style_encoder_2d(torch.randn(2, P2, t))
        out = gen.decoder(code, z3)
    assert code.shape == (2, 144, t // 2)
    assert z3.shape == z2.shape == (2, 144)
    assert out.shape == (2, C_IN, t)
    assert torch.isfinite(out).all()


def test_style_code_is_fixed_size_and_content_code_temporal():
    enc = StyleEncoder(P3, CFG).eval()
    with torch.no_grad():
        codes = [enc(torch.randn(1, P3, t)) for t in (32, 48, 200)]
    assert all(c.shape == (1, 144) for c in codes)


def test_decoder_adain_params_count():
    dec = Decoder(C_IN, CFG)
    # one AdaIN residual block at 144 channels = two AdaIN layers of 2c parameters each
    assert dec.mlp.model[-1].out_features == 2 * 2 * 144
    linear = [m for m in dec.mlp.model if isinstance(m, torch.nn.Linear)]
    assert [m.in_features for m in linear] == [144, 192, 256]


def test_content_code_is_instance_normalised():
    """IN after the first conv removes a global gain and offset of the input."""
    enc = ContentEncoder(C_IN, CFG)
    x = torch.randn(3, C_IN, 32)
    first = enc.model[:2]  # strided conv, instance norm
    a, b = first(x), first(2.5 * x + 0.7)
    assert torch.allclose(a.mean(2), torch.zeros_like(a.mean(2)), atol=1e-5)
    assert torch.allclose(a, b, atol=1e-4)


@pytest.mark.parametrize("t", [32, 64, 90])
def test_discriminator_outputs_per_style(t):
    dis = Discriminator(P3, S, CFG)
    scores, feats = dis(torch.randn(4, P3, t))
    assert scores.shape == (4, S)
    assert feats.shape == (4, 144)


def test_velocity_view_keeps_the_first_frame_and_scales_the_differences():
    x = torch.tensor([[[1.0, 3.0, 6.0, 6.0]]])
    assert velocity_view(x, torch.tensor(2.0)).tolist() == [[[1.0, 4.0, 6.0, 0.0]]]


def test_a_velocity_discriminator_sees_a_shake_that_a_position_one_sees_less_of():
    """D on velocities reads the frame differences: a small 15 Hz shake barely moves the
    positions but changes every difference, so its input changes far more."""
    t = torch.arange(64) / 30
    walk = torch.sin(2 * torch.pi * t).expand(1, P3, 64)
    shake = walk + 0.05 * torch.sin(2 * torch.pi * 15 * t)
    scale = 1 / walk.diff(dim=2).std()
    position_change = (shake - walk).norm() / walk.norm()
    velocity_change = (velocity_view(shake, scale) - velocity_view(walk, scale)).norm() / (
        velocity_view(walk, scale).norm()
    )
    assert velocity_change > 5 * position_change
    dis = Discriminator(P3, S, Config(disc_input="velocities"))
    assert dis.velocity_scale.shape == ()  # a buffer the trainer sets; saved with D
    assert "velocity_scale" in dis.state_dict()
    assert "velocity_scale" not in Discriminator(P3, S, CFG).state_dict()


def test_a_discriminator_on_both_views_stacks_positions_and_velocities():
    """'both': the first conv reads the positions and their velocity view as channels, so a
    posture offset (no velocity) and a shake (small in positions) each reach D's input."""
    dis = Discriminator(P3, S, Config(disc_input="both"))
    first = dis.body[0][1]
    assert first.in_channels == 2 * P3 and first.out_channels == P3
    assert "velocity_scale" in dis.state_dict()
    x = torch.randn(2, P3, 32)
    seen = []
    dis.body.register_forward_hook(lambda _m, args, _out: seen.append(args[0]))
    dis.velocity_scale.fill_(3.0)
    scores, feats = dis(x)
    assert scores.shape == (2, S) and feats.shape == (2, 144)
    assert torch.equal(seen[0], torch.cat([x, velocity_view(x, torch.tensor(3.0))], dim=1))


def test_disc_input_is_checked():
    with pytest.raises(ValueError, match="disc_input"):
        Config(disc_input="rotations")


def test_torch_fk_matches_numpy_fk():
    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1, 2, 3, 2, 5, 6, 0, 8, 9])
    offsets = rng.normal(size=(len(parents), 3)) * 10
    q = R.normalize(rng.normal(size=(5, 7, len(parents), 4)))
    root = rng.normal(size=(5, 7, 3)) * 50
    local = np.broadcast_to(offsets, q.shape[:-1] + (3,)).copy()
    local[..., 0, :] = root
    expected, _ = forward_kinematics_arrays(parents, q, local)
    fk = ForwardKinematics(parents, offsets).double()
    got = fk(torch.as_tensor(q), torch.as_tensor(root)).numpy()
    assert np.abs(got - expected).max() < 1e-5
    # unnormalised network outputs are normalised inside the layer
    got2 = fk(torch.as_tensor(q * 3.0), torch.as_tensor(root)).numpy()
    assert np.abs(got2 - expected).max() < 1e-5


def test_torch_fk_matches_representation_positions():
    """The float32 FK used in training agrees with the numpy style positions it replaces."""
    from model.runtime import representation as rep

    rng = np.random.default_rng(1)
    parents = np.array([-1, 0, 1, 2, 1, 4, 0, 6])
    offsets = rng.normal(size=(len(parents), 3)) * 20
    feats = R.normalize(rng.normal(size=(40, len(parents), 4))).reshape(40, -1)
    expected = rep.positions_3d(feats, parents, offsets)
    q = torch.as_tensor(feats.reshape(40, -1, 4), dtype=torch.float32)
    got = ForwardKinematics(parents, offsets)(q)
    assert np.abs(got.numpy() - expected).max() < 1e-3  # float32 at centimetre scale


def test_fk_is_differentiable():
    parents = np.array([-1, 0, 1])
    fk = ForwardKinematics(parents, np.ones((3, 3)))
    q = torch.randn(2, 3, 4, requires_grad=True)
    fk(q).sum().backward()
    assert q.grad is not None and torch.isfinite(q.grad).all()
