"""`stylize transfer` and `stylize style-code`: the model at inference time, through
model/pipeline.py. The training commands (data, train, export, evaluate) are in
model/training/cli.py; they import torch inside their handlers only.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

from model.training import cli as training_cli


def _stderr_is_tty() -> bool:
    return sys.stderr.isatty()


class Stages:
    """One line on stderr as each stage of a long command starts, with the seconds since
    the command began ("stylize: 2.4 s: transferring"): by default only where stderr is a
    terminal; --progress / --no-progress force it on or off."""

    def __init__(self, args) -> None:
        wanted = getattr(args, "progress", None)
        self.enabled = _stderr_is_tty() if wanted is None else wanted
        self.began = time.perf_counter()

    def __call__(self, what: str) -> None:
        if self.enabled:
            elapsed = time.perf_counter() - self.began
            print(f"stylize: {elapsed:.1f} s: {what}", file=sys.stderr, flush=True)


def _style_stage(args) -> str:
    if getattr(args, "video", None):
        return "tracking the person in the style video"
    if getattr(args, "tracks", None):
        return "reading the style's 2D tracks"
    if getattr(args, "timeline", None):
        return "reading the timeline's styles"
    return "reading the style"


def _stylizer(args):
    # Imported here, not at the top: `stylize --help` should not load onnxruntime and OpenCV.
    from model.runtime.inference import Stylizer

    return Stylizer.load(args.model)


def _style(stylizer, args) -> tuple:
    """(pipeline.Style, description) from whichever style option was given."""
    from model import pipeline

    if args.style_name:
        names = [n.strip() for n in args.style_name.split("+")]
        styles = [pipeline.library_style(stylizer, n) for n in names]
        return pipeline.mix_styles(stylizer, styles, [1.0] * len(styles)), {
            "style_name": args.style_name
        }
    if getattr(args, "style", None) or getattr(args, "bvh", None):
        path = args.style if getattr(args, "style", None) else args.bvh
        # style-code's --name-map and --up are the BVH's; transfer's are the content's.
        name_map = up = None
        if getattr(args, "bvh", None):
            options = _options(args)
            name_map, up = options.name_map, options.up_axis
        motion = pipeline.load_motion(path)
        return pipeline.style_from_motion(stylizer, motion, name_map, up), {"bvh": str(path)}
    if getattr(args, "timeline", None):
        return _timeline(stylizer, args.timeline), {"timeline": str(args.timeline)}
    start, end = args.style_start, args.style_end
    if getattr(args, "video", None):
        whole, all_cuts = pipeline.track_video_and_cuts(args.video)
        tracks, used = pipeline.clip_tracks(whole, start, end, "video")
        cuts = pipeline.cuts_within(all_cuts, *used)
        source = {"video": str(args.video)}
    else:
        tracks, used = pipeline.clip_tracks(
            pipeline.read_keypoints(args.tracks, args.fps), start, end, "tracks"
        )
        cuts, source = None, {"tracks": str(args.tracks)}
    style = pipeline.style_from_tracks(stylizer, tracks, cuts)
    assert style.frame_range is not None  # style_from_tracks sets it
    first, stop = (used[0] + f for f in style.frame_range)
    print(
        f"style frames {first}-{stop} of {used[0]}-{used[1]} at {tracks.fps:.5g} fps, "
        f"confidence {style.confidence:.2f}",
        file=sys.stderr,
    )
    return style, {**source, "frame_range": [first, stop], "confidence": style.confidence}


def _timeline(stylizer, path: str) -> list:
    """The --timeline file's segments (model/options.py TimelineEntry), styles resolved."""
    import numpy as np

    from model import pipeline
    from model.options import OptionsError, parse_timeline

    entries = parse_timeline(_read_text(path, "--timeline"), field="--timeline")
    out = []
    for k, entry in enumerate(entries):
        if entry.style_code_id:
            raise OptionsError(
                f"--timeline: segment {k}: style_code_id names a code stored by the service; "
                "here give a library 'style', a 'mix' of library styles or the 'code' itself"
            )
        if entry.style:
            style = pipeline.library_style(stylizer, entry.style)
        elif entry.mix:
            names = list(entry.mix)
            style = pipeline.mix_styles(
                stylizer,
                [pipeline.library_style(stylizer, n) for n in names],
                [entry.mix[n] for n in names],
            )
        else:
            style = pipeline.Style(np.asarray(entry.code, dtype=np.float32), None)
        out.append(pipeline.TimedStyle(entry.start, style, entry.blend))
    return out


TRANSFER_EXAMPLES = """examples:
  stylize transfer --content data/samples/bvh/xia_neutral_16_000.bvh --style-name proud -o proud.bvh
  stylize transfer --content walk.bvh --video data/samples/video/27_Tennage_Hooligan.mp4 -o out.glb
  stylize transfer --content walk.bvh --style-name elderly --strength 0.8 --end 4 -o old.bvh
  stylize transfer --content 'takes/*.bvh' --style-name sad -o sad/        # batch: -o is a folder
  stylize transfer --content - --style-name proud -o - < walk.bvh > proud.bvh
"""

STYLE_CODE_EXAMPLES = """examples:
  stylize style-code --video data/samples/video/27_Tennage_Hooligan.mp4 -o code.json
  stylize style-code --tracks data/samples/openpose/27 --fps 23.976 -o code.json
  stylize style-code --bvh data/samples/bvh/xia_old_13_000.bvh -o old.json"""

EXIT_CODES = """exit codes:
  0  done (batch: every file)
  1  batch mode: some files failed (the summary table says which and why)
  2  bad input or options (the message says which); argparse's usage errors too
  130 interrupted"""


def _options(args):
    """The shared TransferOptions (model/options.py) from the flags: the API checks the same."""
    from model.options import build

    name_map = None
    if getattr(args, "name_map", None):
        name_map = _read_text(args.name_map, "--name-map")
    return build(
        strength=getattr(args, "strength", None),
        keep_posture=getattr(args, "keep_posture", None),
        foot_fix=not getattr(args, "no_foot_fix", False),
        velocity_warp=getattr(args, "velocity_warp", False),
        in_place=getattr(args, "in_place", False),
        start=getattr(args, "start", None),
        end=getattr(args, "end", None),
        up=getattr(args, "up", None),
        name_map=name_map,
    )


def _read_text(path: str, flag: str) -> str:
    from motion.errors import InputError

    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{flag}: cannot read {path}: {exc}") from exc


def _read_content(source: str):
    from model import pipeline

    if source == "-":
        return pipeline.read_motion(sys.stdin.buffer.read())
    return pipeline.load_motion(Path(source))


def _content_files(pattern: str) -> list[Path] | None:
    """The BVH files of a batch (a folder or a glob), or None for one file or stdin."""
    path = Path(pattern)
    if pattern == "-" or (path.is_file() and not glob.has_magic(pattern)):
        return None
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".bvh")
    else:
        files = sorted(Path(p) for p in glob.glob(pattern) if Path(p).is_file())
        if not files and not glob.has_magic(pattern):
            return None  # a missing single file: the reader says so
    from motion.errors import InputError

    if not files:
        raise InputError(f"--content: no .bvh files in {pattern}")
    return files


def _warn_end(content, options, name: str | None = None) -> None:
    """--end past the content's end: say so on stderr (the transfer goes on to its end)."""
    from model import pipeline

    note = pipeline.end_note(content, options.end)
    if note:
        print(f"stylize: warning: {name + ': ' if name else ''}--{note}", file=sys.stderr)


def _format(args, output: str) -> str:
    from model import pipeline

    if args.format:
        return args.format
    return pipeline.format_for(output)


def cmd_transfer(args) -> int:
    from model import pipeline
    from model.runtime.variations import MAX_SEED
    from motion.errors import InputError

    options = _options(args)  # bad options fail before the model loads
    if args.variations is None and args.extend is None:
        given = {
            "--seed": args.seed,
            "--variation-spread": args.variation_spread,
            "--variation-timing": args.variation_timing,
            "--variation-noise": args.variation_noise,
        }
        for flag, value in given.items():
            if value is not None:
                raise InputError(f"{flag} goes with --variations or --extend")
    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise InputError(f"--seed must be 0-{MAX_SEED}, got {args.seed}")
    files = _content_files(args.content)
    if files is not None:
        if args.variations is not None or args.extend is not None:
            raise InputError("--variations and --extend take one --content file, not a batch")
        return _batch(args, options, files)
    if args.variations is not None:
        return _variations(args, options)
    fmt = _format(args, args.output)
    stage = Stages(args)
    stage("loading the model")
    stylizer = _stylizer(args)
    stage(_style_stage(args))
    style, _ = _style(stylizer, args)
    stage("reading the content")
    content = _read_content(args.content)
    _warn_end(content, options)
    stage(f"transferring {content.num_frames} frames")
    if args.extend is not None:
        if not isinstance(style, pipeline.Style):
            raise InputError("--extend prolongs the content in one style, not a --timeline")
        spread = 1.0 if args.variation_spread is None else args.variation_spread
        out, info = pipeline.extended(
            stylizer,
            content,
            style,
            options,
            seconds=args.extend,
            seed=args.seed or 0,
            amount=spread,
            timing=1.0 if args.variation_timing is None else args.variation_timing,
            noise=_noise(args),
        )
    else:
        out, info = pipeline.transfer(stylizer, content, style, options)
    stage(f"writing {'stdout' if args.output == '-' else args.output}")
    data = pipeline.output_bytes(out, fmt, info["up_axis"])
    if args.output == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        target = Path(args.output)
        if not target.parent.is_dir():
            raise InputError(f"-o: the folder {target.parent} does not exist")
        target.write_bytes(data)
    print(
        f"wrote {args.output} ({fmt}): {out.num_frames} frames at {out.fps:.3g} fps, "
        f"up {info['up_axis']} (warp x{info['warp_factor']:.2f}, "
        f"{info['timings_ms']['total']:.0f} ms)",
        file=sys.stderr if args.output == "-" else sys.stdout,
    )
    if args.info:
        Path(args.info).write_text(json.dumps(info, indent=1, default=float) + "\n")
    return 0


def _noise(args) -> float:
    from model.runtime.variations import DEFAULT_NOISE

    return DEFAULT_NOISE if args.variation_noise is None else args.variation_noise


def _variations(args, options) -> int:
    """--variations N: N performances of the content in the style, into the folder -o
    (variation_01.bvh, ...); the same --seed writes the same files."""
    from model import pipeline
    from motion.errors import InputError

    if args.timeline or args.extend is not None:
        raise InputError("--variations go with one style: not with --timeline or --extend")
    outdir = Path(args.output)
    if args.output == "-" or (outdir.exists() and not outdir.is_dir()):
        raise InputError("-o: --variations writes into a folder; give a folder name")
    fmt = args.format or "bvh"
    stage = Stages(args)
    stage("loading the model")
    stylizer = _stylizer(args)
    stage(_style_stage(args))
    style, _ = _style(stylizer, args)
    stage("reading the content")
    content = _read_content(args.content)
    _warn_end(content, options)
    stage(f"making {args.variations} variations")
    outs = pipeline.variations(
        stylizer,
        content,
        style,
        options,
        count=args.variations,
        seed=args.seed or 0,
        amount=1.0 if args.variation_spread is None else args.variation_spread,
        timing=1.0 if args.variation_timing is None else args.variation_timing,
        noise=_noise(args),
    )
    outdir.mkdir(parents=True, exist_ok=True)
    stage(f"writing into {outdir}")
    for i, (motion, info) in enumerate(outs):
        (outdir / pipeline.variation_name(i, fmt)).write_bytes(
            pipeline.output_bytes(motion, fmt, info["up_axis"])
        )
    print(f"wrote {len(outs)} variations ({fmt}, seed {args.seed or 0}) into {outdir}")
    return 0


def _batch(args, options, files: list[Path]) -> int:
    """Every content file with the one style, into the folder -o; a progress bar on stderr
    and a summary table; a failed file is reported and the others go on."""
    from tqdm import tqdm

    from model import pipeline
    from motion.errors import InputError

    outdir = Path(args.output)
    if args.output == "-" or (outdir.exists() and not outdir.is_dir()):
        raise InputError("-o: batch mode writes into a folder; give a folder name")
    fmt = args.format or "bvh"
    outdir.mkdir(parents=True, exist_ok=True)
    stylizer = _stylizer(args)
    style, _ = _style(stylizer, args)
    rows: list[tuple[str, ...]] = []
    quiet = getattr(args, "progress", None) is False
    for path in tqdm(files, desc="transfer", unit="file", file=sys.stderr, disable=quiet):
        target = outdir / f"{path.stem}.{fmt}"
        start = time.perf_counter()
        try:
            motion = pipeline.load_motion(path)
            _warn_end(motion, options, path.name)
            out, info = pipeline.transfer(stylizer, motion, style, options)
            target.write_bytes(pipeline.output_bytes(out, fmt, info["up_axis"]))
            rows.append((path.name, "ok", f"{out.num_frames}", info["up_axis"], str(target)))
        except (InputError, OSError) as exc:
            rows.append((path.name, "failed", "-", "-", str(exc)))
        rows[-1] += (f"{time.perf_counter() - start:.1f}",)
    _table(("file", "result", "frames", "up", "output / error", "s"), rows)
    failed = sum(r[1] != "ok" for r in rows)
    print(f"{len(rows) - failed} of {len(rows)} files done", file=sys.stderr)
    return 1 if failed else 0


def _table(header: tuple, rows: list[tuple]) -> None:
    widths = [max(len(str(r[i])) for r in (header, *rows)) for i in range(len(header))]
    for row in (header, *rows):
        print("  ".join(str(v).ljust(w) for v, w in zip(row, widths, strict=True)).rstrip())


def cmd_style_code(args) -> int:
    stage = Stages(args)
    stage("loading the model")
    stylizer = _stylizer(args)
    args.style_name = None
    stage(_style_stage(args))
    style, source = _style(stylizer, args)
    nearest = stylizer.nearest_styles(style.code, k=3)
    document = {
        "source": source,
        "encoder": "E_S^3D" if "bvh" in source else "E_S^2D",
        "code": [round(float(v), 6) for v in style.code],
        "velocity": style.velocity,
        "nearest_styles": [{"style": n, "distance": round(d, 4)} for n, d in nearest],
        "model": str(stylizer.model_dir),
    }
    Path(args.output).write_text(json.dumps(document, indent=1) + "\n")
    near = ", ".join(f"{n} ({d:.2f})" for n, d in nearest)
    print(f"wrote {args.output}; nearest library styles: {near or 'none (no library)'}")
    return 0


def _progress_flag(parser) -> None:
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a line on stderr as each stage starts (model, style, transfer, writing), and "
        "batch mode's progress bar; default: stage lines only where stderr is a terminal, "
        "the batch bar always",
    )


def _video_flags(parser) -> None:
    """--fps, --style-start, --style-end: for a --video or --tracks style input."""
    parser.add_argument(
        "--fps",
        type=float,
        help="frame rate of --tracks: required for OpenPose and COCO keypoints, which do "
        "not carry one (a tracks JSON has its own)",
    )
    parser.add_argument(
        "--style-start",
        dest="style_start",
        type=float,
        metavar="SECONDS",
        help="use the --video / --tracks from this time on",
    )
    parser.add_argument(
        "--style-end",
        dest="style_end",
        type=float,
        metavar="SECONDS",
        help="use the --video / --tracks up to this time",
    )


def _rig_flags(parser, whose: str) -> None:
    parser.add_argument(
        "--name-map",
        metavar="JSON",
        help=f"JSON file {{canonical joint: joint}} for {whose} rig when its names are not "
        "recognised (either way round; applied on the way in and out)",
    )
    parser.add_argument(
        "--up",
        choices=("auto", "y", "z", "x"),
        default="auto",
        help=f"{whose} up axis (default: detected from the rest pose and the motion)",
    )


def register(subparsers) -> None:
    """The model's subcommands, in --help order: training first, then inference."""
    training_cli.register_data_and_train(subparsers)
    tr = subparsers.add_parser(
        "transfer",
        help="stylize a BVH motion with a style from a "
        "BVH, a video, 2D tracks or the named style library",
        description="Stylize a BVH motion (any up axis; the rigs motion/rigs knows, or any "
        "with --name-map) and write it in its own rig, up axis and frame rate, as BVH or "
        "glTF. --content may be a folder or a glob: batch mode, -o is then a folder.",
        epilog=TRANSFER_EXAMPLES + "\n" + EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    tr.add_argument(
        "--content",
        required=True,
        metavar="BVH|-|DIR|GLOB",
        help="content BVH; '-' reads stdin; a folder or a quoted glob runs a batch",
    )
    src = tr.add_mutually_exclusive_group(required=True)
    src.add_argument("--style", help="style example BVH")
    src.add_argument("--video", help="style example video (2D keypoints via pose2d)")
    src.add_argument("--tracks", help="style example 2D tracks JSON / OpenPose folder / COCO")
    _video_flags(tr)
    src.add_argument(
        "--style-name",
        dest="style_name",
        help="a library style, or several joined by '+' to mix them equally",
    )
    src.add_argument(
        "--timeline",
        metavar="FILE.json",
        help='styles that change over the clip: a JSON list of {"start": seconds, "style": '
        'NAME (or "mix": {NAME: weight}, or "code": [144 values]), "blend": seconds of '
        "crossfade (default 0.5)}; the first starts at 0, each lasts at least 1.07 s",
    )
    tr.add_argument(
        "--variations",
        type=int,
        metavar="N",
        help="write N (1-32) different performances in the style into the folder -o "
        "(variation_01.bvh, ...): each one's code moves through codes sampled within the "
        "style's training spread, each keeps its own time (--variation-timing) and moves "
        "a little differently from stride to stride (--variation-noise)",
    )
    tr.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="seed of --variations or --extend (same seed, same files)",
    )
    tr.add_argument(
        "--extend",
        type=float,
        metavar="S",
        help="prolong a cyclic content (a walk, a run) to S seconds: its best loop repeated, "
        "performed with a chain of variations of the style (--seed, --variation-spread, "
        "--variation-timing, --variation-noise)",
    )
    tr.add_argument(
        "--variation-spread",
        type=float,
        metavar="X",
        help="how far --variations stray, in standard deviations of the style's training "
        "windows (0-2, default 1)",
    )
    tr.add_argument(
        "--variation-timing",
        type=float,
        metavar="X",
        help="how much each of --variations keeps its own time (0-1, default 1; 0: the "
        "content's timing): a walk starts up to X strides later and continues its cycle "
        "past the end by as much; the pace drifts by up to 5%% x X; same number of frames. "
        "With --extend: the pace of the prolonged clip drifts by up to 5%% x X",
    )
    tr.add_argument(
        "--variation-noise",
        type=float,
        metavar="X",
        help="how differently each of --variations (or each repeat of --extend's loop) "
        "moves from stride to stride: a slow noise on the content code the decoder reads, "
        "X standard deviations of each of its channels over the clip (0-1, default 0.2; "
        "0: none)",
    )
    tr.add_argument(
        "--strength",
        type=float,
        default=1.0,
        help="0 keeps the content's own style, 1 the target's; above 1 exaggerates it: "
        "the style code goes on past the target's along the same line, the content's "
        "posture kept as at 1 (0-2, default 1)",
    )
    tr.add_argument(
        "--keep-posture",
        type=float,
        metavar="W",
        help="how much of the content's own posture (lean, hunch) to keep against the "
        "target style's typical one: 0 the style's, 1 the take's own (0-1, default 0.5)",
    )
    tr.add_argument(
        "--no-foot-fix",
        dest="no_foot_fix",
        action="store_true",
        help="skip the foot-contact cleanup",
    )
    warp = tr.add_mutually_exclusive_group()
    warp.add_argument(
        "--velocity-warp",
        dest="velocity_warp",
        action="store_true",
        help="retime the output by the style's global velocity (paper eq. 2, 0.5-2x); "
        "off by default: the output keeps the content's duration",
    )
    warp.add_argument(
        "--no-velocity-warp",
        dest="velocity_warp",
        action="store_false",
        help="keep the content's duration (the default; kept for older scripts)",
    )
    tr.add_argument("--in-place", action="store_true", help="remove the root's horizontal travel")
    tr.add_argument("--start", type=float, metavar="S", help="use the content from S seconds")
    tr.add_argument("--end", type=float, metavar="S", help="use the content up to S seconds")
    _rig_flags(tr, "the content's")
    tr.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT|-|DIR",
        help="output file (.bvh, .glb or .gltf); '-' writes stdout; a folder in batch mode",
    )
    tr.add_argument(
        "--format",
        choices=("bvh", "glb", "gltf"),
        help="output format (default: from -o's suffix; bvh for '-' and batches)",
    )
    tr.add_argument("--info", help="also write the timings and factors as JSON here")
    _progress_flag(tr)
    tr.add_argument("--model", help="model folder (default: the bundled model)")
    tr.set_defaults(func=cmd_transfer)

    sc = subparsers.add_parser(
        "style-code",
        help="the style code of a BVH, video or tracks",
        epilog=STYLE_CODE_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = sc.add_mutually_exclusive_group(required=True)
    src.add_argument("--bvh", help="3D style example (E_S^3D)")
    src.add_argument("--video", help="video (pose2d, then E_S^2D)")
    src.add_argument("--tracks", help="2D tracks JSON / OpenPose folder / COCO (E_S^2D)")
    _video_flags(sc)
    _rig_flags(sc, "--bvh's")
    sc.add_argument("-o", "--output", required=True, help="code JSON")
    sc.add_argument("--model", help="model folder (default: the bundled model)")
    _progress_flag(sc)
    sc.set_defaults(func=cmd_style_code)
    training_cli.register_export_and_evaluate(subparsers)
