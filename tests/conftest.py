"""Fixtures shared by the whole suite, built once per session, and the markers.

Markers (registered in pyproject.toml):
    torch    needs the `train` extra (PyTorch)
    video    runs the keypoint model on a video
    browser  drives headless Chromium
    slow     takes more than a few seconds on its own (servers, training, fuzzing)
`pytest -m "not torch and not browser and not slow"` is the quick run; ./scripts/test.sh runs
everything.
Both run one test process per core (`-n auto`): session fixtures are built once per process.

The tests read only data in the repository (data/, see data/README.md): the samples and a
subset of the Bandai Namco clips laid out like the full data (BANDAI, BANDAI_1), so a fresh
clone needs nothing beside it and every machine reads the same clips. The full training data
($STYLIZE_SHARED_DIR) is never read here. A test whose input or dependency is missing fails;
nothing here skips.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from motion.paths import bandai_subset_dir, samples_dir

SAMPLES = samples_dir()
BANDAI = bandai_subset_dir()  # the Bandai Namco folder the tests read (prepare(shared=BANDAI))
BANDAI_1 = BANDAI / "dataset-1.tar.xz"
SAMPLE_VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"
SAMPLE_OPENPOSE = SAMPLES / "openpose" / "27"
XIA_NEUTRAL = SAMPLES / "bvh" / "xia_neutral_16_000.bvh"
XIA_ANGRY = SAMPLES / "bvh" / "xia_angry_13_000.bvh"


def data_path(path: Path) -> Path:
    """`path` under the repository's data/, or a failed test that says so."""
    if not path.exists():
        pytest.fail(f"test input {path} not found: it belongs to the repository (data/)")
    return path


@pytest.fixture(scope="session")
def stylizer():
    """The bundled model, loaded once."""
    from model.runtime.inference import Stylizer

    return Stylizer.load(threads=1)


@pytest.fixture(scope="session")
def sample_tracks():
    """pose2d's tracks of the sample video, tracked once."""
    from pose2d import track_video

    return track_video(data_path(SAMPLE_VIDEO))


@pytest.fixture(scope="session")
def openpose_tracks():
    """The sample clip's OpenPose BODY_25 keypoints, at the video's 23.976 fps."""
    from pose2d import read_openpose

    return read_openpose(data_path(SAMPLE_OPENPOSE), fps=24000 / 1001)


TRAINING_TESTS = Path(__file__).resolve().parent / "model" / "training"


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    """With -m "not torch" the training tests are not even imported, so the quick run also
    works where the train extra (torch) is not installed."""
    markexpr = config.option.markexpr or ""
    if "not torch" in markexpr and TRAINING_TESTS in (collection_path, *collection_path.parents):
        return True
    return None


@pytest.fixture(scope="session")
def held_out_walk():
    """dataset-1_walk_happy_001 (7.1 s, held out from training, model/training/split.json):
    a content long enough for a style timeline."""
    import json

    from model.training.data import clip_bytes
    from motion import bvh
    from motion.paths import REPO_ROOT

    stem = "dataset-1_walk_happy_001"
    test = json.loads((REPO_ROOT / "model" / "training" / "split.json").read_text())["test"]
    assert stem in test, "the clip must be held out from training"
    return bvh.loads(clip_bytes(stem, data_path(BANDAI_1)))


@pytest.fixture(scope="session")
def prepared_data(tmp_path_factory):
    """A small training-data cache (`stylize data prepare` of the first 30 clips of each
    Bandai archive, read from the repository's subset), built once: what the training-side
    tests read (a fresh clone has no cache/bandai.npz)."""
    from model.training.config import Config
    from model.training.data import load, prepare

    out = tmp_path_factory.mktemp("cache") / "small.npz"
    prepare(Config(), shared=BANDAI, out=out, limit=30, progress=False)
    return load(out)
