"""What a user sees: whole clips through the whole transfer, judged as an animator would.

Part 6 of `stylize evaluate`. Where items 1-5 look at 32-frame windows of the network alone,
this runs `Stylizer.transfer` (resampling, retargeting, foot cleanup; no velocity warp, so
durations match) on whole clips and reports, with the figures of motion.metrics (the same
as data/tools/motion_metrics.py):

- smoothness: HF share and mean acceleration of outputs against the real clips they came
  from (ratios: 1 means as smooth as real mocap);
- posture: spine lean of outputs per target style, the lean a style adds to upright walks
  (held-out `walk*_normal` takes), and what strength 0 keeps (lean change, MPJPE in H);
- the same on the Xia samples in data/samples (a dataset and rig the model never saw);
- filmstrips (content above, output below, side view, 8 frames) of a few pairs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motion import metrics as M
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

# Library styles that should bend an upright walk forward (paper fig. 1: old, sad, tired).
LEANING_STYLES = ("elderly", "sad", "exhausted")
FILMSTRIP_FRAMES = 8


def transfer(
    stylizer,
    content: Motion,
    style: str,
    strength: float = 1.0,
    **decoding: float,
) -> Motion:
    """decoding: Stylizer.transfer's residual, posture and smoothing (its defaults where
    not given)."""
    out, _ = stylizer.transfer(
        content, stylizer.library_code(style), strength=strength, velocity_warp=False, **decoding
    )
    return out


def clip_rows(stylizer, clips: list[tuple[str, Motion]], styles, **decoding: float) -> list[dict]:
    """One row per (clip, target style) and one at strength 0 per clip."""
    rows = []
    for name, content in clips:
        before = M.figures(content)
        for style in [*styles, None]:
            out = transfer(
                stylizer,
                content,
                style or styles[0],
                strength=0.0 if style is None else 1.0,
                **decoding,
            )
            after = M.figures(out)
            rows.append(
                {
                    "clip": name,
                    "style": style,
                    "strength": 0.0 if style is None else 1.0,
                    "content": before.as_dict(),
                    "output": after.as_dict(),
                    "added_lean_deg": after.lean_deg - before.lean_deg,
                    "mpjpe_h": M.mpjpe(content, out),
                }
            )
    return rows


def _mean(xs: list) -> float | None:
    return float(np.mean(xs)) if len(xs) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a / max(b, 1e-12)


def summarise(rows: list[dict]) -> dict:
    """Means over rows of clip_rows: outputs against their inputs, lean per target style,
    what strength 0 keeps. Figures without rows are None."""
    styled = [r for r in rows if r["strength"] == 1.0]
    kept = [r for r in rows if r["strength"] == 0.0]
    hf_out, hf_in = (
        _mean([r["output"]["hf"] for r in styled]),
        _mean([r["content"]["hf"] for r in styled]),
    )
    acc_out, acc_in = (
        _mean([r["output"]["accel"] for r in styled]),
        _mean([r["content"]["accel"] for r in styled]),
    )
    per_style = {}
    for style in sorted({r["style"] for r in styled}):
        sel = [r for r in styled if r["style"] == style]
        per_style[style] = {
            "lean_deg": _mean([r["output"]["lean_deg"] for r in sel]),
            "added_lean_deg": _mean([r["added_lean_deg"] for r in sel]),
        }
    return {
        "hf_outputs": hf_out,
        "hf_inputs": hf_in,
        "hf_ratio": _ratio(hf_out, hf_in),
        "accel_outputs": acc_out,
        "accel_inputs": acc_in,
        "accel_ratio": _ratio(acc_out, acc_in),
        "lean_per_target_style": per_style,
        "strength_0_lean_change_deg": _mean([abs(r["added_lean_deg"]) for r in kept]),
        "strength_0_lean_change_deg_max": max(
            (abs(r["added_lean_deg"]) for r in kept), default=None
        ),
        "strength_0_mpjpe_h": _mean([r["mpjpe_h"] for r in kept]),
        "strength_0_mpjpe_h_max": max((r["mpjpe_h"] for r in kept), default=None),
        "pairs": len(styled),
        "clips": len(kept),
    }


def training_walk_leans(prepared) -> dict:
    """What the data can give: per style, the mean lean of its training walks (all clips
    whose content starts with "walk", both datasets pooled by frames, as the library code
    pools windows) minus that of the normal walks; and the same per dataset. A faithful
    model adds about this much to an upright walk, so it bounds the "added lean" figure."""
    names = prepared.meta["joints"]
    sums: dict[tuple[str, str], list[float]] = {}
    start = 0
    for clip in prepared.meta["clips"]:
        n = clip["frames"]
        frames = slice(start, start + n)
        start += n
        if not clip["content"].startswith("walk"):
            continue
        lean = M.figures_of_local(
            M.local_positions(prepared.positions[frames], names, prepared.meta["fps"]), names
        ).lean_deg
        for key in ((clip["style"], "all"), (clip["style"], clip["dataset"])):
            total = sums.setdefault(key, [0.0, 0.0])
            total[0] += lean * n
            total[1] += n
    mean = {k: v[0] / v[1] for k, v in sums.items()}
    out: dict = {}
    for (style, dataset), lean in sorted(mean.items()):
        normal = mean.get(("normal", dataset))
        if normal is not None and style != "normal":
            out.setdefault(style, {})[dataset] = lean - normal
    return out


def evaluate_user_view(
    stylizer,
    held_out: list[tuple[str, Motion]],
    xia: list[tuple[str, Motion]],
    out_dir: Path,
    decoding: dict[str, float],
    styles_per_clip: int = 3,
    seed: int = 0,
) -> dict:
    """The report's part 6 (see the module docstring); filmstrips go to out_dir. decoding:
    Stylizer.transfer's residual, posture and smoothing."""
    rng = np.random.default_rng(seed)
    library = list(stylizer.styles)
    upright = [(n, m) for n, m in held_out if "walk" in n and n.split("_")[-2] == "normal"]
    others = [(n, m) for n, m in held_out if all(n != u for u, _ in upright)]

    def some_styles():
        return list(rng.choice(library, size=min(styles_per_clip, len(library)), replace=False))

    rows = []
    for name, m in others:
        rows += clip_rows(stylizer, [(name, m)], some_styles(), **decoding)
    leaning = [s for s in LEANING_STYLES if s in library]
    upright_rows = clip_rows(stylizer, upright, leaning, **decoding) if leaning else []
    xia_rows = clip_rows(stylizer, xia, leaning or library[:3], **decoding)
    report = {
        **decoding,
        "held_out": summarise(rows + upright_rows),
        "upright_walks": summarise(upright_rows) if upright_rows else None,
        "upright_walk_clips": [n for n, _ in upright],
        "xia_samples": summarise(xia_rows),
        "xia_rows": xia_rows,
        "stages": [
            row
            for name, m in xia
            for strength, style in ((0.0, "sad"), (1.0, "sad"))
            if style in library
            for row in stage_rows(stylizer, name, m, style, strength, **decoding)
        ],
    }
    strips = []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pairs = [(upright[0] if upright else held_out[0], leaning[0] if leaning else library[0])]
    pairs += [(clip, "sad" if "sad" in library else library[0]) for clip in xia[:3]]
    for (name, content), style in pairs:
        path = out_dir / f"filmstrip_{name}_{style}.png"
        output = transfer(stylizer, content, style, **decoding)
        filmstrip(content, output, path, f"{name} -> {style}")
        curves(content, output, out_dir / f"curves_{name}_{style}.png", f"{name} -> {style}")
        strips.append(path.name)
    report["filmstrips"] = strips
    return report


# Points of the spine, by canonical role, whose lean over the hips the stage table reports on
# every rig alike. The metric's "neck" is not one anatomical point: the CMU rig's `Neck` sits
# at the base of its chest (at Spine1, zero offset), the Bandai rig's at the top of it, so
# a stage that changes rigs changes what the metric measures (model/README.md).
SPINE_ROLES = ("Chest", "Neck", "Head")


def role_leans(motion: Motion) -> dict[str, float]:
    """Mean forward lean (degrees) of each SPINE_ROLES joint over the hips, joints found by
    the rig registry, positions as motion.metrics analyses them (30 fps, facing +Z)."""
    from motion.rigs.registry import joint_map

    roles = joint_map(motion.skeleton)
    loc = M.motion_local(motion)
    return {role: M.lean_deg(loc, roles[role], roles["Hips"]) for role in SPINE_ROLES}


def stage_rows(
    stylizer,
    name: str,
    content: Motion,
    style: str,
    strength: float,
    **decoding: float,
) -> list[dict]:
    """Smoothness and posture after each step of one transfer (model/README.md's table):
    the content, on the canonical rig at 30 fps, the network's output, the foot cleanup,
    the retargeting back and the resampling to the content's rate. HF at 30 fps (the shared
    script's) and at the stage's own rate (where an upsampling kink shows)."""
    stages: dict[str, Motion] = {}
    out, _ = stylizer.transfer(
        content,
        stylizer.library_code(style),
        strength=strength,
        velocity_warp=False,
        stages=stages,
        **decoding,
    )
    canon = stylizer.canonical(content)
    steps = [("content", content), ("canonical_30fps", canon), *stages.items(), ("resample", out)]
    rows = []
    for stage, motion in steps:
        at_30, native = M.figures(motion), M.figures(motion, rate=motion.fps)
        same_rig = motion.skeleton.names == content.skeleton.names
        rows.append(
            {
                "clip": name,
                "style": style,
                "strength": strength,
                "stage": stage,
                "fps": round(motion.fps, 3),
                "hf": at_30.hf,
                "hf_native": native.hf,
                "accel": at_30.accel,
                "lean_deg": at_30.lean_deg,
                "lean_by_role_deg": role_leans(motion),
                "mpjpe_h": M.mpjpe(content if same_rig else canon, motion),
            }
        )
    return rows


# --- filmstrips -------------------------------------------------------------------------------


def _side_view(motion: Motion) -> np.ndarray:
    """(T, J, 2) positions seen from the character's right: (forward, up), facing +Z."""
    positions, _ = forward_kinematics(motion)
    loc = M.local_positions(positions, motion.skeleton.names, motion.fps, rate=motion.fps)
    return loc[..., [2, 1]]


# Joints whose curves show jitter best (hands and feet move most; the head carries the lean).
CURVE_ROLES = ("Hand_R", "Foot_L", "Head")


def curves(content: Motion, output: Motion, path: Path, title: str) -> None:
    """PNG: for CURVE_ROLES, forward and up position (root-relative, body heights, 30 fps)
    and the speed of the content and the output over time: where a filmstrip hides jitter,
    a kinked or stepwise curve shows it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motion.rigs.registry import joint_map

    fig, axes = plt.subplots(3, len(CURVE_ROLES), figsize=(4.2 * len(CURVE_ROLES), 7.5))
    for motion, label, color in ((content, "content", "tab:blue"), (output, "output", "tab:red")):
        loc = M.motion_local(motion)
        t = np.arange(len(loc)) / M.FPS
        roles = joint_map(motion.skeleton)
        for col, role in enumerate(CURVE_ROLES):
            p = loc[:, roles[role]]
            speed = np.linalg.norm(np.gradient(p, axis=0), axis=-1) * M.FPS
            for row, (y, what) in enumerate(
                ((p[:, 2], "forward (H)"), (p[:, 1], "up (H)"), (speed, "speed (H/s)"))
            ):
                ax = axes[row, col]
                ax.plot(t, y, color=color, lw=1.2, label=label)
                ax.set_ylabel(what)
                if row == 0:
                    ax.set_title(role)
                if row == 2:
                    ax.set_xlabel("s")
    axes[0, 0].legend()
    fig.suptitle(f"{title}: curves at 30 fps (kinks and steps are jitter)")
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def filmstrip(content: Motion, output: Motion, path: Path, title: str) -> None:
    """PNG: FILMSTRIP_FRAMES frames of the content (top) and the output (bottom), side view,
    same frames in time, root-relative, facing right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = [_side_view(content), _side_view(output)]
    n = min(len(v) for v in views)
    frames = np.linspace(0, n - 1, FILMSTRIP_FRAMES).round().astype(int)
    fig, axes = plt.subplots(2, FILMSTRIP_FRAMES, figsize=(2 * FILMSTRIP_FRAMES, 4.6))
    for row, (view, motion, label) in enumerate(
        zip(views, (content, output), ("content", "output"), strict=True)
    ):
        parents = motion.skeleton.parents
        lean = M.figures(motion).lean_deg
        for col, f in enumerate(frames):
            ax = axes[row, col]
            for j, p in enumerate(parents):
                if p >= 0:
                    ax.plot(
                        view[f, [p, j], 0],
                        view[f, [p, j], 1],
                        "-",
                        color="tab:blue" if row == 0 else "tab:red",
                        lw=2,
                    )
            ax.set_xlim(-0.55, 0.55)
            ax.set_ylim(-0.62, 0.48)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if col == 0:
                ax.set_ylabel(f"{label}\nlean {lean:.0f} deg")
            if row == 0:
                ax.set_title(f"{f / motion.fps:.2f} s", fontsize=8)
    fig.suptitle(f"{title} (side view, facing right)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
