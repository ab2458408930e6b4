"""`stylize transfer` and `stylize style-code`: the model at inference time, through
model/pipeline.py. The training commands (data, train, export, evaluate) are in
model/training/cli.py; they import torch inside their handlers only.
"""

from __future__ import annotations

import json
from pathlib import Path

from model.training import cli as training_cli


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
        return pipeline.style_from_motion(stylizer, pipeline.load_motion(path)), {"bvh": str(path)}
    if getattr(args, "video", None):
        tracks = pipeline.track_video(args.video)
        return pipeline.style_from_tracks(stylizer, tracks), {"video": str(args.video)}
    tracks = pipeline.read_keypoints(args.tracks)
    return pipeline.style_from_tracks(stylizer, tracks), {"tracks": str(args.tracks)}


def cmd_transfer(args) -> int:
    from model import pipeline

    stylizer = _stylizer(args)
    content = pipeline.load_motion(args.content)
    style, _ = _style(stylizer, args)
    options = pipeline.TransferOptions(
        strength=args.strength,
        foot_fix=not args.no_foot_fix,
        velocity_warp=not args.no_velocity_warp,
    )
    out, info = pipeline.transfer(stylizer, content, style, options)
    pipeline.save_bvh(out, args.output)
    print(
        f"wrote {args.output}: {out.num_frames} frames at {out.fps:.3g} fps "
        f"(warp x{info['warp_factor']:.2f}, {info['timings_ms']['total']:.0f} ms)"
    )
    if args.info:
        Path(args.info).write_text(json.dumps(info, indent=1, default=float) + "\n")
    return 0


def cmd_style_code(args) -> int:
    stylizer = _stylizer(args)
    args.style_name = None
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


def register(subparsers) -> None:
    """The model's subcommands, in --help order: training first, then inference."""
    training_cli.register_data_and_train(subparsers)
    tr = subparsers.add_parser(
        "transfer",
        help="stylize a BVH motion with a style from a "
        "BVH, a video, 2D tracks or the named style library",
    )
    tr.add_argument("--content", required=True, help="content BVH (any rig motion/ maps)")
    src = tr.add_mutually_exclusive_group(required=True)
    src.add_argument("--style", help="style example BVH")
    src.add_argument("--video", help="style example video (2D keypoints via pose2d)")
    src.add_argument("--tracks", help="style example 2D tracks JSON / OpenPose folder / COCO")
    src.add_argument(
        "--style-name",
        dest="style_name",
        help="a library style, or several joined by '+' to mix them equally",
    )
    tr.add_argument(
        "--strength",
        type=float,
        default=1.0,
        help="0 keeps the content's own style, 1 the target's (default 1)",
    )
    tr.add_argument(
        "--no-foot-fix",
        dest="no_foot_fix",
        action="store_true",
        help="skip the foot-contact cleanup",
    )
    tr.add_argument(
        "--no-velocity-warp",
        dest="no_velocity_warp",
        action="store_true",
        help="skip the global velocity warp",
    )
    tr.add_argument("-o", "--output", required=True, help="output BVH (content's rig)")
    tr.add_argument("--info", help="also write the timings and factors as JSON here")
    tr.add_argument("--model", help="model folder (default: the bundled model)")
    tr.set_defaults(func=cmd_transfer)

    sc = subparsers.add_parser("style-code", help="the style code of a BVH, video or tracks")
    src = sc.add_mutually_exclusive_group(required=True)
    src.add_argument("--bvh", help="3D style example (E_S^3D)")
    src.add_argument("--video", help="video (pose2d, then E_S^2D)")
    src.add_argument("--tracks", help="2D tracks JSON / OpenPose folder / COCO (E_S^2D)")
    sc.add_argument("-o", "--output", required=True, help="code JSON")
    sc.add_argument("--model", help="model folder (default: the bundled model)")
    sc.set_defaults(func=cmd_style_code)
    training_cli.register_export_and_evaluate(subparsers)
