"""The Python API: stylize motions from a script or a notebook, as the CLI and the service do.

    from model import api

    stylizer = api.load()                          # the bundled model (once; ~1 s)
    out, info = api.stylize("walk.bvh", "proud", stylizer=stylizer, strength=0.8)
    api.save(out, "walk_proud.glb", up=info["up_axis"])

`stylize` takes the content as a path or a Motion and the style as a library name
('proud', or 'proud+sad' to mix), a style BVH path, a video path or a pipeline.Style; the
keyword options are model.options.TransferOptions' (the CLI's and the API's, with the same
checks). It returns the stylized Motion in the content's rig, up axis and frame time, and
the info dict (timings, up axis, frame range, warp factor). docs/python-api.md has more.
"""

from __future__ import annotations

from pathlib import Path

from model import pipeline
from model.options import TransferOptions, build
from model.runtime.inference import Stylizer
from motion.skeleton import Motion

__all__ = ["Motion", "Stylizer", "TransferOptions", "load", "save", "style_of", "stylize"]

VIDEO_SUFFIXES = {".mp4", ".mov", ".avi", ".webm", ".mkv"}


def load(model_dir: str | Path | None = None) -> Stylizer:
    """The model (default: the bundled one), ready for many transfers."""
    return Stylizer.load(model_dir)


def style_of(stylizer: Stylizer, style: str | Path | pipeline.Style) -> pipeline.Style:
    """A Style from a library name ('a+b' mixes equally), a BVH or video path, or a Style."""
    if isinstance(style, pipeline.Style):
        return style
    path = Path(style)
    if path.suffix.lower() == ".bvh":
        return pipeline.style_from_motion(stylizer, pipeline.load_motion(path))
    if path.suffix.lower() in VIDEO_SUFFIXES:
        tracks, cuts = pipeline.track_video_and_cuts(path)
        return pipeline.style_from_tracks(stylizer, tracks, cuts)
    names = [n.strip() for n in str(style).split("+")]
    parts = [pipeline.library_style(stylizer, n) for n in names]
    return pipeline.mix_styles(stylizer, parts, [1.0] * len(parts))


def stylize(
    content: str | Path | Motion,
    style: str | Path | pipeline.Style,
    *,
    stylizer: Stylizer | None = None,
    **options,
) -> tuple[Motion, dict]:
    """The content in the style; options as TransferOptions (strength, keep_posture,
    foot_fix, velocity_warp, in_place, start, end, up, name_map). Bad input raises
    InputError."""
    stylizer = stylizer or load()
    settings = build(**options)
    motion = content if isinstance(content, Motion) else pipeline.load_motion(Path(content))
    return pipeline.transfer(stylizer, motion, style_of(stylizer, style), settings)


def save(motion: Motion, path: str | Path, up: str | None = None) -> None:
    """Write BVH, .glb or .gltf by the suffix (up: the motion's up axis, for glTF)."""
    path = Path(path)
    path.write_bytes(pipeline.output_bytes(motion, pipeline.format_for(str(path)), up))
