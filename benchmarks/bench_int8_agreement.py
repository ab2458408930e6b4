"""Is the 8-bit keypoint model as good as full precision beyond the clip it was calibrated on?

    .venv/bin/python benchmarks/bench_int8_agreement.py [--scenes 200] [--seed 12345]

The shared samples hold one video (the sample clip, also the source of the INT8 model's
calibration crops), so the other clips are generated from it: smaller in a wide frame,
darker, blurred and noisy, in grey, turned 90 degrees, mirrored (the calibration crops are
mirrored too, so that one is the least independent). For each clip: PCK@0.2 against the
authors' OpenPose keypoints of the sample where the change keeps the geometry up to scale
and translation (what `pose2d.compare.agreement` fits), and always the agreement of
`full_int8` with `full` (PCK@0.2 and mean pixel error, full's track as the reference), and
the frames each found a person in.

Empty scenes, where a pose score of 0.5 or more is a false "person": the two empty rooms of
`tests/pose2d/test_errors.py` through the whole tracker (frames with a person), and 245
whole-frame inputs with nobody in them (200 generated: flat colours, gradients, noise,
smooth blobs, in five frame shapes (--scenes, --seed); 45 strips of the sample's wall
beside the person): how many `full_int8` scores 0.5 or more where `full` scores under 0.5,
and its highest score where `full` gives under 0.1. None of these inputs is a calibration
image.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from motion.paths import samples_dir
from pose2d import VideoError, read_openpose, track_video
from pose2d.blazepose import BlazePose
from pose2d.compare import agreement
from pose2d.roi import Roi
from pose2d.video import frames, probe

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"
MIN_SCORE = 0.5  # pose2d.tracking.MIN_SCORE: under it a frame has no person


def _small_in_wide(frame: np.ndarray) -> np.ndarray:
    canvas = np.full((720, 1280, 3), 70, np.uint8)
    small = cv2.resize(frame, (432, 432), interpolation=cv2.INTER_AREA)
    canvas[200:632, 700:1132] = small
    return canvas


NOISE = np.random.default_rng(0)


def _blurred_noisy(frame: np.ndarray) -> np.ndarray:
    blurred = cv2.GaussianBlur(frame, (0, 0), 2.0).astype(np.float32)
    return np.clip(blurred + NOISE.normal(0, 8, frame.shape), 0, 255).astype(np.uint8)


# name -> (frame transform, whether OpenPose's keypoints still fit by scale + translation)
CLIPS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], bool]] = {
    "sample": (lambda f: f, True),
    "small in 1280x720": (_small_in_wide, True),
    "darker, low contrast": (lambda f: cv2.convertScaleAbs(f, alpha=0.55, beta=10), True),
    "blurred + noise": (_blurred_noisy, True),
    "grey": (lambda f: cv2.cvtColor(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR), True),
    "turned 90 degrees": (lambda f: cv2.rotate(f, cv2.ROTATE_90_CLOCKWISE), False),
    "mirrored": (lambda f: np.ascontiguousarray(f[:, ::-1]), False),
}


def write_clip(path: Path, transform: Callable[[np.ndarray], np.ndarray]) -> Path:
    info = probe(SAMPLE)
    writer = None
    for _, frame in frames(info):
        out = transform(frame)
        if writer is None:
            size = (out.shape[1], out.shape[0])
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), info.fps, size)
        writer.write(out)
    assert writer is not None
    writer.release()
    return path


def letterboxed(bgr: np.ndarray) -> np.ndarray:
    """The whole-frame input the tracker gives the model when it searches a frame."""
    height, width = bgr.shape[:2]
    crop, _ = Roi.whole_frame(width, height).crop(bgr, 256)
    return cv2.cvtColor(crop, cv2.COLOR_BGR2RGB)


def empty_scenes(count: int = 200, seed: int = 12345) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    shapes = [(120, 160), (720, 1280), (480, 640), (256, 256), (1280, 720)]
    scenes = []
    for i in range(count):
        height, width = shapes[i % len(shapes)]
        kind = i % 4
        if kind == 0:  # a flat colour
            frame = np.full((height, width, 3), rng.integers(0, 256, 3), np.uint8)
        elif kind == 1:  # a gradient, vertical or horizontal
            a, b = rng.integers(0, 256, 3), rng.integers(0, 256, 3)
            vertical = rng.random() < 0.5
            t = np.linspace(0, 1, height if vertical else width)
            t = t[:, None, None] if vertical else t[None, :, None]
            frame = np.broadcast_to(a + (b - a) * t, (height, width, 3)).astype(np.uint8)
        elif kind == 2:  # grey with noise
            level, sigma = rng.integers(30, 220), rng.uniform(2, 25)
            noise = rng.normal(0, sigma, (height, width, 3))
            frame = np.clip(level + noise, 0, 255).astype(np.uint8)
        else:  # smooth colour blobs
            small = rng.integers(0, 256, (max(2, height // 40), max(2, width // 40), 3))
            frame = cv2.resize(small.astype(np.uint8), (width, height), cv2.INTER_CUBIC)
        scenes.append(letterboxed(frame))
    capture = cv2.VideoCapture(str(SAMPLE))
    for index in range(90):
        ok, frame = capture.read()
        if ok and index % 6 == 0:  # the wall left and right of the person, no one on it
            left, right = frame[:600, :230], frame[:600, 540:]
            scenes += [letterboxed(left), letterboxed(right), letterboxed(left[:, ::-1].copy())]
    capture.release()
    return scenes


def empty_rooms(folder: Path) -> dict[str, Path]:
    """The two rooms of tests/pose2d/test_errors.py::test_no_person_in_any_frame."""
    rng = np.random.default_rng(0)
    noisy = [
        np.full((240, 320, 3), 128, np.uint8) + rng.integers(0, 20, (240, 320, 3), dtype=np.uint8)
        for _ in range(12)
    ]
    brightening = [np.full((120, 160, 3), 90 + i, np.uint8) for i in range(24)]
    rooms = {}
    for name, room in (("noisy grey room", noisy), ("brightening grey room", brightening)):
        path = folder / f"{name.replace(' ', '_')}.mp4"
        height, width = room[0].shape[:2]
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (width, height))
        for frame in room:
            writer.write(frame)
        writer.release()
        rooms[name] = path
    return rooms


def frames_with_a_person(path: Path, model: BlazePose) -> int:
    try:
        return int(track_video(path, model=model).person_found.sum())
    except VideoError:  # "no person found in any frame"
        return 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200, help="generated empty scenes")
    parser.add_argument("--seed", type=int, default=12345, help="of the generated scenes")
    args = parser.parse_args()
    models = {name: BlazePose(name, threads=1) for name in ("full", "full_int8")}
    reference = read_openpose(samples_dir() / "openpose" / "27")
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(
        f"{'clip':22} {'PCK full':>8} {'PCK int8':>8} {'int8 vs full PCK':>16} "
        f"{'mean px':>7} {'found full/int8':>15}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, (transform, comparable) in CLIPS.items():
            clip = write_clip(Path(tmp) / "clip.mp4", transform)
            full, int8 = (track_video(clip, model=model) for model in models.values())
            pck = [
                f"{agreement(t, reference).pck:8.3f}" if comparable else f"{'-':>8}"
                for t in (full, int8)
            ]
            versus = agreement(int8, full)
            found = f"{full.person_found.sum()}/{int8.person_found.sum()} of {len(full)}"
            print(
                f"{name:22} {pck[0]} {pck[1]} {versus.pck:16.3f} {versus.mean_error:7.2f} "
                f"{found:>15}"
            )
        for name, path in empty_rooms(Path(tmp)).items():
            counts = {key: frames_with_a_person(path, model) for key, model in models.items()}
            found = f"full {counts['full']}, int8 {counts['full_int8']}"
            print(f"{name}: frames with a person, {found}")
    scenes = empty_scenes(args.scenes, args.seed)
    full_scores, int8_scores = (
        np.array([model.predict(scene).score for scene in scenes]) for model in models.values()
    )
    extra = int(((int8_scores >= MIN_SCORE) & (full_scores < MIN_SCORE)).sum())
    lost = int(((int8_scores < MIN_SCORE) & (full_scores >= MIN_SCORE)).sum())
    print(
        f"{len(scenes)} empty scenes: full sees a person in {(full_scores >= MIN_SCORE).sum()}, "
        f"int8 in {(int8_scores >= MIN_SCORE).sum()} ({extra} where full does not, "
        f"{lost} fewer where full does); int8's highest score where full < 0.1: "
        f"{int8_scores[full_scores < 0.1].max():.3f}"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
