"""Make real test clips for the 2D style path from the sample video (data/samples/video/;
nothing committed but this script): `python scripts/make_style_clips.py OUT_DIR [--video PATH]`.

    original.mp4   the sample as it is (23.976 fps; opens with 3 frames of another shot)
    mirrored.mp4   flipped left-right (the same style, the body's sides swapped)
    cropped.mp4    a tighter frame around the person (upscaled back to 720x720)
    slowed.mp4     every frame shown twice at the same fps: half the speed
    spliced.mp4    a cut to another shot (a zoomed, flipped view of the clip's other half)
                   for 24 frames in the middle
    two_people.mp4 a second, smaller person (the clip itself, mirrored and shrunk) beside
                   the first
    first_half.mp4 / second_half.mp4   the two halves (after the opening cut)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "samples" / "video"  # samples_dir()


def read(path: Path) -> tuple[list[np.ndarray], float]:
    capture = cv2.VideoCapture(str(path))
    fps = capture.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames, fps


def write(path: Path, frames: list[np.ndarray], fps: float) -> None:
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for f in frames:
        out.write(f)
    out.release()


def zoom(frame: np.ndarray, share: float, centre: tuple[float, float]) -> np.ndarray:
    h, w = frame.shape[:2]
    ch, cw = int(h * share), int(w * share)
    y0 = int(np.clip(centre[1] * h - ch / 2, 0, h - ch))
    x0 = int(np.clip(centre[0] * w - cw / 2, 0, w - cw))
    return cv2.resize(frame[y0 : y0 + ch, x0 : x0 + cw], (w, h), interpolation=cv2.INTER_LINEAR)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--video", type=Path, default=SAMPLE / "27_Tennage_Hooligan.mp4")
    args = parser.parse_args()
    frames, fps = read(args.video)
    n = len(frames)
    if n < 8:
        print(f"error: {args.video}: {n} frames read, need a video of at least 8", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    written = 0

    def write_clip(name: str, clip: list[np.ndarray]) -> None:
        nonlocal written
        write(args.out / name, clip, fps)
        written += 1

    body = frames[3:]  # after the opening cut
    half = len(body) // 2
    write_clip("original.mp4", frames)
    write_clip("mirrored.mp4", [cv2.flip(f, 1) for f in frames])
    write_clip("cropped.mp4", [zoom(f, 0.8, (0.58, 0.5)) for f in frames])
    write_clip("slowed.mp4", [f for f in frames for _ in range(2)])
    other = [zoom(cv2.flip(f, 1), 0.5, (0.5, 0.35)) for f in frames[n // 2 : n // 2 + 24]]
    write_clip("spliced.mp4", frames[: n // 2] + other + frames[n // 2 :])
    two = []
    for f in frames:
        small = cv2.resize(cv2.flip(f, 1), (f.shape[1] // 2, f.shape[0] // 2))
        g = f.copy()
        g[f.shape[0] // 2 :, : f.shape[1] // 2] = small
        two.append(g)
    write_clip("two_people.mp4", two)
    write_clip("first_half.mp4", body[:half])
    write_clip("second_half.mp4", body[half:])
    print(f"wrote {written} clips into {args.out} ({n} frames at {fps:.3f} fps in)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
