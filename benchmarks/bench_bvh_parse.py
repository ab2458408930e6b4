"""BVH parse speed (MB/s): motion.bvh against the pure-Python PyPI `bvh` package, same run.

Usage: python benchmarks/bench_bvh_parse.py [--repeat N]

The input is the largest clip of the Bandai Namco dataset-1 archive, read from the tar.
`motion.bvh.loads` does the whole job (hierarchy, numbers, Euler angles to quaternions);
for `bvh` we time its parse (`Bvh(text)`, which leaves the frames as strings) and, as a
second figure, that parse plus turning every frame value into a float.
"""

from __future__ import annotations

import argparse
import tarfile
import time

import bvh as pypi_bvh

from motion import bvh
from motion.paths import bandai_dir


def largest_clip() -> tuple[str, bytes]:
    with tarfile.open(bandai_dir() / "dataset-1.tar.xz", "r:xz") as tar:
        members = [m for m in tar.getmembers() if m.name.endswith(".bvh")]
        biggest = max(members, key=lambda m: m.size)
        return biggest.name.rsplit("/", 1)[-1], tar.extractfile(biggest).read()


def best_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per parser; best is kept")
    args = parser.parse_args()

    name, data = largest_clip()
    text = data.decode("utf-8")
    megabytes = len(data) / 1e6
    motion = bvh.loads(data)
    print(
        f"file: {name} ({megabytes:.2f} MB, {motion.num_frames} frames, "
        f"{motion.skeleton.num_joints} joints)"
    )

    ours = best_time(lambda: bvh.loads(data), args.repeat)
    theirs = best_time(lambda: pypi_bvh.Bvh(text), args.repeat)

    def theirs_with_floats():
        parsed = pypi_bvh.Bvh(text)
        return [[float(v) for v in frame] for frame in parsed.frames]

    theirs_floats = best_time(theirs_with_floats, max(1, args.repeat // 2))

    rate = megabytes / ours
    rate_theirs = megabytes / theirs
    rate_floats = megabytes / theirs_floats
    print(f"motion.bvh.loads:          {rate:8.1f} MB/s  ({ours * 1e3:.1f} ms)")
    print(f"bvh.Bvh (strings):         {rate_theirs:8.1f} MB/s  ({theirs * 1e3:.1f} ms)")
    print(f"bvh.Bvh + float values:    {rate_floats:8.1f} MB/s  ({theirs_floats * 1e3:.1f} ms)")
    print(f"ratio vs bvh.Bvh:          {rate / rate_theirs:8.1f}x")
    print(f"ratio vs bvh.Bvh + floats: {rate / rate_floats:8.1f}x")


if __name__ == "__main__":
    main()
