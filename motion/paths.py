"""Where the read-only shared inputs live: one setting, STYLIZE_SHARED_DIR, default ../shared."""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def shared_dir() -> Path:
    """The shared data folder (samples, Bandai Namco archives, the paper)."""
    return Path(os.environ.get("STYLIZE_SHARED_DIR", REPO_ROOT.parent / "shared")).resolve()


def samples_dir() -> Path:
    return shared_dir() / "data" / "samples"


def bandai_dir() -> Path:
    return shared_dir() / "data" / "bandai-namco"
