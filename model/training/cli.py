"""`stylize data prepare` and `stylize train`: the training side of the model.

torch is imported inside the handlers only: the service imports this module (through
model.cli) to build its command line, and must never import torch.
"""

from __future__ import annotations

from pathlib import Path


def _config(args):
    from model.training.config import Config

    cfg = Config.load(args.config) if getattr(args, "config", None) else Config()
    for name in ("iterations", "batch_size", "run_dir", "device", "time_limit_minutes"):
        value = getattr(args, name, None)
        if value is not None:
            setattr(cfg, name, value)
    return cfg


def _cache_path(cfg) -> Path:
    from model.training.data import CACHE_NAME
    from motion.paths import REPO_ROOT

    return REPO_ROOT / cfg.cache_dir / CACHE_NAME


def cmd_prepare(args) -> int:
    from model.training.data import prepare

    cfg = _config(args)
    out = prepare(cfg, out=Path(args.output) if args.output else None)
    print(f"wrote {out}")
    return 0


def cmd_train(args) -> int:
    from model.training.data import load, prepare
    from model.training.train import train

    cfg = _config(args)
    cache = _cache_path(cfg)
    if not cache.exists():
        print(f"no prepared data at {cache}: preparing it first")
        prepare(cfg, out=cache)
    trainer = train(cfg, load(cache), resume=args.resume, progress=not args.no_progress)
    print(f"iteration {trainer.iteration}: checkpoint in {Path(cfg.run_dir) / 'checkpoint.pt'}")
    return 0


def register(subparsers) -> None:
    data = subparsers.add_parser("data", help="prepare the training data (Bandai Namco)")
    data_sub = data.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    prep = data_sub.add_parser(
        "prepare", help="read both archives, split by take, window, normalise, cache (npz)"
    )
    prep.add_argument("--config", help="JSON config file (fields of model.training.config.Config)")
    prep.add_argument("--output", help="cache file (default cache/bandai.npz)")
    prep.set_defaults(func=cmd_prepare)

    tr = subparsers.add_parser("train", help="train the style transfer network (PyTorch)")
    tr.add_argument("--config", help="JSON config file (fields of model.training.config.Config)")
    tr.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    tr.add_argument("--run-dir", dest="run_dir", help="run folder (default runs/default)")
    tr.add_argument("--iterations", type=int, help="override the config's iteration count")
    tr.add_argument("--batch-size", dest="batch_size", type=int)
    tr.add_argument("--device", help="auto, cpu or cuda")
    tr.add_argument("--time-limit-minutes", dest="time_limit_minutes", type=float,
                    help="stop with a checkpoint after this much wall time")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=cmd_train)
