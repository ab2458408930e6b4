"""`stylize transfer`, `stylize style-code`, `stylize export` and `stylize evaluate`.

transfer and style-code run on model/inference.py (numpy + onnxruntime); export and
evaluate need the `train` extra (torch), imported inside their handlers only.
"""

from __future__ import annotations

import json
from pathlib import Path


def _stylizer(args):
    from model.runtime.inference import Stylizer

    return Stylizer.load(args.model)


def _read_tracks(args):
    """Tracks from --video (runs pose2d) or --tracks (tracks JSON, OpenPose folder/zip, COCO)."""
    import pose2d

    if getattr(args, "video", None):
        return pose2d.track_video(args.video)
    return pose2d.read_keypoints(args.tracks)


def _style(stylizer, args) -> tuple:
    """(style code, style velocity or None, description) from whichever style option was given."""
    from motion import bvh

    if args.style_name:
        names = [n.strip() for n in args.style_name.split("+")]
        codes = [stylizer.library_code(n) for n in names]
        velocities = [stylizer.library_velocity(n) for n in names]
        code = stylizer.mix(codes, [1.0] * len(codes))
        velocity = None if None in velocities else sum(velocities) / len(velocities)
        return code, velocity, {"style_name": args.style_name}
    if getattr(args, "style", None) or getattr(args, "bvh", None):
        path = args.style if getattr(args, "style", None) else args.bvh
        motion = bvh.load(path)
        return (stylizer.style_code_from_motion(motion),
                stylizer.style_velocity_from_motion(motion), {"bvh": str(path)})
    tracks = _read_tracks(args)
    return (stylizer.style_code_from_tracks(tracks), stylizer.style_velocity_from_tracks(tracks),
            {"video" if getattr(args, "video", None) else "tracks": str(args.video or args.tracks)})


def cmd_transfer(args) -> int:
    from motion import bvh

    stylizer = _stylizer(args)
    content = bvh.load(args.content)
    code, velocity, _ = _style(stylizer, args)
    out, info = stylizer.transfer(
        content, code, strength=args.strength, foot_fix=not args.no_foot_fix,
        velocity_warp=not args.no_velocity_warp, style_velocity=velocity,
    )
    bvh.save(out, args.output)
    print(f"wrote {args.output}: {out.num_frames} frames at {out.fps:.3g} fps "
          f"(warp x{info['warp_factor']:.2f}, {info['timings_ms']['total']:.0f} ms)")
    if args.info:
        Path(args.info).write_text(json.dumps(info, indent=1, default=float) + "\n")
    return 0


def cmd_style_code(args) -> int:
    stylizer = _stylizer(args)
    args.style_name = None
    code, velocity, source = _style(stylizer, args)
    document = {
        "source": source,
        "encoder": "E_S^3D" if "bvh" in source else "E_S^2D",
        "code": [round(float(v), 6) for v in code],
        "velocity": velocity,
        "nearest_styles": [{"style": n, "distance": round(d, 4)}
                           for n, d in stylizer.nearest_styles(code, k=3)],
        "model": str(stylizer.model_dir),
    }
    Path(args.output).write_text(json.dumps(document, indent=1) + "\n")
    near = ", ".join(f"{n} ({d:.2f})" for n, d in stylizer.nearest_styles(code, k=3))
    print(f"wrote {args.output}; nearest library styles: {near or 'none (no library)'}")
    return 0


def cmd_export(args) -> int:
    from model.training.export import export_model

    record = export_model(Path(args.checkpoint), Path(args.output))
    print(f"exported iteration {record['iteration']} to {args.output}; max |ONNX - torch| = "
          f"{max(record['max_abs_diff_vs_torch'].values()):.2e}")
    if args.library:
        from model.training.library import build_library

        lib = build_library(Path(args.output), Path(args.library))
        print(f"style library: {len(lib['styles'])} styles")
    return 0


def cmd_evaluate(args) -> int:
    from model.training.evaluate import evaluate

    report = evaluate(Path(args.model) if args.model else None, Path(args.data),
                      Path(args.output), run_dir=Path(args.run_dir) if args.run_dir else None,
                      quick=args.quick,
                      classifier_cache=Path(args.classifiers) if args.classifiers else None)
    print(json.dumps(report["summary"], indent=1))
    if args.model_card:
        from model.runtime.inference import BUNDLED_DIR
        from model.training.export import model_card

        model_dir = Path(args.model) if args.model else BUNDLED_DIR
        notes = Path(args.notes).read_text() if args.notes else ""
        card = model_dir / "MODEL_CARD.md"
        card.write_text(model_card(model_dir, report, notes=notes))
        print(f"wrote {card}")
    return 0


def register(subparsers) -> None:
    tr = subparsers.add_parser("transfer", help="stylize a BVH motion with a style from a "
                               "BVH, a video, 2D tracks or the named style library")
    tr.add_argument("--content", required=True, help="content BVH (any rig motion/ maps)")
    src = tr.add_mutually_exclusive_group(required=True)
    src.add_argument("--style", help="style example BVH")
    src.add_argument("--video", help="style example video (2D keypoints via pose2d)")
    src.add_argument("--tracks", help="style example 2D tracks JSON / OpenPose folder / COCO")
    src.add_argument("--style-name", dest="style_name",
                     help="a library style, or several joined by '+' to mix them equally")
    tr.add_argument("--strength", type=float, default=1.0,
                    help="0 keeps the content's own style, 1 the target's (default 1)")
    tr.add_argument("--no-foot-fix", dest="no_foot_fix", action="store_true",
                    help="skip the foot-contact cleanup")
    tr.add_argument("--no-velocity-warp", dest="no_velocity_warp", action="store_true",
                    help="skip the global velocity warp")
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

    ex = subparsers.add_parser("export", help="export a training checkpoint to ONNX (torch)")
    ex.add_argument("checkpoint", help="checkpoint .pt (its folder holds model.json, stats.npz)")
    ex.add_argument("-o", "--output", required=True, help="model folder to write")
    ex.add_argument("--library", metavar="CACHE",
                    help="also build the named style library from this prepared data cache")
    ex.set_defaults(func=cmd_export)

    ev = subparsers.add_parser("evaluate", help="measure a model on the held-out takes "
                               "(JSON report + PNG figures; needs the train extra)")
    ev.add_argument("--model", help="model folder (default: the bundled model)")
    ev.add_argument("--data", default="cache/bandai.npz", help="prepared data cache")
    ev.add_argument("--run-dir", dest="run_dir", help="training run folder (for loss curves)")
    ev.add_argument("-o", "--output", default="eval", help="report folder (default eval/)")
    ev.add_argument("--quick", action="store_true", help="fewer samples, for a smoke test")
    ev.add_argument("--classifiers", help="file keeping the trained style/content classifiers "
                    "between runs (they do not depend on the model)")
    ev.add_argument("--model-card", dest="model_card", action="store_true",
                    help="also write MODEL_CARD.md into the model folder from the report")
    ev.add_argument("--notes", help="text file appended to the model card (limits, caveats)")
    ev.set_defaults(func=cmd_evaluate)
