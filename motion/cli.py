"""`stylize bvh ...`: inspect, convert and retarget BVH files."""

from __future__ import annotations

import argparse
from pathlib import Path

from motion import bvh, contacts, rigs, up_axis
from motion.errors import InputError
from motion.resample import resample
from motion.units import guess_units, standing_height

BVH_EXAMPLES = """examples:
  stylize bvh info data/samples/bvh/xia_neutral_16_000.bvh
  stylize bvh convert data/samples/bvh/xia_neutral_16_000.bvh --fps 30 -o walk30.bvh
  stylize bvh retarget data/samples/bvh/xia_neutral_16_000.bvh --to canonical -o canon.bvh"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bvh",
        help="inspect, convert and retarget BVH files",
        epilog=BVH_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = parser.add_subparsers(dest="bvh_command", metavar="ACTION", required=True)

    info = actions.add_parser("info", help="rig, joints, frames, fps, units, foot contacts")
    info.add_argument("file", type=Path, metavar="FILE", help="the BVH file to describe")
    info.add_argument(
        "--name-map",
        type=Path,
        metavar="JSON",
        help="JSON {canonical joint: your joint} for a rig not recognised by name",
    )
    info.add_argument(
        "--up",
        choices=("auto", "y", "z", "x"),
        default="auto",
        help="the file's up axis (default: detected from the rest pose and the motion)",
    )
    info.set_defaults(func=_info)

    convert = actions.add_parser("convert", help="read and write again, optionally resampled")
    convert.add_argument("input", type=Path, metavar="IN", help="the BVH file to read")
    convert.add_argument(
        "-o", "--output", type=Path, required=True, metavar="OUT", help="the BVH file to write"
    )
    convert.add_argument("--fps", type=float, metavar="F", help="resample to F frames per second")
    convert.set_defaults(func=_convert)

    retarget = actions.add_parser(
        "retarget", help="move the motion onto the canonical rig or onto another BVH's rig"
    )
    retarget.add_argument("input", type=Path, metavar="IN", help="the BVH file to retarget")
    retarget.add_argument(
        "--to",
        required=True,
        metavar="canonical|RIG.bvh",
        help="'canonical', or a BVH file whose rig the motion goes onto",
    )
    retarget.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT",
        help="the BVH file to write, in the target rig",
    )
    retarget.add_argument(
        "--name-map",
        type=Path,
        metavar="JSON",
        help="JSON {canonical joint: rig joint} for a rig not recognised",
    )
    retarget.set_defaults(func=_retarget)


def _name_map(args):
    if args.name_map is None:
        return None
    return rigs.load_name_map(args.name_map)


def _check_output(path: Path) -> None:
    if not path.parent.is_dir():
        raise InputError(f"output folder does not exist: {path.parent}")


def _info(args) -> int:
    original = bvh.load(args.file)
    name_map = _name_map(args)
    try:
        rig = rigs.recognise(original.skeleton, name_map)
    except InputError as exc:
        rig = f"not recognised ({exc})"
    try:
        axis = up_axis.detect(original, name_map, up_axis.parse_up(args.up))
        up = axis.describe()
        motion = up_axis.to_y_up(original, axis.axis)
    except up_axis.UpAxisError as exc:
        up, motion = f"unclear ({exc})", original
    height = standing_height(motion)
    print(f"file:          {args.file}")
    print(f"rig:           {rig}")
    print(f"joints:        {motion.skeleton.num_joints}")
    print(f"up axis:       {up}")
    print(f"frames:        {motion.num_frames}")
    print(f"fps:           {motion.fps:.6g}")
    print(f"duration:      {motion.duration:.3f} s")
    print(f"units (guess): {guess_units(height)} (body height {height:.4g})")
    print(f"contact ratio: {_contact_ratio(motion, name_map)}")
    return 0


def _contact_ratio(motion, name_map) -> str:
    """Fraction of frames each foot joint is in contact, or why it cannot be said."""
    try:
        labels = contacts.foot_contacts(motion, name_map=name_map)
    except InputError as exc:
        return f"n/a ({exc})"
    names = [rigs.CANONICAL_NAMES[j] for j in rigs.FEET]
    if len(names) != labels.shape[1]:
        names = [f"foot {i}" for i in range(labels.shape[1])]
    per_joint = ", ".join(f"{n} {r:.2f}" for n, r in zip(names, labels.mean(axis=0), strict=True))
    return f"{labels.any(axis=1).mean():.2f} of frames with a foot down ({per_joint})"


def _convert(args) -> int:
    _check_output(args.output)
    motion = bvh.load(args.input)
    if args.fps is not None:
        motion = resample(motion, args.fps)
    bvh.save(motion, args.output)
    print(f"wrote {args.output} ({motion.num_frames} frames at {motion.fps:.6g} fps)")
    return 0


def _retarget(args) -> int:
    _check_output(args.output)
    motion = bvh.load(args.input)
    name_map = _name_map(args)
    if args.to == "canonical":
        result = rigs.to_canonical(motion, name_map)
    else:
        target = Path(args.to)
        if target.suffix.lower() != ".bvh":
            raise InputError(f"--to takes 'canonical' or a .bvh file, got {args.to!r}")
        result = rigs.retarget(motion, bvh.load(target).skeleton, name_map)
    bvh.save(result, args.output)
    print(f"wrote {args.output} ({result.skeleton.num_joints} joints, {result.num_frames} frames)")
    return 0
