"""stylize evaluate on a tiny cache of real Bandai clips with an untrained exported model:
the report's structure and ranges, the figures, the pair sampling, and the cache check."""

import json

import numpy as np
import pytest
import sklearn  # noqa: F401  (the evaluation needs it)
import torch

from model.runtime.inference import Stylizer  # noqa: E402
from model.training.data import CACHE_VERSION, iter_archive, load  # noqa: E402
from model.training.evaluate import (  # noqa: E402
    Windows,
    _accuracy,
    _pairs,
    evaluate,
    hits_per_take,
    take_spread,
    takes_per_style,
    training_style_rows,
)
from model.training.export import export_untrained  # noqa: E402
from model.training.library import build_library  # noqa: E402
from motion import bvh  # noqa: E402
from motion.paths import bandai_subset_dir  # noqa: E402
from motion.rigs import to_canonical  # noqa: E402

pytestmark = [pytest.mark.torch, pytest.mark.slow]

# Three contents x three styles (12 clips: the walks have two takes, one held out).
WANTED = ("walk_", "bow_", "run_")
STYLES = ("normal", "angry", "proud")
DATA = bandai_subset_dir()  # the held-out clips' archives


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """(model folder, cache path, motions by name): an untrained model whose statistics and
    library come from the same small cache, as a trained model's do."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("eval")
    motions = {}
    for stem, data, _ in iter_archive(bandai_subset_dir() / "dataset-1.tar.xz"):
        if data is None:
            continue
        content, style = stem.split("_")[1], stem.split("_")[2]
        if f"{content}_" in WANTED and style in STYLES and len(motions) < 12:
            motions[stem] = bvh.loads(data)
    names = sorted(motions)
    model = root / "model"
    export_untrained(model, [to_canonical(motions[n]) for n in names])
    stylizer = Stylizer.load(model)
    feats, pos, clips, windows, is_test = [], [], [], [], []
    start = 0
    for i, name in enumerate(names):
        _, _, f = stylizer.content_input(stylizer.canonical(motions[name]))
        feats.append(f)
        pos.append(stylizer.positions_3d(f))
        _, content, style, take = name.split("_")
        clips.append(
            {
                "name": name,
                "dataset": "dataset-1",
                "content": content,
                "style": style,
                "style_original": style,
                "take": int(take),
                "frames": len(f),
            }
        )
        for s in range(0, len(f) - 32 + 1, 8):
            windows.append((i, start + s))
            is_test.append(take == "002")  # the second walk take of each style
        start += len(f)
    styles = sorted({c["style"] for c in clips})
    contents = sorted({c["content"] for c in clips})
    meta = {
        "version": CACHE_VERSION,
        "clips": clips,
        "styles": styles,
        "contents": contents,
        "style_merge": {},
        "joints": list(stylizer.joints),
        "window": 32,
        "step": 8,
        "fps": 30,
    }
    with np.load(model / "stats.npz") as z:
        stats = {k: z[k] for k in z.files}
    skeleton = {"parents": stats.pop("parents"), "offsets": stats.pop("offsets")}
    cache = root / "cache.npz"
    np.savez(
        cache,
        meta=json.dumps(meta),
        features=np.concatenate(feats),
        positions=np.concatenate(pos),
        clip_starts=np.cumsum([0] + [len(f) for f in feats]),
        windows=np.array(windows),
        window_is_test=np.array(is_test),
        style_index=np.array([styles.index(c["style"]) for c in clips]),
        content_index=np.array([contents.index(c["content"]) for c in clips]),
        **skeleton,
        **{f"stats_{k}": v for k, v in stats.items()},
    )
    build_library(model, cache)
    return model, cache, motions


def test_library_has_every_style_of_the_cache(world):
    model, cache, _ = world
    stylizer = Stylizer.load(model)
    assert stylizer.styles == load(cache).styles
    assert 0.3 < stylizer.velocity_2d_calibration < 1.0  # a 2D view loses speed, not all


def test_pairs_are_cross_style_or_same_style_as_asked(world):
    model, cache, _ = world
    w = Windows(load(cache), Stylizer.load(model))
    rng = np.random.default_rng(0)
    c, s = _pairs(w, 200, rng, same_style=False)
    assert w.test[c].all() and w.test[s].all()
    assert (w.style[c] != w.style[s]).all()
    c, s = _pairs(w, 200, rng, same_style=True)
    assert (w.style[c] == w.style[s]).all()


def test_takes_per_style_counts_the_held_out_takes_behind_each_style(world):
    model, cache, _ = world
    prepared = load(cache)
    w = Windows(prepared, Stylizer.load(model))
    _, s = _pairs(w, 200, np.random.default_rng(0), same_style=False)
    styles = list(prepared.styles)
    names = [c["name"] for c in prepared.meta["clips"]]

    def takes_of(rows):
        right = np.ones(len(rows), bool)
        per_take = hits_per_take(right, w.style[rows], w.clip[rows], styles, names)
        return takes_per_style(per_take, styles)

    takes = takes_of(s)
    # 200 pairs draw from every held-out take of the few in this cache
    held_out: dict[str, int] = {}
    for clip in np.unique(w.clip[w.test]):
        name = prepared.styles[prepared.style_index[clip]]
        held_out[name] = held_out.get(name, 0) + 1
    assert takes == held_out and sum(takes.values()) >= 2
    # a single style window: one take of its style, no other style listed
    assert takes_of(s[:1]) == {styles[w.style[s[0]]]: 1}
    assert list(takes) == [name for name in styles if name in takes]


def test_training_style_rows_are_training_windows_of_the_asked_styles(world):
    model, cache, _ = world
    w = Windows(load(cache), Stylizer.load(model))
    _, s = _pairs(w, 100, np.random.default_rng(0), same_style=False)
    rows = training_style_rows(w, w.style[s], np.random.default_rng(1))
    assert rows is not None and len(rows) == len(s)
    assert not w.test[rows].any() and (w.style[rows] == w.style[s]).all()
    # none of these windows is a held-out take's
    assert not set(w.clip[rows]) & set(w.clip[w.test])
    missing = w.style.max() + 1  # a style without any window
    assert training_style_rows(w, np.array([missing]), np.random.default_rng(1)) is None


def test_accuracy_helper():
    acc = _accuracy([0, 1, 1, 2], [0, 1, 2, 2])
    assert acc["accuracy"] == 0.75 and acc["balanced_accuracy"] == pytest.approx(2.5 / 3)
    assert acc["per_class"] == {0: 1.0, 1: 1.0, 2: 0.5}


def _per_take(correct):
    styles = np.array([0] * 6 + [1] * 4)
    takes = np.array([0, 0, 0, 1, 1, 1, 2, 2, 3, 3])
    return hits_per_take(np.asarray(correct, bool), styles, takes, ["a", "b"], "wxyz")


def test_hits_per_take_counts_right_outputs_per_style_input_take():
    per_take = _per_take([1, 0, 1, 0, 0, 0, 1, 1, 1, 0])
    assert per_take == {"a": {"w": [2, 3], "x": [0, 3]}, "b": {"y": [2, 2], "z": [1, 2]}}


def test_take_spread_moves_only_with_takes_that_disagree():
    # Every pair right: drawing the takes again changes nothing.
    assert take_spread(_per_take(np.ones(10)))["sd"] == 0.0
    # Style a's two takes disagree (one all right, one all wrong): the figure moves with the
    # draw, from style b's share alone (the wrong take drawn twice) to all right.
    correct = [1, 1, 1, 0, 0, 0, 1, 1, 1, 1]
    spread = take_spread(_per_take(correct), rounds=2000, seed=3)
    assert 0.1 < spread["sd"] < 0.4
    assert 0.4 - 1e-9 <= spread["p05"] < np.mean(correct) < spread["p95"] <= 1.0
    assert take_spread(_per_take(correct), rounds=2000, seed=3) == spread  # seeded


def test_take_spread_of_a_difference_draws_both_models_with_the_same_takes():
    a, b = _per_take([1, 1, 1, 0, 0, 0, 1, 1, 1, 1]), _per_take([1, 1, 1, 0, 0, 0, 1, 1, 0, 1])
    # The models differ on one pair of take z only: drawn with the same takes, the difference
    # is 0 or one take's worth, never below 0, whatever takes another draw holds.
    diff = take_spread(a, baseline=b, rounds=500)
    assert diff["p05"] >= 0.0 and diff["p95"] <= 2 / 10 + 1e-9 and diff["sd"] > 0
    assert take_spread(a, baseline=a)["sd"] == 0.0
    with pytest.raises(ValueError, match="pairs differ"):
        take_spread(a, baseline={"a": a["a"], "b": {"y": [2, 2], "z": [1, 3]}})


def test_evaluate_writes_the_report_and_figures(world, tmp_path):
    model, cache, motions = world
    skate = [(n, motions[n]) for n in sorted(motions)[:1]]
    report = evaluate(
        model, cache, tmp_path, quick=True, skating_clips=skate, threads=1, data_dir=DATA
    )
    assert json.loads((tmp_path / "report.json").read_text())["summary"] == report["summary"]
    values = report["summary"]["values"]
    for key in (
        "style_classifier_real_test",
        "style_accuracy_3d",
        "style_accuracy_2d",
        "retrieval_2d",
        "content_classifier_transfer",
        "style_accuracy_3d_training_takes",
        "style_accuracy_3d_mirrored",
    ):
        assert 0.0 <= values[key] <= 1.0, key
    assert values["content_mpjpe_cm"] > 0 and np.isfinite(values["content_mpjpe_cm"])
    spread = report["style_accuracy"]["transfer_3d_take_spread"]
    per_take = report["style_accuracy"]["transfer_3d_per_take"]
    pairs = sum(n for takes in per_take.values() for _, n in takes.values())
    assert pairs == report["style_accuracy"]["pairs"]
    assert 0.0 <= spread["p05"] <= values["style_accuracy_3d"] + 0.05
    assert values["style_accuracy_3d_take_sd"] == spread["sd"] >= 0.0
    takes = report["style_accuracy"]["style_input_takes"]
    assert set(takes) <= set(STYLES) and all(n >= 1 for n in takes.values())
    fs = report["foot_skating"]
    assert fs["input"] >= 0 and fs["output_with_cleanup"] >= 0
    # The cleanup pins the feet the content planted: it never adds skating.
    assert fs["output_with_cleanup"] <= fs["output_without_cleanup"] + 1e-6
    for name in ("style_codes_pca.png", "content_codes_pca.png"):  # quick: PCA only
        assert (tmp_path / name).stat().st_size > 1000
    assert set(report["summary"]["met"]) == set(report["summary"]["targets"])
    # What a user sees: whole clips, filmstrips written, and the content residual gives the
    # content back at strength 0 (up to the foot cleanup), where the network alone does not.
    view = report["user_view"]
    for name in view["filmstrips"]:
        assert (tmp_path / name).stat().st_size > 5000
    assert view["xia_samples"]["strength_0_lean_change_deg"] < 0.5
    assert view["xia_samples"]["strength_0_mpjpe_h"] < 0.01
    alone = report["user_view_network_alone"]["xia_samples"]
    assert alone["strength_0_mpjpe_h"] > view["xia_samples"]["strength_0_mpjpe_h"]
    assert view["xia_samples"]["hf_inputs"] < 0.05  # real mocap is smooth


def test_evaluate_refuses_a_cache_of_other_statistics(world, tmp_path):
    model, cache, _ = world
    z = dict(np.load(cache))
    z["stats_content_mean"] = z["stats_content_mean"] + 1.0
    other = tmp_path / "other.npz"
    np.savez(other, **z)
    with pytest.raises(ValueError, match="content_mean"):
        evaluate(
            model, other, tmp_path / "out", quick=True, skating_clips=[], threads=1, data_dir=DATA
        )


def test_classifiers_are_trained_once_and_reused(world, tmp_path):
    model, cache, _ = world
    store = tmp_path / "classifiers.pt"
    evaluate(
        model,
        cache,
        tmp_path / "a",
        quick=True,
        skating_clips=[],
        threads=1,
        classifier_cache=store,
        data_dir=DATA,
    )
    saved = torch.load(store, weights_only=False)
    assert sorted(k.split("-")[0] for k in saved) == ["content", "style"]
    # Zero the stored style classifier: if it is reused, it now calls every window class 0.
    key = next(k for k in saved if k.startswith("style"))
    saved[key]["net"] = {k: torch.zeros_like(v) for k, v in saved[key]["net"].items()}
    torch.save(saved, store)
    again = evaluate(
        model,
        cache,
        tmp_path / "b",
        quick=True,
        skating_clips=[],
        threads=1,
        classifier_cache=store,
        data_dir=DATA,
    )
    w = Windows(load(cache), Stylizer.load(model))
    share_of_class_0 = float(np.mean(w.style[w.test] == 0))
    real = again["style_accuracy"]["classifier_on_real_test"]["accuracy"]
    assert real == pytest.approx(share_of_class_0)
