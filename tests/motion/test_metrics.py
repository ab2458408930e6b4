"""motion.metrics agrees with tools/motion_metrics.py (the figures issues quote): an
independent implementation (the PyPI `bvh` parser, its own forward kinematics), kept unchanged
in the repository as data/tools/motion_metrics.py."""

import importlib.util

import numpy as np
import pytest

from motion import bvh
from motion import metrics as M
from motion.paths import DATA_DIR, samples_dir, shared_dir

XIA = sorted((samples_dir() / "bvh").glob("xia_*.bvh"))
SCRIPT = DATA_DIR / "tools" / "motion_metrics.py"


def test_the_repository_copy_is_the_shared_script():
    """Where the shared folder is present, the copy the tests use is its script unchanged."""
    assert SCRIPT.exists()
    shared = shared_dir() / "tools" / "motion_metrics.py"
    if shared.exists():
        assert SCRIPT.read_bytes() == shared.read_bytes(), "copy data/tools/ from the shared one"


def _shared_script():
    spec = importlib.util.spec_from_file_location("shared_motion_metrics", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", XIA, ids=lambda p: p.name)
def test_figures_agree_with_the_shared_script(path):
    theirs = _shared_script().figures(str(path))
    ours = M.figures(bvh.load(path)).as_dict()
    assert ours["frames_30fps"] == theirs["frames_30fps"]
    for key in ("hf", "accel", "lean_deg"):
        assert ours[key] == pytest.approx(theirs[key], rel=1e-6, abs=1e-9), key


def test_mpjpe_agrees_with_the_shared_script():
    a, b = XIA[0], XIA[1]
    theirs = _shared_script().mpjpe(str(a), str(b))
    assert M.mpjpe(bvh.load(a), bvh.load(b)) == pytest.approx(theirs, rel=1e-6)
    assert M.mpjpe(bvh.load(a), bvh.load(a)) == 0.0


def test_native_rate_sees_kinks_that_30_fps_hides():
    """30 fps keys upsampled to 120 fps with straight segments (slerp) against the spline of
    motion.resample: alike at 30 fps, the kinks show at 120 fps."""
    from motion import rotations as R
    from motion.resample import resample
    from motion.skeleton import Motion

    keys = resample(bvh.load(XIA[0]), 30)
    source = np.arange((keys.num_frames - 1) * 4 + 1) / 4
    lo = np.minimum(np.floor(source).astype(int), keys.num_frames - 2)
    w = (source - lo)[:, None]
    straight = Motion(
        keys.skeleton,
        R.slerp(keys.rotations[lo], keys.rotations[lo + 1], w[..., None]),
        keys.root_translation[lo] + w * (keys.root_translation[lo + 1] - keys.root_translation[lo]),
        1 / 120,
    )
    smooth = resample(keys, 120)
    assert M.figures(straight).hf == pytest.approx(M.figures(smooth).hf, abs=0.01)
    fast_straight, fast_smooth = M.figures(straight, rate=120), M.figures(smooth, rate=120)
    assert fast_straight.hf > 1.2 * fast_smooth.hf
    assert fast_straight.accel > 1.2 * fast_smooth.accel
