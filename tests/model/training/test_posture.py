"""Trunk pitch offsets (model/training/posture.py): rotations and positions turned alike, the
legs left alone, the lean changed by the angle, and a training step that uses them."""

import numpy as np
import pytest
import torch

from model.training import posture
from model.training.config import Config
from model.training.fk import ForwardKinematics
from motion.metrics import lean_deg

pytestmark = [pytest.mark.torch]


def _windows(prepared, n=4):
    starts = prepared.windows[:: max(1, len(prepared.windows) // n)][:n, 1]
    frames = starts[:, None] + np.arange(32)
    f = torch.as_tensor(prepared.features[frames])
    return f.reshape(n, 32, -1, 4)


def test_turned_rotations_give_the_turned_positions(prepared_data):
    p = prepared_data
    parents = [int(q) for q in p.parents]
    names = list(p.meta["joints"])
    trunk = [names.index(n) for n in posture.TRUNK]
    fk = ForwardKinematics(p.parents, p.offsets)
    q = _windows(p)
    angles = torch.tensor([0.0, 0.3, -0.2, 0.6])
    by_rotations = fk(posture.pitch_rotations(q, parents, trunk, angles))
    by_positions = posture.pitch_positions(fk(q), parents, trunk, angles)
    torch.testing.assert_close(by_rotations, by_positions, atol=1e-3, rtol=0)  # cm
    legs = [names.index(n) for n in names if "Leg" in n or "Foot" in n or "Toes" in n]
    torch.testing.assert_close(by_positions[:, :, legs], fk(q)[:, :, legs])
    torch.testing.assert_close(by_positions[0], fk(q)[0])  # angle 0: unchanged
    # bone lengths are kept
    child = [j for j, par in enumerate(parents) if par >= 0]
    bones = lambda x: (x[:, :, child] - x[:, :, [parents[j] for j in child]]).norm(dim=-1)  # noqa: E731
    torch.testing.assert_close(bones(by_positions), bones(fk(q)), atol=1e-3, rtol=0)
    # the chest-to-neck bone turns forward by the whole angle; the neck over the hips
    # (motion/metrics.py's lean) by about half of it, the spine's first bone staying put
    neck, chest, hips = names.index("Neck"), names.index("Chest"), names.index("Hips")
    pitch = lambda x, top, base: lean_deg(x[1].numpy(), top, base)  # noqa: E731
    turned = pitch(by_positions, neck, chest) - pitch(fk(q), neck, chest)
    assert turned == pytest.approx(np.degrees(0.3), abs=1.0)
    leaned = pitch(by_positions, neck, hips) - pitch(fk(q), neck, hips)
    assert 0.4 * np.degrees(0.3) < leaned < 0.6 * np.degrees(0.3)
    # the sign convention of the content features holds after the turn
    ref = torch.as_tensor(p.stats["content_reference"])
    aligned = posture.align_hemisphere(posture.pitch_rotations(q, parents, trunk, angles), ref)
    assert bool(((aligned * ref).sum(-1) >= 0).all())


def test_a_training_step_with_trunk_pitch_offsets(prepared_data, tmp_path):
    from model.training.train import Trainer

    torch.set_num_threads(1)
    cfg = Config(batch_size=6, num_threads=1, device="cpu", run_dir=str(tmp_path),
                 posture_pitch_range_deg=(-15.0, 35.0), posture_pitch_share=1.0)  # fmt: skip
    trainer = Trainer(cfg, prepared_data)
    angles = trainer.posture_angles(1000).numpy()
    assert np.degrees(angles).min() >= -15 - 1e-4 and np.degrees(angles).max() <= 35 + 1e-4
    values = [trainer.step() for _ in range(3)]
    assert all(np.isfinite(v) for row in values for v in row.values())
    with pytest.raises(ValueError, match="posture_pitch_range_deg"):
        Config(posture_pitch_range_deg=(20.0, 10.0))
    # off by default, drawing nothing
    plain = Trainer(Config(batch_size=6, device="cpu", run_dir=str(tmp_path)), prepared_data)
    state = plain.rng.bit_generator.state
    assert plain.posture_angles(6) is None and plain.rng.bit_generator.state == state
