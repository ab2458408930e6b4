"""Seconds per training iteration (both updates, FK included) on the prepared data, and the
speed-up of each setting over the first one, all measured in this one process.

    .venv/bin/python benchmarks/bench_train.py --precision fp32 bf16 --iterations 20

Needs the cache from `stylize data prepare`. The numbers depend heavily on what else runs
on the machine: on the shared 2-core box, one thread beat two whenever it was busy. The
settings are measured in turns (a round of each, repeated), so a change in the machine's
load affects all of them alike.
"""

from __future__ import annotations

import argparse
import itertools
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[32])
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument(
        "--precision",
        nargs="+",
        default=["fp32", "auto"],
        help="fp32, bf16 or auto (Config.precision); the first is the baseline",
    )
    ap.add_argument("--iterations", type=int, default=10, help="per round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cache", default="cache/bandai.npz")
    args = ap.parse_args()

    import torch

    from model.training.config import Config
    from model.training.data import load
    from model.training.train import Trainer

    prepared = load(args.cache)
    settings = list(itertools.product(args.threads, args.batch, args.precision))
    trainers = {}
    for threads, batch, precision in settings:
        torch.set_num_threads(threads)
        trainer = Trainer(
            Config(batch_size=batch, num_threads=threads, precision=precision), prepared
        )
        for _ in range(3):  # warm-up
            trainer.step()
        trainers[(threads, batch, precision)] = trainer
    seconds = dict.fromkeys(settings, 0.0)
    for _ in range(args.rounds):
        for key in settings:
            torch.set_num_threads(key[0])
            start = time.perf_counter()
            for _ in range(args.iterations):
                trainers[key].step()
            seconds[key] += time.perf_counter() - start
    base = seconds[settings[0]]
    for key in settings:
        per_it = seconds[key] / (args.rounds * args.iterations)
        threads, batch, precision = key
        print(
            f"threads={threads} batch={batch} precision={precision}: {per_it:.3f} s/it, "
            f"{1 / per_it:.2f} it/s, {base / seconds[key]:.2f}x the first"
        )


if __name__ == "__main__":
    main()
