"""Training data: the Bandai Namco archives -> labelled, split, windowed, normalised arrays.

`prepare()` reads both tarballs of the full data, $STYLIZE_SHARED_DIR/data/bandai-namco
(motion.paths.bandai_dir(); the tests pass the repository's subset instead), with tarfile
(nothing is unpacked), parses each BVH, maps it onto the canonical rig, builds the section 3.1
representations (model/runtime/representation.py), and caches one npz outside git
(cache/bandai.npz). The train/test split is written to model/training/split.json and committed so
everyone evaluates on the same takes.

Merged style vocabulary (STYLE_MERGE): the two datasets' labels are mapped onto one set;
only true synonyms are merged, everything else keeps its own name:
    dataset-1 masculinity -> masculine   (dataset-2 masculine)
    dataset-1 old         -> elderly     (dataset-2 elderly)
    dataset-1 tired       -> exhausted   (dataset-2 exhausted)
    normal, feminine, active: the same word in both datasets
giving 16 styles. Each clip keeps its dataset of origin and its original label.
"""

from __future__ import annotations

import errno
import json
import re
import tarfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from model.runtime import representation as rep
from motion.paths import REPO_ROOT, bandai_dir
from pose2d.joints import STYLE_JOINTS

if TYPE_CHECKING:
    from model.training.config import Config
    from motion.skeleton import Skeleton

ARCHIVES = ("dataset-1.tar.xz", "dataset-2.tar.xz")
STYLE_MERGE = {"masculinity": "masculine", "old": "elderly", "tired": "exhausted"}
SPLIT_FILE = Path(__file__).resolve().parent / "split.json"
CACHE_NAME = "bandai.npz"
CACHE_VERSION = 1
NAME_RE = re.compile(r"^(dataset-\d)_(.+)_(.+)_(\d+)$")


def merged_style(original: str) -> str:
    return STYLE_MERGE.get(original, original)


def parse_name(stem: str) -> tuple[str, str, str, int]:
    """'dataset-1_walk-left_tired_001' -> ('dataset-1', 'walk-left', 'tired', 1)."""
    m = NAME_RE.match(stem)
    if not m:
        raise ValueError(f"unexpected clip name {stem!r}")
    return m.group(1), m.group(2), m.group(3), int(m.group(4))


# ---------------------------------------------------------------------------------------
# Reading clips


def _load_motion(data: bytes):
    """Parse BVH bytes with motion.bvh (the project's parser)."""
    from motion.bvh import loads

    return loads(data)


def _canonical(motion):
    """The network's rig: the canonical rig (motion.rigs) without its static joint_Root."""
    from motion.rigs import to_canonical

    return rep.drop_static_root(to_canonical(motion))


def iter_archive(path: Path):
    """Yield (stem, bvh_bytes or None, label dict or None) per member of one tarball."""
    with tarfile.open(path, "r:xz") as tar:
        for member in tar:
            if not member.isfile():
                continue
            name = member.name.rsplit("/", 1)[-1]
            stem, _, ext = name.rpartition(".")
            if ext == "bvh":
                yield stem, _member_bytes(tar, member), None
            elif ext == "json":
                yield stem, None, json.loads(_member_bytes(tar, member))


def clip_bytes(stem: str, archive: Path | None = None) -> bytes:
    """The BVH bytes of one clip of a Bandai tarball (default dataset-1), by its stem."""
    path = archive or bandai_dir() / "dataset-1.tar.xz"
    for name, data, _ in iter_archive(path):
        if name == stem and data is not None:
            return data
    raise KeyError(f"{stem} is not in {path}")


def _member_bytes(tar: tarfile.TarFile, member: tarfile.TarInfo) -> bytes:
    file = tar.extractfile(member)
    assert file is not None  # iter_archive passes regular files only
    return file.read()


def read_labels(folder: Path, dataset: str) -> tuple[list[str], list[str]]:
    """The cfg-N label lists, prefixes stripped: (contents, styles)."""
    n = dataset.split("-")[1]
    out = []
    for kind in ("content", "style"):
        lines = (folder / f"cfg-{n}" / f"{kind}_label.txt").read_text().split()
        out.append([ln.split("_", 1)[1] for ln in lines])
    return out[0], out[1]


def check_data_dir(folder: Path) -> None:
    """Refuse a Bandai Namco folder that lacks an archive or a label list, naming what is
    missing and where the data comes from (FileNotFoundError, with the folder as its file)."""
    needed = [*ARCHIVES] + [f"cfg-{n}/{k}_label.txt" for n in (1, 2) for k in ("content", "style")]
    missing = [name for name in needed if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(
            errno.ENOENT,
            f"the Bandai Namco training data is not there (missing {', '.join(missing)}); it "
            "comes from github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset "
            "(CC BY-NC 4.0), each dataset's BVH and JSON files packed as dataset-N.tar.xz, "
            "and is found as $STYLIZE_SHARED_DIR/data/bandai-namco (README.md, 'Data')",
            str(folder),
        )


# ---------------------------------------------------------------------------------------
# Split


def make_split(clips: list[dict], fraction: float, seed: int) -> dict:
    """Hold out about `fraction` of the takes of every (dataset, style, content) pair.

    Pairs with n >= 2 takes hold out round(fraction * n) of them (at least 1, at most n-1).
    Most dataset-1 pairs have a single take; of those, round(fraction * k) (at least 1) of
    the k single-take pairs of each style are held out whole, so every style is tested.
    """
    rng = np.random.default_rng(seed)
    groups: dict[tuple, list[str]] = {}
    for c in clips:
        groups.setdefault((c["dataset"], c["style"], c["content"]), []).append(c["name"])
    test: set[str] = set()
    singles: dict[tuple, list[str]] = {}
    for key in sorted(groups):
        names = sorted(groups[key])
        if len(names) == 1:
            singles.setdefault(key[:2], []).extend(names)
            continue
        k = min(len(names) - 1, max(1, int(round(fraction * len(names)))))
        test.update(rng.choice(names, size=k, replace=False).tolist())
    for key in sorted(singles):
        names = sorted(singles[key])
        k = max(1, int(round(fraction * len(names))))
        test.update(rng.choice(names, size=k, replace=False).tolist())
    names = sorted(c["name"] for c in clips)
    return {
        "seed": seed,
        "fraction": fraction,
        "rule": (make_split.__doc__ or "").strip().split("\n\n")[0]
        + " See model/training/data.py.",
        "test": [n for n in names if n in test],
        "train": [n for n in names if n not in test],
    }


# ---------------------------------------------------------------------------------------
# Prepare


def prepare(
    config,
    shared: Path | None = None,
    out: Path | None = None,
    limit: int | None = None,
    progress: bool = True,
) -> Path:
    """Build the cache npz (and model/training/split.json if absent). Returns the cache path.

    limit: read at most this many clips per archive (for tests and quick tries).
    """
    from tqdm import tqdm

    shared = Path(shared) if shared else bandai_dir()
    check_data_dir(shared)
    out = Path(out) if out else REPO_ROOT / config.cache_dir / CACHE_NAME
    out.parent.mkdir(parents=True, exist_ok=True)

    clips: list[dict] = []
    feats: list[np.ndarray] = []
    skeleton: Skeleton | None = None
    for archive in ARCHIVES:
        dataset = archive.split(".")[0]
        contents, styles = read_labels(shared, dataset)
        labels: dict[str, dict] = {}
        count = 0
        bar = tqdm(desc=f"reading {archive}", unit=" clips", disable=not progress)
        for stem, data, label in iter_archive(shared / archive):
            if label is not None:
                labels[stem] = label
                continue
            if limit is not None and count >= limit:
                break
            count += 1
            bar.update(1)
            motion = _canonical(_load_motion(data))
            if abs(motion.fps - config.fps) > 0.5:
                raise ValueError(f"{stem}: {motion.fps:.2f} fps, expected {config.fps}")
            if skeleton is None:
                skeleton = motion.skeleton
            elif motion.skeleton.names != skeleton.names:
                raise ValueError(f"{stem}: joints differ from the canonical rig")
            f, _ = rep.content_features(
                motion.rotations, skeleton.parents, skeleton.offsets, skeleton.names
            )
            feats.append(f)
            ds, content, style, take = parse_name(stem)
            clips.append(
                {
                    "name": stem,
                    "dataset": ds,
                    "content": content,
                    "style_original": style,
                    "style": merged_style(style),
                    "take": take,
                    "frames": int(len(f)),
                }
            )
        bar.close()
        # Cross-check the file names against the JSON labels.
        for c in clips:
            if c["dataset"] == dataset and c["name"] in labels:
                lab = labels[c["name"]]
                named = (contents[lab["content"]], styles[lab["style"]])
                if named != (c["content"], c["style_original"]):
                    raise ValueError(f"{c['name']}: file name and JSON label disagree")
    if skeleton is None:
        raise ValueError(f"no BVH clips in {', '.join(ARCHIVES)} under {shared}")

    if SPLIT_FILE.exists() and limit is None:
        split = json.loads(SPLIT_FILE.read_text())
    else:
        split = make_split(clips, config.test_fraction, config.split_seed)
        if limit is None:
            SPLIT_FILE.write_text(json.dumps(split, indent=1) + "\n")
    test = set(split["test"])

    style_vocab = sorted({c["style"] for c in clips})
    content_vocab = sorted({c["content"] for c in clips})
    starts = np.cumsum([0] + [c["frames"] for c in clips])
    features = np.concatenate(feats)
    del feats
    train_frames = np.concatenate(
        [np.arange(starts[i], starts[i + 1]) for i, c in enumerate(clips) if c["name"] not in test]
    )
    # Quaternion signs: one fixed hemisphere per joint, from the training frames' average.
    n_joints = len(skeleton.names)
    sample = np.random.default_rng(config.split_seed).choice(train_frames, 100000)
    reference = rep.average_rotations(features[sample].reshape(-1, n_joints, 4))
    features = rep.align_hemisphere(
        features.reshape(-1, n_joints, 4), reference.astype(np.float32)
    ).reshape(len(features), -1)
    positions = np.concatenate(
        [
            rep.positions_3d(features[a:b], skeleton.parents, skeleton.offsets)
            for a, b in zip(starts[:-1], starts[1:], strict=True)
        ]
    )

    # Windows: (clip, first frame) of every T-frame window, step `step`.
    windows = []
    for i, c in enumerate(clips):
        for s in range(0, c["frames"] - config.window + 1, config.step):
            windows.append((i, starts[i] + s, c["name"] in test))
    win = np.array([(w[0], w[1]) for w in windows], dtype=np.int64).reshape(-1, 2)
    is_test = np.array([w[2] for w in windows], dtype=bool)

    # Normalisation statistics from the training frames only.
    stats = compute_stats(features[train_frames], positions[train_frames], skeleton.names, config)
    stats["content_reference"] = reference.astype(np.float32)

    meta = {
        "version": CACHE_VERSION,
        "clips": clips,
        "styles": style_vocab,
        "contents": content_vocab,
        "style_merge": STYLE_MERGE,
        "joints": list(skeleton.names),
        "window": config.window,
        "step": config.step,
        "fps": config.fps,
    }
    np.savez(
        out,
        meta=json.dumps(meta),
        features=features,
        positions=positions,
        clip_starts=starts,
        windows=win,
        window_is_test=is_test,
        style_index=np.array([style_vocab.index(c["style"]) for c in clips]),
        content_index=np.array([content_vocab.index(c["content"]) for c in clips]),
        parents=skeleton.parents,
        offsets=skeleton.offsets,
        **{f"stats_{k}": v for k, v in stats.items()},
    )
    return out


def compute_stats(features, positions, names, config: Config, samples=200000) -> dict:
    """Means and stds of the content features, 3D positions and 2D projections at the
    training's random yaw and scale."""
    joints2d = [list(names).index(n) for n in STYLE_JOINTS]
    c_mean, c_std = rep.channel_stats(features)
    p_mean, p_std = rep.channel_stats(positions.reshape(len(positions), -1))
    rng = np.random.default_rng(config.split_seed)
    idx = rng.integers(0, len(positions), size=min(samples, len(positions)))
    yaw_max = np.radians(config.yaw_range_deg)
    yaw = rng.uniform(-yaw_max, yaw_max, size=len(idx))
    scale = rng.uniform(*config.scale_range, size=len(idx))
    p = positions[idx][:, joints2d]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    proj = np.stack([c * p[..., 0] + s * p[..., 2], p[..., 1]], -1) * scale[:, None, None]
    q_mean, q_std = rep.channel_stats(proj.reshape(len(idx), -1))
    names2d = [names[j] for j in joints2d]
    return {
        "pos2d_scale_reference": np.float32(
            rep.body_scale_2d(proj / scale[:, None, None], names2d)
        ),
        "content_mean": c_mean,
        "content_std": c_std,
        "pos3d_mean": p_mean,
        "pos3d_std": p_std,
        "pos2d_mean": q_mean,
        "pos2d_std": q_std,
        "joints2d": np.array(joints2d),
    }


# ---------------------------------------------------------------------------------------
# Loading


@dataclass
class Prepared:
    meta: dict
    features: np.ndarray  # (F, 4J) all frames of all clips
    positions: np.ndarray  # (F, J, 3)
    windows: np.ndarray  # (W, 2) clip index, first frame
    window_is_test: np.ndarray
    style_index: np.ndarray  # per clip
    content_index: np.ndarray
    parents: np.ndarray
    offsets: np.ndarray
    stats: dict

    @property
    def styles(self) -> list[str]:
        return self.meta["styles"]

    def window_styles(self) -> np.ndarray:
        return self.style_index[self.windows[:, 0]]

    @property
    def clip_starts(self) -> np.ndarray:
        """(clips + 1,) first frame of every clip in `features` / `positions`, then the end."""
        return np.cumsum([0] + [c["frames"] for c in self.meta["clips"]])


def load(path: Path | str) -> Prepared:
    z = np.load(path, allow_pickle=False)
    meta = json.loads(str(z["meta"]))
    if meta.get("version") != CACHE_VERSION:
        raise ValueError(f"{path}: stale cache, run `stylize data prepare` again")
    stats = {k[len("stats_") :]: z[k] for k in z.files if k.startswith("stats_")}
    return Prepared(
        meta,
        z["features"],
        z["positions"],
        z["windows"],
        z["window_is_test"],
        z["style_index"],
        z["content_index"],
        z["parents"],
        z["offsets"],
        stats,
    )


def save_stats(prepared: Prepared, path: Path) -> None:
    """stats.npz for a model: the normalisation statistics and the FK skeleton."""
    np.savez(path, parents=prepared.parents, offsets=prepared.offsets, **prepared.stats)
