"""Build the Bandai Namco subset the tests read (data/bandai-namco-subset/) from the full data.

    python scripts/make_bandai_subset.py [--full DIR] [--out DIR]

The full data is found as everywhere else ($STYLIZE_SHARED_DIR/data/bandai-namco); the subset
has the same layout (dataset-1.tar.xz, dataset-2.tar.xz, cfg-1/, cfg-2/, LICENSE, the
dataset readmes), so anything that takes the data folder takes it. Each archive holds the
chosen clips' BVH and JSON members unchanged, under their original names and in their original
order: a test that reads "the first N clips" or "the first clips that match" of an archive
gets the same clips from the subset as from the full archive.

The clips chosen (CLIPS_1, FIRST_CLIPS): what the tests read.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tarfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motion.paths import REPO_ROOT, bandai_dir  # noqa: E402

ARCHIVES = ("dataset-1.tar.xz", "dataset-2.tar.xz")

# The first clips of each archive: the training-side tests prepare a cache of the first
# 30 (tests/conftest.py prepared_data), 24 or 12 clips of each archive, and tests/motion/
# test_bvh.py parses the first 10.
FIRST_CLIPS = 30

# Clips of dataset-1 the tests name (beyond the first 30).
CLIPS_1 = (
    # tests/motion/motion_data.py
    "walk_normal_001",
    "run_normal_001",
    "bye_normal_001",
    "walk_old_001",
    # tests/conftest.py held_out_walk, tests/model/test_segments.py
    "walk_happy_001",
    # tests/model/test_inference_video.py
    "walk_angry_002",
    "walk_proud_002",
    "walk_childish_002",
    "walk_giant_001",
)

# tests/model/training/test_evaluate.py: the first 12 clips of dataset-1 of these contents
# and styles.
EVAL_CONTENTS = ("walk", "bow", "run")
EVAL_STYLES = ("normal", "angry", "proud")
EVAL_COUNT = 12


def _stem(member: tarfile.TarInfo) -> tuple[str, str]:
    name = member.name.rsplit("/", 1)[-1]
    stem, _, ext = name.rpartition(".")
    return stem, ext


def chosen(archive: Path, dataset: str) -> set[str]:
    """The stems of `archive` the subset keeps."""
    order = []
    with tarfile.open(archive, "r:xz") as tar:
        for member in tar:
            stem, ext = _stem(member)
            if member.isfile() and ext == "bvh":
                order.append(stem)
    keep = set(order[:FIRST_CLIPS])
    if dataset == "dataset-1":
        keep |= {f"dataset-1_{c}" for c in CLIPS_1}
        matching = [
            s for s in order if s.split("_")[1] in EVAL_CONTENTS and s.split("_")[2] in EVAL_STYLES
        ]
        keep |= set(matching[:EVAL_COUNT])
    missing = {s for s in keep if s not in order}
    if missing:
        raise SystemExit(f"{archive} lacks {sorted(missing)}")
    return keep


def copy_archive(source: Path, target: Path, keep: set[str]) -> list[str]:
    """Write the members of `source` whose stem is in `keep` (and its folders) to `target`."""
    written = []
    with tarfile.open(source, "r:xz") as src, tarfile.open(target, "w:xz", preset=9) as dst:
        for member in src:
            if member.isdir():
                dst.addfile(member)
                continue
            stem, ext = _stem(member)
            if member.isfile() and stem in keep:
                dst.addfile(member, src.extractfile(member))
                if ext == "bvh":
                    written.append(stem)
    return written


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--full", type=Path, default=bandai_dir(), help="the full data folder")
    parser.add_argument(
        "--out",
        type=Path,
        default=REPO_ROOT / "data" / "bandai-namco-subset",
        help="the subset's folder (its archives and label lists are replaced)",
    )
    args = parser.parse_args()
    if not (args.full / ARCHIVES[0]).exists():
        parser.error(f"no {ARCHIVES[0]} in {args.full}: set STYLIZE_SHARED_DIR or give --full")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in ("LICENSE", "README-dataset-1.md", "README-dataset-2.md"):
        shutil.copyfile(args.full / name, args.out / name)
    for n in (1, 2):
        (args.out / f"cfg-{n}").mkdir(exist_ok=True)
        for label in ("content_label.txt", "style_label.txt"):
            shutil.copyfile(args.full / f"cfg-{n}" / label, args.out / f"cfg-{n}" / label)
    for archive in ARCHIVES:
        dataset = archive.split(".")[0]
        clips = copy_archive(
            args.full / archive, args.out / archive, chosen(args.full / archive, dataset)
        )
        size = (args.out / archive).stat().st_size
        print(f"{archive}: {len(clips)} clips, {size / 1e6:.2f} MB")
        (args.out / f"{dataset}-clips.txt").write_text("\n".join(clips) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
