"""Seconds per training iteration (both updates, FK included) on the prepared data.

    .venv/bin/python benchmarks/bench_train.py --batch 32 64 --threads 1 2 --iterations 10

Needs the cache from `stylize data prepare`. The numbers depend heavily on what else runs
on the machine: on the shared 2-core box, one thread beat two whenever it was busy.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[32])
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--cache", default="cache/bandai.npz")
    args = ap.parse_args()

    import torch

    from model.training.config import Config
    from model.training.data import load
    from model.training.train import Trainer

    prepared = load(args.cache)
    for threads in args.threads:
        torch.set_num_threads(threads)
        for batch in args.batch:
            trainer = Trainer(Config(batch_size=batch, num_threads=threads), prepared)
            for _ in range(3):  # warm-up
                trainer.step()
            start = time.perf_counter()
            for _ in range(args.iterations):
                trainer.step()
            per_it = (time.perf_counter() - start) / args.iterations
            print(f"threads={threads} batch={batch}: {per_it:.3f} s/it, {1 / per_it:.2f} it/s")


if __name__ == "__main__":
    main()
