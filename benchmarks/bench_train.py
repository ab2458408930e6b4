"""Seconds per training iteration (both updates, FK included) on the prepared data, and the
speed-up of each setting over the first one, all measured in this one process.

    .venv/bin/python benchmarks/bench_train.py --precision fp32 bf16 --iterations 20
    .venv/bin/python benchmarks/bench_train.py --threads 2 --precision fp32 --compile-fk off on
    .venv/bin/python benchmarks/bench_train.py --precision fp32 --projections 5 0

Each line also gives the step's arithmetic: the multiply-adds of every convolution and linear
layer in one step's forward passes, counted with forward hooks (the backward passes add up
to about twice that).

Needs the cache from `stylize data prepare`. The numbers depend heavily on what else runs
on the machine: on the shared 2-core box, one thread beat two whenever it was busy. The
settings are measured in turns (a round of each, repeated), so a change in the machine's
load affects all of them alike.
"""

from __future__ import annotations

import argparse
import itertools
import time


def forward_multiply_adds(trainer) -> int:
    """Multiply-adds of the convolutions and linear layers in one training step's forwards."""
    from torch import nn

    total = 0

    def count(module, inputs, output):
        nonlocal total
        out = output[0] if isinstance(output, tuple) else output
        if isinstance(module, nn.Conv1d):
            per_output = module.in_channels // module.groups * module.kernel_size[0]
        else:
            per_output = module.in_features
        total += out.numel() * per_output

    layers = [
        m
        for net in (trainer.gen, trainer.dis)
        for m in net.modules()
        if isinstance(m, nn.Conv1d | nn.Linear)
    ]
    hooks = [m.register_forward_hook(count) for m in layers]
    try:
        trainer.step()
    finally:
        for h in hooks:
            h.remove()
    return total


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
    ap.add_argument(
        "--compile-fk",
        nargs="+",
        choices=["off", "on"],
        default=["off"],
        help="Config.compile_fk (compiled during the warm-up, not timed)",
    )
    ap.add_argument(
        "--projections",
        type=int,
        nargs="+",
        default=[5],
        help="Config.num_projections (0: E_S^3D alone, no 2D projections)",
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
    settings = list(
        itertools.product(
            args.threads, args.batch, args.precision, args.compile_fk, args.projections
        )
    )
    trainers = {}
    for threads, batch, precision, compiled, projections in settings:
        torch.set_num_threads(threads)
        cfg = Config(
            batch_size=batch,
            num_threads=threads,
            precision=precision,
            compile_fk=compiled == "on",
            num_projections=projections,
        )
        trainer = Trainer(cfg, prepared)
        for _ in range(3):  # warm-up
            trainer.step()
        trainers[(threads, batch, precision, compiled, projections)] = trainer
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
        threads, batch, precision, compiled, projections = key
        macs = forward_multiply_adds(trainers[key])
        print(
            f"threads={threads} batch={batch} precision={precision} compile_fk={compiled} "
            f"projections={projections}: "
            f"{per_it:.3f} s/it, {1 / per_it:.2f} it/s, {base / seconds[key]:.2f}x the first; "
            f"{macs / 1e9:.2f} G multiply-adds in the forwards"
        )


if __name__ == "__main__":
    main()
