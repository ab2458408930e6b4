"""Real motion clips for the motion tests: the Xia samples and Bandai clips read from the
repository's subset of the Bandai archive (data/)."""

from __future__ import annotations

import tarfile
from functools import lru_cache

import pytest

from motion import bvh
from motion.paths import bandai_subset_dir, samples_dir

XIA = ("xia_angry_13_000.bvh", "xia_neutral_16_000.bvh", "xia_old_13_000.bvh")
BANDAI = ("walk_normal_001", "run_normal_001", "bye_normal_001", "walk_old_001")


def xia(name: str):
    path = samples_dir() / "bvh" / name
    if not path.exists():
        pytest.fail(f"sample {path} not found: it belongs to the repository (data/)")
    return bvh.load(path)


@lru_cache(maxsize=1)
def _bandai_texts() -> dict[str, bytes]:
    archive = bandai_subset_dir() / "dataset-1.tar.xz"
    if not archive.exists():
        return {}
    wanted = {f"dataset-1_{c}.bvh": c for c in BANDAI}
    found = {}
    with tarfile.open(archive, "r:xz") as tar:
        for member in tar:
            name = member.name.rsplit("/", 1)[-1]
            if name in wanted:
                found[wanted[name]] = tar.extractfile(member).read()
                if len(found) == len(wanted):
                    break
    return found


def bandai(clip: str):
    texts = _bandai_texts()
    if clip not in texts:
        pytest.fail(f"Bandai clip {clip} not found under {bandai_subset_dir()}")
    return bvh.loads(texts[clip])
