"""`stylize data prepare` and `stylize train`: the training side of the model.

torch is imported inside the handlers only: the service imports this module (through
model.cli) to build its command line, and must never import torch.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from model.runtime.transfer import CONTENT_POSTURE, CONTENT_RESIDUAL, OUTPUT_SMOOTHING

log = logging.getLogger(__name__)


def _log_to_stderr() -> None:
    """The training modules report progress through logging: show it on stderr."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")


def _config(args):
    from model.training.config import Config

    source = getattr(args, "config", None)
    if not source and getattr(args, "resume", False):  # a resumed run keeps its own settings
        run_config = Path(args.run_dir or Config.run_dir) / "config.json"
        source = run_config if run_config.exists() else None
    cfg = Config.load(source) if source else Config()
    names = (
        "iterations",
        "batch_size",
        "run_dir",
        "device",
        "time_limit_minutes",
        "init_from",
        "compile_fk",
    )
    for name in names:
        value = getattr(args, name, None)
        if value is not None:
            setattr(cfg, name, value)
    return cfg


def _cache_path(cfg) -> Path:
    from model.training.data import CACHE_NAME
    from motion.paths import REPO_ROOT

    return REPO_ROOT / cfg.cache_dir / CACHE_NAME


def _require_cache(path: Path, flag: str) -> Path:
    """The prepared data cache `path`, or exit 2 naming it and the command that makes it."""
    from motion.errors import InputError

    if not path.is_file():
        raise InputError(
            f"{flag}: no prepared data at {path}; `stylize data prepare --output {path}` makes "
            'it from the full training data (README, "Data")'
        )
    return path


def _refuse_bundled_output(output: str | None, overwrite: bool) -> None:
    """train-2d -o into the shipped model folder only with --overwrite-bundled."""
    from model.runtime.inference import BUNDLED_DIR
    from motion.errors import InputError

    if output is None or overwrite:
        return
    target, bundled = Path(output).resolve(), BUNDLED_DIR.resolve()
    if target == bundled or bundled in target.parents:
        raise InputError(
            f"-o {output} is the bundled model's folder: writing there replaces the shipped "
            "model; give a new folder (and --model it), or add --overwrite-bundled to mean it"
        )


def cmd_prepare(args) -> int:
    from model.training.data import prepare

    cfg = _config(args)
    out = prepare(cfg, out=Path(args.output) if args.output else None)
    print(f"wrote {out}")
    return 0


def cmd_train(args) -> int:
    from model.training.data import load, prepare
    from model.training.train import TrainingDiverged, train

    _log_to_stderr()
    if args.lineage:
        return _train_lineage(args)
    cfg = _config(args)
    existing = Path(cfg.run_dir) / "checkpoint.pt"
    if existing.exists() and not args.resume and not args.restart:
        print(
            f"error: {existing} exists: pass --resume to continue that run, or --restart to "
            "start afresh in its folder (its log and checkpoints are then overwritten)",
            file=sys.stderr,
        )
        return 2
    cache = _cache_path(cfg)
    if not cache.exists():
        log.info("no prepared data at %s: preparing it first", cache)
        prepare(cfg, out=cache)
    try:
        trainer = train(cfg, load(cache), resume=args.resume, progress=not args.no_progress)
    except TrainingDiverged as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"iteration {trainer.iteration}: checkpoint in {Path(cfg.run_dir) / 'checkpoint.pt'}")
    return 0


def _train_lineage(args) -> int:
    """`stylize train --lineage DIR ...`: create, continue or start the final decay of a
    lineage (model/training/lineage.py)."""
    from model.training import lineage
    from model.training.config import Config
    from model.training.data import load, prepare
    from model.training.train import TrainingDiverged

    folder = Path(args.lineage)
    created = False
    given = [f"--{n.replace('_', '-')}" for n in _RUN_ONLY if getattr(args, n, None)]
    if given:
        print(f"error: {', '.join(given)}: not for a lineage (it is set by its config.json)",
              file=sys.stderr)  # fmt: skip
        return 2
    if not (folder / "config.json").exists():
        if not args.config:
            print(f"error: {folder} holds no lineage: pass --config to start one", file=sys.stderr)
            return 2
        try:
            lineage.create(folder, Config.load(args.config))
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"new lineage in {folder}")
        created = True
    elif args.config:
        print(f"error: {folder} holds a lineage: its recipe is its config.json (drop --config)",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.start_final_decay:
        try:
            at = lineage.start_final_decay(folder, args.decay_iterations)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"final decay starts at iteration {at}")
    if args.minutes is None or args.minutes <= 0:
        return 0 if args.start_final_decay or created else _lineage_usage()
    cfg = Config.load(folder / "config.json")
    cache = _cache_path(cfg)
    if not cache.exists():
        log.info("no prepared data at %s: preparing it first", cache)
        prepare(cfg, out=cache)
    try:
        trainer = lineage.continue_lineage(
            folder,
            load(cache),
            args.minutes,
            save_every_minutes=args.save_every_minutes,
            device=args.device,
            threads=args.threads,
            snapshot_dir=Path(args.snapshots) if args.snapshots else None,
        )
    except (TrainingDiverged, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(
        f"lineage {folder}: iteration {trainer.iteration}, {trainer.windows_seen} windows; "
        f"state in {folder / 'state.npz'}"
    )
    return 0


def _lineage_usage() -> int:
    print("error: --lineage needs --minutes M (or --start-final-decay)", file=sys.stderr)
    return 2


# `stylize train` options that belong to a run folder, not to a lineage
_RUN_ONLY = ("resume", "restart", "run_dir", "iterations", "batch_size", "time_limit_minutes",
             "init_from", "compile_fk")  # fmt: skip


def cmd_lineage_export(args) -> int:
    """`stylize lineage export DIR -o RUN`: the lineage's state as a run folder."""
    from model.training import lineage
    from model.training.config import Config
    from model.training.data import load

    _log_to_stderr()
    cfg = Config.load(Path(args.lineage) / "config.json")
    out = lineage.export_run_folder(Path(args.lineage), load(_cache_path(cfg)), Path(args.output))
    checkpoint = out / "checkpoint.pt"
    print(f"wrote {checkpoint} (to ONNX: `stylize export {checkpoint} -o MODEL_DIR`)")
    return 0


def cmd_lineage_evaluate(args) -> int:
    """`stylize lineage evaluate DIR`: the fixed evaluation of a milestone (or of the current
    state), its figures appended to DIR/log.csv."""
    from model.training import lineage
    from model.training.config import Config

    _log_to_stderr()
    folder = Path(args.lineage)
    cache = _cache_path(Config.load(folder / "config.json"))
    figures = lineage.evaluate_state(
        folder,
        cache,
        Path(args.output),
        run_folder=Path(args.run) if args.run else None,
        classifier_cache=Path(args.classifiers) if args.classifiers else None,
        quick=args.quick,
    )
    print(json.dumps(figures, indent=1))
    return 0


def cmd_lineage_plot(args) -> int:
    """`stylize lineage plot DIR -o PNG`: losses and evaluation figures against windows."""
    from model.training import lineage

    print(f"wrote {lineage.plot(Path(args.lineage), Path(args.output))}")
    return 0


def cmd_lineage_status(args) -> int:
    """`stylize lineage status DIR`: where the lineage stands."""
    from model.training import lineage
    from model.training.config import Config

    folder = Path(args.lineage)
    cfg = Config.load(folder / "config.json")
    state = folder / "state.npz"
    record = lineage.read_record(state) if state.exists() else {"iteration": 0, "windows_seen": 0}
    rows = lineage.read_log(folder)
    hours = lineage.trained_seconds(folder) / 3600
    sessions = sum(r["kind"] == "start" for r in rows)
    decay = (
        f"final decay from iteration {cfg.lr_decay_from} over {cfg.lr_decay_iterations}"
        if cfg.lr_decay_from
        else "constant rate (final decay not started)"
    )
    print(f"lineage {folder}")
    print(f"  iteration {record['iteration']}, windows {record['windows_seen']:,} "
          f"({record['windows_seen'] / 12.8e6:.1%} of 12.8 M)")  # fmt: skip
    print(f"  {hours:.2f} h of training in {sessions} sessions; {decay}")
    print(f"  lr {cfg.lr * cfg.lr_scale(record['iteration']):.3g}, batch {cfg.batch_size}")
    last = next((r for r in reversed(rows) if r["kind"] == "train"), None)
    if last:
        print("  last losses: " + ", ".join(f"{k} {float(last[k]):.3f}" for k in
                                           ("total", "con", "adv", "dis")))  # fmt: skip
    evaluated = [r for r in rows if r["kind"] == "evaluation"]
    if evaluated:
        e = evaluated[-1]
        print(f"  last evaluation at {int(e['windows']):,} windows: " +
              ", ".join(f"{k} {e[k]}" for k in lineage.FIGURES if e.get(k)))  # fmt: skip
    return 0


def cmd_train_2d(args) -> int:
    _refuse_bundled_output(args.output, args.overwrite_bundled)
    data = _require_cache(Path(args.data), "--data")
    from model.runtime.inference import BUNDLED_DIR
    from model.training.data import load
    from model.training.train2d import (
        Train2dConfig,
        config_of_run,
        export_2d,
        run_record,
        train_2d,
    )

    _log_to_stderr()
    run_config = Path(args.run_dir) / "config.json"
    if not args.restart and run_config.exists():  # a resumed run keeps its own settings
        cfg = config_of_run(json.loads(run_config.read_text()))
    else:
        cfg = Train2dConfig()
    for name in (
        "iterations",
        "threads",
        "time_limit_minutes",
        "batch_size",
        "lr",
        "alpha_retrieval",
        "alpha_adain",
        "channels",
        "mirror_share",
    ):
        if getattr(args, name) is not None:
            setattr(cfg, name, getattr(args, name))
    model_dir = Path(args.model) if args.model else BUNDLED_DIR
    gen, stats2d, iteration = train_2d(
        model_dir, load(data), Path(args.run_dir), cfg, resume=not args.restart
    )
    print(f"iteration {iteration}: checkpoint in {Path(args.run_dir) / 'checkpoint.pt'}")
    if args.output:
        record = run_record(Path(args.run_dir), iteration)
        export_2d(gen, stats2d, model_dir, Path(args.output), record)
        print(f"wrote {args.output} (style_encoder_2d.onnx, stats.npz, model.json)")
    return 0


def cmd_export(args) -> int:
    if args.library:
        _require_cache(Path(args.library), "--library")
    from model.training.export import export_model

    record = export_model(Path(args.checkpoint), Path(args.output), live=args.live_weights)
    print(
        f"exported iteration {record['iteration']} ({record['weights']}) to {args.output}; "
        "max |ONNX - torch| = "
        f"{max(record['max_abs_diff_vs_torch'].values()):.2e}"
    )
    if args.library:
        from model.training.library import build_library

        lib = build_library(Path(args.output), Path(args.library))
        print(f"style library: {len(lib['styles'])} styles")
        _spread(Path(args.output), Path(args.library))
    return 0


def _spread(model_dir: Path, cache: Path) -> None:
    from model.training.library import build_spread

    spread = build_spread(model_dir, cache)
    print(f"style spread: {len(spread['styles'])} styles, {spread['scales'].shape[1]} directions")


def cmd_spread(args) -> int:
    from model.runtime.inference import BUNDLED_DIR

    cache = _require_cache(Path(args.cache), "--cache")
    _spread(Path(args.model) if args.model else BUNDLED_DIR, cache)
    return 0


def cmd_evaluate(args) -> int:
    _require_cache(Path(args.data), "--data")
    from model.training.evaluate import evaluate

    _log_to_stderr()
    if args.videos or args.detector_format:
        return _evaluate_2d(args)
    report = evaluate(
        Path(args.model) if args.model else None,
        Path(args.data),
        Path(args.output),
        run_dir=Path(args.run_dir) if args.run_dir else None,
        quick=args.quick,
        classifier_cache=Path(args.classifiers) if args.classifiers else None,
        residual=args.residual,
        smoothing=args.smoothing,
        posture=args.posture,
    )
    print(json.dumps(report["summary"], indent=1))
    if args.model_card:
        from model.runtime.inference import BUNDLED_DIR
        from model.training.export import model_card

        model_dir = Path(args.model) if args.model else BUNDLED_DIR
        notes = Path(args.notes).read_text() if args.notes else ""
        card = model_dir / "MODEL_CARD.md"
        run_log = Path(args.run_dir) / "log.csv" if args.run_dir else None
        card.write_text(model_card(model_dir, report, run_log=run_log, notes=notes))
        print(f"wrote {card}")
    return 0


def _evaluate_2d(args) -> int:
    """--videos and --detector-format: the 2D style parts alone (model/training/video_eval.py)."""
    from model.runtime.inference import Stylizer
    from model.training.data import load
    from model.training.video_eval import detector_format_report, video_report

    stylizer = Stylizer.load(Path(args.model) if args.model else None, threads=2)
    prepared = load(Path(args.data))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {}
    if args.detector_format:
        report = detector_format_report(
            stylizer,
            prepared,
            per_style=20 if args.quick else 200,
            pairs=32 if args.quick else 1000,
            classifier_iterations=40 if args.quick else 1000,
            classifier_cache=Path(args.classifiers) if args.classifiers else None,
        )
        (out / "detector_format.json").write_text(json.dumps(report, indent=1) + "\n")
        summary["retrieval_2d_detector"] = report["retrieval_2d_detector"]["accuracy"]
        summary["retrieval_2d_detector_mirrored"] = report["retrieval_2d_detector_mirrored"][
            "accuracy"
        ]
        if "style_accuracy_2d_detector" in report:
            summary["style_accuracy_2d_detector"] = report["style_accuracy_2d_detector"]["accuracy"]
        summary["median_norm_2d_over_3d"] = report["median_norm_2d"] / report["median_norm_3d"]
        from model.training.evaluate import held_out_clips
        from model.training.video_eval import rendered_leaning_walks

        upright = held_out_clips(prepared, 2, upright_walks=True)
        walks = rendered_leaning_walks(stylizer, prepared, upright, out_dir=out)
        (out / "leaning_walks.json").write_text(json.dumps(walks, indent=1) + "\n")
        summary["hunched_walk_on_video_added_lean_deg"] = walks["mean"]
    if args.videos:
        from model.training.evaluate import held_out_clips

        upright = held_out_clips(prepared, 1, upright_walks=True)
        report = video_report(
            stylizer, prepared, Path(args.videos), out, upright[0] if upright else None
        )
        summary["videos"] = {
            name: {
                k: clip.get(k)
                for k in ("frames_used", "confidence", "nearest_styles", "error")
                if k in clip
            }
            for name, clip in report["clips"].items()
        }
        summary["median_norm_video_over_3d_whole_clip"] = report.get(
            "median_norm_video_over_3d_whole_clip"
        )
    print(json.dumps(summary, indent=1))
    return 0


def _report_name(path: Path) -> str:
    """eval/bundled/report.json -> bundled; long_run/x_report_8k.json -> x_report_8k."""
    return path.parent.name if path.stem == "report" else path.stem


def cmd_compare(args) -> int:
    from model.training.compare import compare_reports

    named = []
    for name in args.reports:
        path = Path(name)
        try:
            report = json.loads(path.read_text())
            report["summary"]["values"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            print(f"error: {path} is not a report of stylize evaluate ({err})", file=sys.stderr)
            return 2
        named.append((_report_name(path), report))
    print(compare_reports(named))
    return 0


def register_data_and_train(subparsers) -> None:
    data = subparsers.add_parser("data", help="prepare the training data (Bandai Namco)")
    data_sub = data.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    prep = data_sub.add_parser(
        "prepare", help="read both archives, split by take, window, normalise, cache (npz)"
    )
    prep.add_argument("--config", help="JSON config file (fields of model.training.config.Config)")
    prep.add_argument("--output", help="cache file (default cache/bandai.npz)")
    prep.set_defaults(func=cmd_prepare)
    spread = data_sub.add_parser(
        "spread",
        help="record each library style's spread of training-window codes "
        "(style_spread.npz, for variations) with the model's ONNX style encoder",
    )
    spread.add_argument("--cache", default="cache/bandai.npz", help="prepared data cache")
    spread.add_argument("--model", help="model folder (default: the bundled model)")
    spread.set_defaults(func=cmd_spread)

    tr = subparsers.add_parser(
        "train",
        help="train the style transfer network (PyTorch)",
        epilog="""examples:
  stylize train                                        # prepares cache/bandai.npz if missing
  stylize train --run-dir runs/mine --iterations 20000 --batch-size 32
  stylize train --resume --run-dir runs/mine           # continue from its checkpoint.pt
  stylize train --lineage model/lineage/other-take-tempos --minutes 150""",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    tr.add_argument("--config", help="JSON config file (fields of model.training.config.Config)")
    tr.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    tr.add_argument(
        "--restart",
        action="store_true",
        help="start afresh where RUN_DIR already holds a run (overwrites its log and checkpoints)",
    )
    tr.add_argument("--run-dir", dest="run_dir", help="run folder (default runs/default)")
    tr.add_argument("--iterations", type=int, help="override the config's iteration count")
    tr.add_argument(
        "--batch-size",
        dest="batch_size",
        type=int,
        help="windows per iteration (overrides the config's; default 32)",
    )
    tr.add_argument("--device", help="auto, cpu or cuda")
    tr.add_argument(
        "--time-limit-minutes",
        dest="time_limit_minutes",
        type=float,
        help="stop with a checkpoint after this much wall time",
    )
    tr.add_argument(
        "--init-from",
        dest="init_from",
        help="exported model folder (e.g. model/bundled) whose weights start the generator",
    )
    tr.add_argument(
        "--compile-fk",
        dest="compile_fk",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="torch.compile the forward kinematics: about 12%% more iterations/s on a CPU, "
        "after a compile of about a minute",
    )
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument(
        "--lineage",
        metavar="DIR",
        help="continue the lineage in DIR (e.g. model/lineage/other-take-tempos) instead of "
        "a run folder; with --config, start a new one there",
    )
    tr.add_argument("--minutes", type=float, help="lineage: wall-clock minutes to train")
    tr.add_argument(
        "--save-every-minutes",
        dest="save_every_minutes",
        type=float,
        default=10.0,
        help="lineage: write its state this often (default 10) and at the end",
    )
    tr.add_argument("--threads", type=int, help="lineage: torch threads (default: its config's)")
    tr.add_argument(
        "--start-final-decay",
        dest="start_final_decay",
        action="store_true",
        help="lineage: start its final learning-rate decay at its current iteration",
    )
    tr.add_argument(
        "--decay-iterations",
        dest="decay_iterations",
        type=int,
        help="lineage: the final decay's length in iterations (default: its config's)",
    )
    tr.add_argument(
        "--snapshots",
        metavar="DIR",
        help="lineage: write a run folder of every milestone's state under DIR",
    )
    tr.set_defaults(func=cmd_train)

    lin = subparsers.add_parser("lineage", help="inspect or export a training lineage")
    lin_sub = lin.add_subparsers(dest="lineage_command", required=True)
    st = lin_sub.add_parser("status", help="iteration, windows, hours, last losses and figures")
    st.add_argument(
        "lineage", metavar="DIR", help="lineage folder (e.g. model/lineage/other-take-tempos)"
    )
    st.set_defaults(func=cmd_lineage_status)
    lex = lin_sub.add_parser(
        "export", help="write the lineage's state as a run folder (checkpoint.pt, model.json)"
    )
    lex.add_argument("lineage", metavar="DIR", help="lineage folder")
    lex.add_argument("-o", "--output", required=True, help="run folder to write")
    lex.set_defaults(func=cmd_lineage_export)
    lev = lin_sub.add_parser(
        "evaluate",
        help="the fixed evaluation of a milestone or of the current state, appended to log.csv",
    )
    lev.add_argument("lineage", metavar="DIR", help="lineage folder")
    lev.add_argument(
        "--run", help="a milestone's run folder (from train --snapshots); default: the state"
    )
    lev.add_argument(
        "-o", "--output", default="eval/lineage", help="work folder (export, report, figures)"
    )
    lev.add_argument("--classifiers", help="evaluation classifiers' cache file (trained if absent)")
    lev.add_argument("--quick", action="store_true", help="fewer samples, for a smoke test")
    lev.set_defaults(func=cmd_lineage_evaluate)
    lpl = lin_sub.add_parser("plot", help="losses and evaluation figures against windows seen")
    lpl.add_argument("lineage", metavar="DIR", help="lineage folder")
    lpl.add_argument("-o", "--output", required=True, help="PNG to write")
    lpl.set_defaults(func=cmd_lineage_plot)

    t2 = subparsers.add_parser(
        "train-2d",
        help="train the 2D style encoder alone on detector-format views (PyTorch)",
        description="Train E_S^2D of an exported model (fine-tuned, or new with --channels) on "
        "what a keypoint detector sees (model/training/train2d.py); resumes from "
        "RUN_DIR/checkpoint.pt, with the run's own settings, unless --restart.",
    )
    t2.add_argument("--model", help="model folder to start from (default: the bundled model)")
    t2.add_argument("--data", default="cache/bandai.npz", help="prepared data cache")
    t2.add_argument("--run-dir", dest="run_dir", default="runs/style2d", help="run folder")
    t2.add_argument(
        "-o",
        "--output",
        help="write the fine-tuned model folder here (a new folder: the bundled model's is "
        "refused without --overwrite-bundled)",
    )
    t2.add_argument(
        "--overwrite-bundled",
        dest="overwrite_bundled",
        action="store_true",
        help="let -o replace the shipped model in model/bundled",
    )
    t2.add_argument("--iterations", type=int, help="total iterations (default 30000)")
    t2.add_argument("--batch-size", dest="batch_size", type=int, help="windows per iteration")
    t2.add_argument("--threads", type=int, help="torch threads (default 2)")
    t2.add_argument("--lr", type=float, help="peak learning rate (default 3e-4, cosine decay)")
    t2.add_argument(
        "--alpha-retrieval",
        dest="alpha_retrieval",
        type=float,
        help="weight of the style retrieval loss against the joint embedding (default 1)",
    )
    t2.add_argument(
        "--alpha-adain",
        dest="alpha_adain",
        type=float,
        help="weight of the loss between the decoder's AdaIN parameters from the 2D code and "
        "from the window's 3D code (default 0: off)",
    )
    t2.add_argument(
        "--time-limit-minutes",
        dest="time_limit_minutes",
        type=float,
        help="stop with a checkpoint after this much wall time (default 60)",
    )
    t2.add_argument(
        "--channels",
        type=_widths,
        help="E_S^2D's widths, one strided conv each, the last the code size (144), e.g. "
        "192,256,144 (the bundled one's); widths other than the model's start a new E_S^2D "
        "from random weights (default: the model's, or a resumed run's)",
    )
    t2.add_argument(
        "--mirror-share",
        dest="mirror_share",
        type=float,
        help="share of views of the windows' mirror images, read as the same style (default 0.5)",
    )
    t2.add_argument("--restart", action="store_true", help="ignore an existing checkpoint")
    t2.set_defaults(func=cmd_train_2d)


def _widths(text: str) -> list[int]:
    try:
        widths = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"comma-separated integers expected, got {text!r}"
        ) from None
    if not widths or min(widths) < 1:
        raise argparse.ArgumentTypeError(f"positive widths expected, got {text!r}")
    return widths


def register_export_and_evaluate(subparsers) -> None:
    ex = subparsers.add_parser("export", help="export a training checkpoint to ONNX (torch)")
    ex.add_argument("checkpoint", help="checkpoint .pt (its folder holds model.json, stats.npz)")
    ex.add_argument("-o", "--output", required=True, help="model folder to write")
    ex.add_argument(
        "--library",
        metavar="CACHE",
        help="also build the named style library from this prepared data cache",
    )
    ex.add_argument(
        "--live-weights",
        action="store_true",
        help="export the weights as the checkpoint's last step left them, not their moving "
        "average (runs with ema_decay > 0; other runs have only the live weights)",
    )
    ex.set_defaults(func=cmd_export)

    ev = subparsers.add_parser(
        "evaluate",
        help="measure a model on the held-out takes "
        "(JSON report + PNG figures; needs the train extra)",
    )
    ev.add_argument("--model", help="model folder (default: the bundled model)")
    ev.add_argument("--data", default="cache/bandai.npz", help="prepared data cache")
    ev.add_argument("--run-dir", dest="run_dir", help="training run folder (for loss curves)")
    ev.add_argument("-o", "--output", default="eval", help="report folder (default eval/)")
    ev.add_argument("--quick", action="store_true", help="fewer samples, for a smoke test")
    ev.add_argument(
        "--residual",
        type=float,
        default=CONTENT_RESIDUAL,
        help=f"content-residual weight to measure, 0-1 (default {CONTENT_RESIDUAL}, the "
        "service's); the network alone is always measured too",
    )
    ev.add_argument(
        "--posture",
        type=float,
        help="weight of the content residual's slow part (the take's posture) to measure, "
        "0-1 (default: --residual's, as the service's keep_posture default "
        f"{CONTENT_POSTURE:g} is its residual's)",
    )
    ev.add_argument(
        "--smoothing",
        type=float,
        default=OUTPUT_SMOOTHING,
        help=f"low-pass of the decoder's output to measure, sigma in frames (default "
        f"{OUTPUT_SMOOTHING:g}, the service's); the network alone is always measured too",
    )
    ev.add_argument(
        "--classifiers",
        help="file keeping the trained style/content classifiers "
        "between runs (they do not depend on the model)",
    )
    ev.add_argument(
        "--model-card",
        dest="model_card",
        action="store_true",
        help="also write MODEL_CARD.md into the model folder from the report",
    )
    ev.add_argument("--notes", help="text file appended to the model card (limits, caveats)")
    ev.add_argument(
        "--videos",
        metavar="DIR",
        help="only read the videos / tracks JSON in DIR as the service does and write "
        "videos.json (frames used, confidence, nearest styles, code norms, halves) and "
        "video_codes_pca.png",
    )
    ev.add_argument(
        "--detector-format",
        dest="detector_format",
        action="store_true",
        help="only the 2D figures in a detector's format (held-out windows, random cameras, "
        "keypoint noise): retrieval, style accuracy, norms -> detector_format.json",
    )
    ev.set_defaults(func=cmd_evaluate)

    cmp = subparsers.add_parser(
        "compare",
        help="print reports of stylize evaluate side by side, with the held-out style "
        "accuracy's difference to the first report and its spread over held-out takes",
    )
    cmp.add_argument("reports", nargs="+", metavar="REPORT", help="report.json files")
    cmp.set_defaults(func=cmd_compare)
