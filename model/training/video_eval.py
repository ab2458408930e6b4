"""Style from 2D in a detector's format: the held-out figures and `stylize evaluate --videos`.

`detector_format_report` measures a model the way inference reads tracks, on held-out test
windows rendered as a detector sees them (model/training/detector_views.py: detector
keypoints, random perspective cameras, the measured keypoint noise, dropouts, the source
frame rate; fixed seed, so every model is judged on the same views):

- retrieval: the nearest library style of each window's 2D code is its own style;
- style accuracy of transfer outputs whose style code comes from such a view (test
  content windows of another style; the independent classifier of evaluate.py);
- distances: 2D code to its window's 3D code, and norms of both.

`video_report` reads every video (and tracks JSON) of a folder as the service does (frame
selection, robust window aggregate) and writes per clip: frames used, confidence, nearest
library styles, the code norm against the norms of held-out 3D clip codes (all of them, and
those of the nearest style's takes, since styles differ in norm), the distance
between the codes of its two halves, and a PCA plot of the video codes among the 3D codes
of the held-out takes.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from model.runtime import aggregate as agg
from model.runtime.inference import TRACKS_CLIP_STD, Stylizer

log = logging.getLogger(__name__)
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".webm", ".mkv")


def codes_from_views(stylizer: Stylizer, views: np.ndarray) -> np.ndarray:
    """E_S^2D codes (N, C) of 2D style positions (N, T, J2, 2) of detected keypoints, as
    this model's inference prepares them (Stylizer.model_2d, clipping for the first model)."""
    clip = None if stylizer.detector_format else TRACKS_CLIP_STD
    x = np.stack([stylizer.style_input_2d(stylizer.model_2d(v), clip=clip) for v in views])
    return np.concatenate(
        [
            stylizer.run("style_encoder_2d", positions2d=x[i : i + 256])
            for i in range(0, len(x), 256)
        ]
    )


def detector_format_report(
    stylizer: Stylizer,
    prepared,
    *,
    seed: int = 0,
    per_style: int = 200,
    pairs: int = 1000,
    classifier_iterations: int = 1000,
    classifier_cache: Path | None = None,
) -> dict:
    from model.training import evaluate as ev
    from model.training.detector_views import Cameras, Noise
    from model.training.train2d import Views

    w = ev.Windows(prepared, stylizer)
    styles = list(prepared.styles)
    views = Views(prepared, stylizer, Noise.load(), Cameras())
    rng = np.random.default_rng(seed)
    test_rows = np.flatnonzero(w.test)
    sample = ev._per_style_sample(w, test_rows, per_style, rng)
    view_rng = np.random.default_rng(seed + 100)
    z2 = codes_from_views(stylizer, views.render(sample, view_rng))
    z3 = ev.codes_3d(w, sample)
    lib = np.stack([stylizer.library_code(s) for s in styles])

    def retrieval(codes: np.ndarray) -> dict:  # the nearest library style is the window's own
        nearest = np.argmin(((codes[:, None] - lib[None]) ** 2).sum(-1), axis=1)
        return ev._named(ev._accuracy(nearest, w.style[sample]), styles)

    report: dict = {
        "views": "held-out test windows, detector keypoints, random perspective cameras "
        "(yaw +-90 deg), measured keypoint noise, dropouts, missing frames, 24-30 fps source",
        "retrieval_2d_detector": retrieval(z2),
        "retrieval_3d": retrieval(z3),
        "mean_distance_2d_to_3d_same_window": float(np.linalg.norm(z2 - z3, axis=1).mean()),
        "mean_distance_3d_to_other_window": float(
            np.linalg.norm(z3 - z3[rng.permutation(len(z3))], axis=1).mean()
        ),
        "median_norm_2d": float(np.median(np.linalg.norm(z2, axis=1))),
        "median_norm_3d": float(np.median(np.linalg.norm(z3, axis=1))),
    }
    # the same windows performed mirror-wise (the other handedness), seen by the same
    # cameras (the same seed): still the same style
    mirror = np.ones(len(sample), bool)
    zm = codes_from_views(
        stylizer, views.render(sample, np.random.default_rng(seed + 100), mirror=mirror)
    )
    report["retrieval_2d_detector_mirrored"] = retrieval(zm)
    report["retrieval_2d_detector_whole_takes"] = take_retrieval(stylizer, prepared)
    if pairs:
        train_rows = np.flatnonzero(~w.test)
        cap = np.random.default_rng(seed).permutation(train_rows)[:60000]
        ident = ev._cache_identity(prepared, classifier_iterations, seed, len(cap))
        clf = ev.cached_classifier(
            classifier_cache,
            f"style-{ident}",
            cap,
            w,
            w.style,
            len(styles),
            classifier_iterations,
            seed,
        )
        c_rows, s_rows = ev._pairs(w, pairs, rng, same_style=False)
        codes = codes_from_views(stylizer, views.render(s_rows, view_rng))
        target = w.style[s_rows]
        report["style_accuracy_2d_detector"] = ev._named(
            ev._accuracy(clf(ev.transfer_positions(w, c_rows, codes)), target), styles
        )
        report["style_accuracy_3d"] = ev._named(
            ev._accuracy(clf(ev.transfer_positions(w, c_rows, ev.codes_3d(w, s_rows))), target),
            styles,
        )
        report["pairs"] = int(pairs)
    return report


def take_retrieval(stylizer: Stylizer, prepared, per_style: int = 20, seed: int = 0) -> dict:
    """Nearest library style of whole held-out takes seen as video: each take rendered by
    one random camera with the measured noise (detector_views), its code read as a clip's
    code is read (Stylizer.code_2d_windows: window codes, robust confidence-weighted mean)."""
    from model.training import evaluate as ev
    from model.training.detector_views import Noise, detector_views, head_up

    rng = np.random.default_rng(seed)
    joints = tuple(prepared.meta["joints"])
    starts = prepared.clip_starts
    test = np.unique(prepared.windows[prepared.window_is_test, 0])
    styles = list(prepared.styles)
    lib = np.stack([stylizer.library_code(s) for s in styles])
    noise, scale = Noise.load(), float(stylizer.stats["pos2d_scale_reference"])
    pred, truth = [], []
    for s in range(len(styles)):
        takes = test[prepared.style_index[test] == s]
        for c in rng.permutation(takes)[:per_style]:
            f = np.arange(starts[c], starts[c + 1])
            up = head_up(prepared.features[f], prepared.parents, joints)
            view = detector_views(prepared.positions[f][None], up[None], joints, rng, noise, scale)
            code = stylizer.code_2d_windows(
                stylizer.model_2d(view[0]), np.ones(view.shape[1:3], np.float32)
            ).code
            pred.append(int(np.argmin(((lib - code) ** 2).sum(-1))))
            truth.append(s)
    return ev._named(ev._accuracy(np.array(pred), np.array(truth)), styles)


def held_out_clip_codes(stylizer: Stylizer, prepared, limit: int = 200) -> dict:
    """3D codes of held-out clips from the cache: whole clip (E_S^3D over all frames, what a
    BVH style input gets) and the robust mean of its windows (what a video gets)."""
    starts = prepared.clip_starts
    test_clips = np.unique(prepared.windows[prepared.window_is_test, 0])
    rng = np.random.default_rng(0)
    chosen = np.sort(rng.choice(test_clips, min(limit, len(test_clips)), replace=False))
    window, step = int(stylizer.description["window"]), int(stylizer.description["step"])
    whole, windowed, labels = [], [], []
    for c in chosen:
        p = prepared.positions[starts[c] : starts[c + 1]]
        if len(p) < 16:
            continue
        whole.append(stylizer.code_3d(p))
        x = stylizer.style_input_3d(p)
        first = agg.window_starts(x.shape[1], window, step)
        size = min(window, x.shape[1]) // 2 * 2
        codes = stylizer.run(
            "style_encoder_3d", positions3d=np.stack([x[:, s : s + size] for s in first])
        )
        windowed.append(agg.robust_mean(codes, np.ones(len(codes)))[0])
        labels.append(int(prepared.style_index[c]))
    return {"whole": np.stack(whole), "windows": np.stack(windowed), "labels": np.array(labels)}


def _read_style(stylizer: Stylizer, path: Path):
    from model import pipeline

    if path.suffix.lower() in VIDEO_SUFFIXES:
        tracks = pipeline.track_video(path)
        cuts = pipeline.video_cuts(path)
    else:
        tracks, cuts = pipeline.read_keypoints(path, None), None
    return tracks, pipeline.style_from_tracks(stylizer, tracks, cuts), cuts


def video_report(stylizer: Stylizer, prepared, videos: Path, out_dir: Path, content=None) -> dict:
    """content: (name, Motion) an upright walk each clip's code is applied to (added lean,
    a filmstrip per clip), or None."""
    from model import pipeline
    from motion import metrics as M
    from motion.errors import InputError

    out_dir.mkdir(parents=True, exist_ok=True)
    ref = held_out_clip_codes(stylizer, prepared)
    norms_whole = np.linalg.norm(ref["whole"], axis=1)
    norms_windows = np.linalg.norm(ref["windows"], axis=1)
    lib_dist = _library_separation(stylizer)
    styles = list(prepared.styles)
    clips: dict = {}
    codes, names = [], []
    for path in sorted(Path(videos).iterdir()):
        if path.suffix.lower() not in (*VIDEO_SUFFIXES, ".json"):
            continue
        log.info("video %s", path.name)
        try:
            tracks, style, cuts = _read_style(stylizer, path)
        except InputError as exc:
            clips[path.name] = {"error": str(exc)}
            continue
        assert style.frame_range is not None
        first, stop = style.frame_range
        nearest = stylizer.nearest_styles(style.code, 3)
        entry = {
            "frames": len(tracks),
            "fps": round(float(tracks.fps), 4),
            "shot_cuts": cuts,
            "frames_used": [first, stop],
            "confidence": style.confidence,
            "nearest_styles": [{"style": n, "distance": round(d, 3)} for n, d in nearest],
            "code_norm": round(float(np.linalg.norm(style.code)), 3),
            "norm_over_median_3d_whole_clip": round(
                float(np.linalg.norm(style.code) / np.median(norms_whole)), 3
            ),
            "norm_over_median_3d_windows": round(
                float(np.linalg.norm(style.code) / np.median(norms_windows)), 3
            ),
            "norm_over_median_3d_of_nearest_style": _norm_over_style(
                style.code, nearest[0][0], norms_whole, ref["labels"], styles
            ),
        }
        half = first + (stop - first) // 2
        try:
            a = pipeline.style_from_tracks(stylizer, tracks.select(slice(first, half)))
            b = pipeline.style_from_tracks(stylizer, tracks.select(slice(half, stop)))
            entry["halves"] = {
                "distance_between": round(float(np.linalg.norm(a.code - b.code)), 3),
                "nearest_library_distance": [
                    round(stylizer.nearest_styles(a.code, 1)[0][1], 3),
                    round(stylizer.nearest_styles(b.code, 1)[0][1], 3),
                ],
            }
        except InputError as exc:
            entry["halves"] = {"error": str(exc)}
        if content is not None:
            from model.training.user_view import filmstrip

            name, motion = content
            out, _ = stylizer.transfer(motion, style.code, velocity_warp=False)
            entry["added_lean_deg_on_upright_walk"] = round(
                float(M.figures(out).lean_deg - M.figures(motion).lean_deg), 2
            )
            filmstrip(
                motion, out, out_dir / f"filmstrip_{path.stem}.png", f"{name}, style of {path.name}"
            )
        clips[path.name] = entry
        codes.append(style.code)
        names.append(path.name)
    report = {
        "videos": str(videos),
        "model": str(stylizer.model_dir),
        "held_out_3d_clips": len(norms_whole),
        "median_norm_3d_whole_clip": float(np.median(norms_whole)),
        "median_norm_3d_windows": float(np.median(norms_windows)),
        "library_median_nearest_distance": lib_dist,
        "upright_walk": content[0] if content is not None else None,
        "clips": clips,
    }
    if codes:
        norms = np.linalg.norm(np.stack(codes), axis=1)
        report["median_norm_video_over_3d_whole_clip"] = float(
            np.median(norms) / np.median(norms_whole)
        )
        report["median_norm_video_over_3d_windows"] = float(
            np.median(norms) / np.median(norms_windows)
        )
        # the median of the clips' own ratios (each against its nearest style's takes)
        own = [
            c["norm_over_median_3d_of_nearest_style"] for c in clips.values() if "code_norm" in c
        ]
        ratios = [r["ratio"] for r in own if r is not None]
        report["median_norm_video_over_3d_of_nearest_style"] = (
            float(np.median(ratios)) if ratios else None
        )
        _plot(ref, np.stack(codes), names, styles, out_dir / "video_codes_pca.png")
    (out_dir / "videos.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def _norm_over_style(
    code: np.ndarray, style: str, norms: np.ndarray, labels: np.ndarray, styles: list[str]
) -> dict | None:
    """The code's norm over the median norm of the held-out whole-clip 3D codes of one style
    (all its contents: walks, runs, waves...), and how many clips that median is of. Styles
    differ in norm (normal and elderly lie near the centre), so a clip that reads as normal
    is judged against normal takes. None if no held-out clip of that style is among them."""
    if style not in styles:
        return None
    own = norms[labels == styles.index(style)]  # the held-out whole-clip codes' norms
    if not len(own):
        return None
    ratio = float(np.linalg.norm(code) / np.median(own))
    return {"ratio": round(ratio, 3), "held_out_3d_clips": int(len(own))}


def _library_separation(stylizer: Stylizer) -> float:
    lib = np.stack([stylizer.library_code(s) for s in stylizer.styles])
    d = np.linalg.norm(lib[:, None] - lib[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    return float(np.median(d.min(1)))


def _plot(ref: dict, codes: np.ndarray, names: list[str], styles: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.decomposition import PCA

    pca = PCA(2).fit(ref["windows"])
    a, v = pca.transform(ref["windows"]), pca.transform(codes)
    fig, ax = plt.subplots(figsize=(9, 7))
    cmap = plt.get_cmap("tab20")
    for s in np.unique(ref["labels"]):
        m = ref["labels"] == s
        ax.scatter(a[m, 0], a[m, 1], s=12, color=cmap(s % 20), alpha=0.6, label=styles[s])
    ax.scatter(v[:, 0], v[:, 1], s=120, marker="*", color="black", label="videos")
    for (x, y), n in zip(v, names, strict=True):
        ax.annotate(n, (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")
    ax.set_title("Style codes: held-out 3D takes (window means) and the videos, PCA")
    ax.legend(fontsize=6, ncol=2, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rendered_leaning_walks(
    stylizer: Stylizer,
    prepared,
    contents: list,
    per_style: int = 3,
    seed: int = 0,
    out_dir: Path | None = None,
) -> dict:
    """The lean a hunched walk seen on "video" adds to an upright walk.

    Held-out walks of the leaning styles (elderly, exhausted, sad) are rendered as a
    detector sees them (detector_views' keypoints, a random camera, the measured noise),
    read as tracks by the service's path (pipeline.style_from_tracks) and transferred onto
    each of `contents` ((name, Motion): upright walks, evaluate.held_out_clips); reported
    next to the E_S^3D code of the same take and the library style. Lean: motion.metrics
    (as ../shared/tools/motion_metrics.py). out_dir: a filmstrip per leaning style (the first
    content, its output with the first take's video code).
    """
    from model import pipeline
    from model.training.detector_views import KEYPOINTS, Cameras, Noise, detector_pixels, head_up
    from model.training.user_view import LEANING_STYLES
    from motion import metrics as M
    from pose2d.tracks import Tracks

    rng = np.random.default_rng(seed)
    joints = tuple(prepared.meta["joints"])
    starts = prepared.clip_starts
    test = set(np.unique(prepared.windows[prepared.window_is_test, 0]).tolist())
    styles = list(prepared.styles)

    before = [M.figures(m).lean_deg for _, m in contents]

    def lean(code) -> float:
        added = [
            M.figures(stylizer.transfer(m, code, velocity_warp=False)[0]).lean_deg - b
            for (_, m), b in zip(contents, before, strict=True)
        ]
        return float(np.mean(added))

    rows: list[dict] = []
    for style in LEANING_STYLES:
        clips = [
            i
            for i, c in enumerate(prepared.meta["clips"])
            if i in test and c["style"] == style and c["content"] == "walk"
        ][:per_style]
        for i in clips:
            f = np.arange(starts[i], starts[i + 1])
            pos = prepared.positions[f][None]
            up = head_up(prepared.features[f], prepared.parents, joints)[None]
            pixels, seen = detector_pixels(pos, up, joints, rng, Noise.load(), Cameras())
            kp = np.concatenate([pixels[0], np.where(seen[0], 0.9, 0.0)[..., None]], -1)
            kp[~seen[0], :2] = np.nan
            tracks = Tracks(
                30.0, 1280, 720, "rendered", KEYPOINTS, kp.astype(np.float32),
                np.ones(len(f), bool), np.zeros(len(f), bool), np.arange(len(f)) / 30.0,
            )  # fmt: skip
            style2d = pipeline.style_from_tracks(stylizer, tracks)
            if out_dir is not None and not any(r["style"] == style for r in rows):
                from model.training.user_view import filmstrip

                name, first = contents[0]
                out, _ = stylizer.transfer(first, style2d.code, velocity_warp=False)
                filmstrip(
                    first,
                    out,
                    Path(out_dir) / f"filmstrip_video_{style}_on_{name}.png",
                    f"{name} in the style of a rendered {style} walk seen as video",
                )
            rows.append(
                {
                    "clip": prepared.meta["clips"][i]["name"],
                    "style": style,
                    "added_lean_deg_video": lean(style2d.code),
                    "added_lean_deg_3d": lean(stylizer.code_3d(prepared.positions[f])),
                    "added_lean_deg_library": lean(stylizer.library_code(style)),
                    "nearest_video": stylizer.nearest_styles(style2d.code, 1)[0][0],
                }
            )
    keys = ("added_lean_deg_video", "added_lean_deg_3d", "added_lean_deg_library")
    return {
        "contents": [n for n, _ in contents],
        "content_lean_deg": [float(b) for b in before],
        "rows": rows,
        "mean": {k: float(np.mean([r[k] for r in rows])) for k in keys} if rows else {},
        "nearest_is_own_style": float(np.mean([r["nearest_video"] == r["style"] for r in rows]))
        if rows
        else None,
        "styles": [s for s in LEANING_STYLES if s in styles],
    }
