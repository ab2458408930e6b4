"""`stylize pose2d VIDEO -o tracks.json [--preview preview.mp4]`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pose2d.blazepose import DEFAULT_VARIANT, VARIANTS
from pose2d.video import DEFAULT_MAX_SECONDS, DEFAULT_MAX_SIDE


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "pose2d",
        help="2D joint tracks of the person in a video (or from OpenPose / COCO keypoints)",
        description="Track the main person in VIDEO with the bundled BlazePose model and write "
        "one entry per frame as JSON. With --keypoints, VIDEO is an OpenPose BODY_25 folder or "
        "zip, or a COCO-17 keypoint JSON, converted to the same format.",
    )
    parser.add_argument(
        "video", type=Path, metavar="VIDEO", help="the video (or, with --keypoints, the keypoints)"
    )
    parser.add_argument("-o", "--output", type=Path, required=True, help="tracks JSON to write")
    parser.add_argument("--preview", type=Path, help="also write an mp4 with the skeleton drawn")
    parser.add_argument(
        "--variant",
        choices=VARIANTS,
        default=DEFAULT_VARIANT,
        help="BlazePose model: full_int8 (8-bit, the fastest at full's accuracy), full (full "
        f"precision) or lite; default {DEFAULT_VARIANT} (full_int8 where this CPU computes "
        "8-bit products exactly, i.e. has VNNI, else full)",
    )
    parser.add_argument(
        "--smoothing",
        choices=["gaussian", "one_euro", "none"],
        default="gaussian",
        help="filter over time on the keypoints: gaussian (default; looks ahead and back), "
        "one_euro (causal, as a live tracker would) or none",
    )
    parser.add_argument(
        "--max-seconds",
        type=float,
        default=DEFAULT_MAX_SECONDS,
        metavar="S",
        help=f"refuse a video longer than S seconds (default {DEFAULT_MAX_SECONDS:g})",
    )
    parser.add_argument(
        "--max-side",
        type=int,
        default=DEFAULT_MAX_SIDE,
        help="largest accepted frame side in pixels",
    )
    parser.add_argument(
        "--keyframe-every",
        type=int,
        metavar="N",
        help="run the keypoint model on every N-th frame while the person is tracked and "
        "interpolate the frames between (1-5; 1: every frame; default: about 12 a second, "
        "2 at 24-30 fps)",
    )
    parser.add_argument(
        "--keypoints", action="store_true", help="VIDEO is OpenPose / COCO keypoints, not a video"
    )
    parser.add_argument(
        "--fps", type=float, default=30.0, help="frame rate of --keypoints input (default 30)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pose2d.importers import read_keypoints
    from pose2d.preview import write_preview
    from pose2d.tracking import MAX_KEYFRAME_EVERY, track_video

    if args.keyframe_every is not None:
        if args.keypoints:
            print("--keyframe-every goes with a video, not --keypoints", file=sys.stderr)
            return 2
        if not 1 <= args.keyframe_every <= MAX_KEYFRAME_EVERY:
            print(
                f"--keyframe-every must be 1-{MAX_KEYFRAME_EVERY}, got {args.keyframe_every}",
                file=sys.stderr,
            )
            return 2
    if args.keypoints:
        tracks = read_keypoints(args.video, fps=args.fps)
    else:
        tracks = track_video(
            args.video,
            variant=args.variant,
            smoothing=args.smoothing,
            max_seconds=args.max_seconds,
            max_side=args.max_side,
            keyframe_every=args.keyframe_every,
        )
    tracks.save(args.output)
    found = int(tracks.person_found.sum())
    print(
        f"{args.output}: {len(tracks)} frames at {tracks.fps:.3f} fps, person in {found}",
        file=sys.stderr,
    )
    if args.preview:
        if args.keypoints:
            print("--preview needs a video; skipped for --keypoints input", file=sys.stderr)
        else:
            write_preview(args.video, tracks, args.preview, max_seconds=args.max_seconds)
            print(f"{args.preview}: preview written", file=sys.stderr)
    return 0
