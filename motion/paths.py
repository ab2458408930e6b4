"""Where the project's data lives.

In the repository (data/, see data/README.md): the small real samples (Xia clips, the sample
video and its OpenPose keypoints, the paper authors' output) and a small subset of the
Bandai Namco clips, enough for the tests and demos.

Outside it, found through one setting, STYLIZE_SHARED_DIR (default ../shared next to the
checkout): the full Bandai Namco training data, $STYLIZE_SHARED_DIR/data/bandai-namco/,
which only data preparation, training and evaluation read.
"""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = REPO_ROOT / "data"


def shared_dir() -> Path:
    """The folder that holds the full training data (STYLIZE_SHARED_DIR, default ../shared)."""
    return Path(os.environ.get("STYLIZE_SHARED_DIR", REPO_ROOT.parent / "shared")).resolve()


def samples_dir() -> Path:
    """The small real samples in the repository (data/samples/)."""
    return DATA_DIR / "samples"


def bandai_dir() -> Path:
    """The full Bandai Namco training data: $STYLIZE_SHARED_DIR/data/bandai-namco/."""
    return shared_dir() / "data" / "bandai-namco"


def bandai_subset_dir() -> Path:
    """A few Bandai Namco clips in the repository (data/bandai-namco-subset/), laid out like
    the full data (the same archive names and label lists): what the tests read."""
    return DATA_DIR / "bandai-namco-subset"
