"""Left-right mirror images of the training representations (model/training/mirror.py)."""

import numpy as np
import pytest

from model.training import mirror
from motion.kinematics import forward_kinematics_arrays


@pytest.fixture(scope="module")
def frames(prepared_data):
    p = prepared_data
    rows = np.random.default_rng(0).choice(len(p.features), 500, replace=False)
    names = list(p.meta["joints"])
    ref = p.stats["content_reference"]
    reflections = mirror.local_reflections(p.parents, p.offsets, names, ref)
    return p, rows, names, ref, reflections


def _fk(p, features):
    q = features.reshape(len(features), -1, 4).astype(np.float64)
    translations = np.broadcast_to(p.offsets, q.shape[:-1] + (3,)).copy()
    translations[:, 0] = 0.0  # root-relative, as the stored positions
    return forward_kinematics_arrays(p.parents, q, translations)[0]


def test_mirrored_rotations_move_the_body_to_its_mirror_image(frames):
    p, rows, names, ref, reflections = frames
    f = mirror.features(p.features[rows], p.parents, reflections, names, ref)
    want = mirror.positions(p.positions[rows], names)
    # within the rig's own asymmetry (a 0.04 cm offset of LowerLeg_R against LowerLeg_L)
    assert np.abs(_fk(p, f) - want).max() < 0.1
    # the left hand moved to the right side: a real change, not the motion itself
    hand_l, hand_r = names.index("Hand_L"), names.index("Hand_R")
    assert np.allclose(want[:, hand_r, 0], -p.positions[rows][:, hand_l, 0])
    assert np.abs(want - p.positions[rows]).max() > 10.0


def test_mirroring_twice_gives_the_motion_back(frames):
    p, rows, names, ref, reflections = frames
    once = mirror.features(p.features[rows], p.parents, reflections, names, ref)
    twice = mirror.features(once, p.parents, reflections, names, ref)
    assert np.abs(twice - p.features[rows]).max() < 1e-5
    pos = p.positions[rows]
    assert np.array_equal(mirror.positions(mirror.positions(pos, names), names), pos)


def test_mirrored_rotations_stay_in_the_data_hemispheres(frames):
    """Signs chosen as data prep chooses them, so the normalised channels see no new modes;
    and each joint's mirrored average rotation is near its partner's (a wrong twist axis
    would put it about 180 degrees away)."""
    p, rows, names, ref, reflections = frames
    f = mirror.features(p.features[rows], p.parents, reflections, names, ref)
    q = f.reshape(len(rows), -1, 4)
    assert (np.sum(q * ref.reshape(-1, 4), axis=-1) >= 0).all()
    original = p.features[rows].reshape(len(rows), -1, 4)
    for j, name in enumerate(names):
        a, b = q[:, j].mean(0), original[:, j].mean(0)
        angle = np.degrees(
            2 * np.arccos(min(1.0, abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b)))
        )
        assert angle < 30, name


def test_a_rig_without_sides_or_symmetry_is_refused(frames):
    p, _, names, ref, _ = frames
    with pytest.raises(ValueError, match="_L / _R"):
        mirror.partners(["Hips", "Spine", "Head"])
    lopsided = p.offsets.copy()
    lopsided[names.index("LowerArm_L")] *= 1.5
    with pytest.raises(ValueError, match="UpperArm_L"):
        mirror.local_reflections(p.parents, lopsided, names, ref)


@pytest.mark.torch
@pytest.mark.slow
def test_mirror_share_sets_how_often_training_reads_mirror_images(prepared_data, tmp_path):
    from model.training.config import Config
    from model.training.train import Trainer

    tr = Trainer(Config(batch_size=64, mirror_share=0.5, run_dir=str(tmp_path)), prepared_data)
    m, n, x, s, t = tr.sample(64)
    flip_m, flip_n, flip_x = tr.mirror_flags(m, n, 64)
    assert 0.2 < flip_m.mean() < 0.8 and 0.2 < flip_x.mean() < 0.8
    assert np.array_equal(flip_n[n == m], flip_m[n == m])  # eq. 3's own window alike
    f, pos = tr.window(m, flip_m)
    f0, pos0 = tr.window(m)
    names = list(prepared_data.meta["joints"])
    assert np.allclose(pos[flip_m].numpy(), mirror.positions(pos0[flip_m].numpy(), names))
    assert np.array_equal(pos[~flip_m].numpy(), pos0[~flip_m].numpy())
    assert np.array_equal(f[~flip_m].numpy(), f0[~flip_m].numpy())
    tr.step()  # a step runs with mirrored windows in its batch
    off = Trainer(Config(batch_size=8, run_dir=str(tmp_path / "off")), prepared_data)
    assert off.mirror_flags(m[:8], n[:8], 8) == (None, None, None)
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="mirror_share"):
            Config(mirror_share=bad)
