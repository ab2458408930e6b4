"""Where the style is lost, for content from other rigs and actors (issue 37, item 1).

Measures the bundled model (ONNX, model/runtime) along the transfer's path, on three kinds of
content: held-out Bandai walks as they are, the same takes retargeted onto other rigs (the
Xia/CMU rig of the samples; the Bandai rig with other bone lengths) and given to the product
in that rig, and the Xia samples (data/samples/bvh).

  (a) E_C's content code against its training range: per-channel z-scores of the window codes
      against the training windows' codes, and each window's distance to its nearest training
      code (relative to the held-out Bandai windows' own).
  (b) Whether the content code carries the posture: ridge probes from window codes to the
      window's trunk lean (held-out takes of every style), against the style code, the raw
      input and the style label; every held-out walk decoded with one fixed style code; a
      static spine pitch added to E_C's input.
  (c) How much F moves per unit change of the style code (finite differences along the
      directions from the content's own code to each library code) and how much lean the
      posture styles add, network alone and through the product (model/pipeline.py
      `transfer`, defaults), against the training data's own style-over-normal lean.
  (d) What canonical retargeting, rest pose and normalisation do to the input: normalised
      content channels beyond 3 sigma, each spine joint's mean rotation against the
      training's, the lean before and after the canonical rig, the round trip's error, and
      E_C's input clipped or with its near-constant channels at their mean.

Lean is reported on the content's own rig, on the canonical rig and at the chest: on the
CMU rig the joint the shared script reads (Neck) is not the canonical Neck's (Neck1).

Trunk lean is ../shared/tools/motion_metrics.py's (the neck over the hips, facing +Z,
degrees): computed with motion/metrics.py, which follows it, and checked against the shared
script itself on written BVH files (the `lean_check` rows).

    .venv/bin/python scripts/style_diagnosis.py [-o runs/style_diagnosis.json] [--figures docs]

Needs cache/bandai.npz (stylize data prepare) and the full data's archives
($STYLIZE_SHARED_DIR/data/bandai-namco) for the held-out takes. One ONNX thread; about
2.5 minutes on a shared 2-core CPU.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.options import TransferOptions  # noqa: E402
from model.runtime import representation as rep  # noqa: E402
from model.runtime import transfer as steps  # noqa: E402
from model.runtime.inference import Stylizer  # noqa: E402
from model.training.data import load  # noqa: E402
from model.training.evaluate import held_out_clips  # noqa: E402
from motion import bvh, rigs  # noqa: E402
from motion import metrics as M  # noqa: E402
from motion import rotations as R  # noqa: E402
from motion.skeleton import Motion  # noqa: E402

POSTURE_STYLES = ("sad", "not-confident", "elderly", "exhausted")
XIA = ("xia_neutral_16_000", "xia_angry_13_000", "xia_old_13_000")
SPINE = ("Hips", "Spine", "Chest", "Neck", "Head")
# Another person's proportions on the Bandai rig (a long-legged, short-trunked body):
# offset scale per joint, by the joint's name prefix.
RESCALE = {"LowerLeg": 1.15, "Foot": 1.15, "Spine": 0.85, "Chest": 0.85, "Neck": 0.85,
           "Head": 0.85, "LowerArm": 1.1, "Hand": 1.1}  # fmt: skip
TIGHT_SD = 0.01  # a content channel the training data holds nearly constant (quaternion units)
EPS = 0.1  # finite-difference step along a style direction (share of the way)
SEED = 0


# --- helpers ----------------------------------------------------------------------------


def shared_metrics():
    """$STYLIZE_SHARED_DIR/tools/motion_metrics.py (default ../shared) as a module, the
    definition of the lean (data/tools/ holds an unchanged copy)."""
    from motion.paths import shared_dir

    for folder in (shared_dir() / "tools", ROOT / "data" / "tools"):
        path = folder / "motion_metrics.py"
        if path.exists():
            spec = importlib.util.spec_from_file_location("shared_motion_metrics", path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module, str(path)
    raise SystemExit("motion_metrics.py not found in $STYLIZE_SHARED_DIR/tools or data/tools")


def lean(motion: Motion) -> float:
    return M.figures(motion).lean_deg


def frame_lean(positions: np.ndarray, neck: int, hips: int = 0) -> np.ndarray:
    """Per-frame lean (degrees) of root-relative, facing-aligned positions (..., J, 3): the
    shared script's angle, the neck over the hips, atan2(forward, up)."""
    d = positions[..., neck, :] - positions[..., hips, :]
    return np.degrees(np.arctan2(d[..., 2], d[..., 1]))


def windows_of(x: np.ndarray, window: int, step: int) -> np.ndarray:
    """(C, T) -> (N, C, window) at every `step` frames (a shorter clip: one window of it)."""
    t = x.shape[1]
    if t < window:
        return x[None, :, : t // 4 * 4]
    return np.stack([x[:, s : s + window] for s in range(0, t - window + 1, step)])


def batched(st: Stylizer, network: str, name: str, x: np.ndarray, size: int = 256) -> np.ndarray:
    return np.concatenate(
        [st.run(network, **{name: x[i : i + size]}) for i in range(0, len(x), size)]
    )


def ridge_probe(xtr, ytr, xte, yte, groups) -> dict:
    """Ridge regression (features standardised on the training rows; lambda by a held-out
    fifth of the training takes) -> R^2 and RMSE on the test rows."""
    mu, sd = xtr.mean(0), xtr.std(0) + 1e-6
    a, b = (xtr - mu) / sd, (xte - mu) / sd
    ym = ytr.mean()
    rng = np.random.default_rng(SEED)
    takes = np.unique(groups)
    val = np.isin(groups, rng.choice(takes, max(1, len(takes) // 5), replace=False))

    def fit(x, y, lam):
        return np.linalg.solve(x.T @ x + lam * np.eye(x.shape[1]), x.T @ (y - ym))

    lams = [0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0]
    errs = [np.mean((a[val] @ fit(a[~val], ytr[~val], lam) + ym - ytr[val]) ** 2) for lam in lams]
    lam = lams[int(np.argmin(errs))]
    pred = b @ fit(a, ytr, lam) + ym
    return {
        "r2": float(1 - np.mean((pred - yte) ** 2) / np.var(yte)),
        "rmse_deg": float(np.sqrt(np.mean((pred - yte) ** 2))),
        "lambda": lam,
        "pred": pred,
    }


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def rescaled(skeleton):
    """The skeleton with RESCALE's bone lengths."""
    offsets = skeleton.offsets.copy()
    for j, name in enumerate(skeleton.names):
        for prefix, k in RESCALE.items():
            if name.startswith(prefix):
                offsets[j] *= k
    return replace(skeleton, offsets=offsets)


# --- the measurements -----------------------------------------------------------------------


class Diagnosis:
    def __init__(self, st: Stylizer, prepared, contents: dict, xia_skeleton):
        self.st, self.p = st, prepared
        self.window, self.step = st.window, int(st.description["step"])
        self.neck = list(st.joints).index("Neck")
        self.chest = list(st.joints).index("Chest")
        self.contents = contents  # group -> [(name, style, Motion)]
        self.xia_skeleton = xia_skeleton
        self.mean, self.std = st.stats["content_mean"], st.stats["content_std"]
        self.report: dict = {}
        self.plots: dict = {}
        self.lean_checks: list[float] = []
        self.mm: Any = None  # the shared metrics module (main sets it)
        self.originals: dict[str, list[Motion]] = {}  # group -> the takes before retargeting
        self.tmp = Path(tempfile.mkdtemp())

    def shared_lean(self, motion: Motion) -> float:
        """The lean by ../shared/tools/motion_metrics.py itself, on the motion written as BVH."""
        path = self.tmp / f"check_{len(self.lean_checks)}.bvh"
        bvh.save(motion, path)
        return float(self.mm.figures(str(path))["lean_deg"])

    # (a) ---------------------------------------------------------------------------------
    def training_codes(self, n: int):
        p, rng = self.p, np.random.default_rng(SEED)
        train = np.flatnonzero(~p.window_is_test)
        self.train_rows = np.sort(rng.choice(train, min(n, len(train)), replace=False))
        self.test_rows = np.flatnonzero(p.window_is_test)
        self.train_x = self.cache_windows(self.train_rows)
        self.test_x = self.cache_windows(self.test_rows)
        self.train_codes = batched(self.st, "content_encoder", "content", self.train_x)
        self.test_codes = batched(self.st, "content_encoder", "content", self.test_x)
        c = self.train_codes.transpose(1, 0, 2).reshape(self.train_codes.shape[1], -1)
        self.code_mu, self.code_sd = c.mean(1), c.std(1) + 1e-6
        self.flat_train = self.train_codes.reshape(len(self.train_codes), -1)
        self.sq_train = (self.flat_train**2).sum(1)

    def cache_windows(self, rows) -> np.ndarray:
        f = self.p.features
        starts = self.p.windows[rows, 1]
        x = np.stack([f[s : s + self.window] for s in starts])  # (N, T, C)
        return ((x - self.mean) / self.std).transpose(0, 2, 1).astype(np.float32)

    def nearest(self, codes: np.ndarray) -> np.ndarray:
        q = codes.reshape(len(codes), -1)
        d2 = (q**2).sum(1)[:, None] - 2 * q @ self.flat_train.T + self.sq_train[None]
        return np.sqrt(np.maximum(d2.min(1), 0))

    def code_range(self) -> None:
        st = self.st
        ref = self.nearest(self.test_codes)
        self.nn_scale = float(np.median(ref))
        rows = {}

        def summary(codes, z_whole=None):
            z = (codes - self.code_mu[None, :, None]) / self.code_sd[None, :, None]
            zmean = z.mean(2)  # (N, 144) the window's time-mean per channel
            nn = self.nearest(codes) / self.nn_scale
            out = {
                "windows": len(codes),
                "mean_abs_z": float(np.abs(z).mean()),
                "share_entries_beyond_3sd": float((np.abs(z) > 3).mean()),
                "channels_time_mean_beyond_2sd": float((np.abs(zmean) > 2).sum(1).mean()),
                "nn_distance_ratio_median": float(np.median(nn)),
                "nn_distance_ratio_max": float(nn.max()),
            }
            if z_whole is not None:
                out["whole_clip_mean_abs_z"] = float(np.mean(z_whole))
            return out, z, nn

        rows["bandai held-out windows (all contents, cache)"], z, nn = summary(self.test_codes)
        self.plots["z"] = {"Bandai held-out (all)": z.ravel()}
        self.plots["nn"] = {"Bandai held-out (all)": nn}
        index = {c["name"]: i for i, c in enumerate(self.p.meta["clips"])}
        starts = self.p.clip_starts
        self.input_check = 0.0
        for group, clips in self.contents.items():
            codes, whole = [], []
            for name, _, motion in clips:
                enc = steps.encode_content(st, st.canonical(motion))
                if group == "bandai held-out walks":  # the product's input is the cache's
                    i = index[name]
                    f = self.p.features[starts[i] : starts[i + 1]]
                    x = rep.normalise(f, self.mean, self.std)
                    self.input_check = max(self.input_check, float(np.abs(x - enc.x).max()))
                codes.append(
                    st.run("content_encoder", content=windows_of(enc.x, self.window, self.step))
                )
                c = st.run("content_encoder", content=steps.even_frames(enc.x)[None])[0]
                whole.append(np.abs((c - self.code_mu[:, None]) / self.code_sd[:, None]).ravel())
            rows[group], z, nn = summary(np.concatenate(codes), np.concatenate(whole))
            self.plots["z"][group] = z.ravel()
            self.plots["nn"][group] = nn
        self.report["a_content_code_range"] = {
            "reference": "z-scores against the per-channel mean and sd of E_C's codes of "
            f"{len(self.train_codes)} training windows (32 frames); nn: distance to the "
            "nearest of them over the median for held-out Bandai windows "
            f"({self.nn_scale:.2f})",
            "groups": rows,
        }

    # (b) ---------------------------------------------------------------------------------
    def window_leans(self, rows) -> np.ndarray:
        pos = self.p.positions
        return np.array(
            [
                frame_lean(pos[s : s + self.window], self.neck).mean()
                for s in self.p.windows[rows, 1]
            ]
        )

    def posture_probe(self) -> None:
        st, p = self.st, self.p
        ytr, yte = self.window_leans(self.train_rows), self.window_leans(self.test_rows)
        wstyle = p.window_styles()
        str_, ste = wstyle[self.train_rows], wstyle[self.test_rows]
        groups = p.windows[self.train_rows, 0]
        style_mean = np.array(
            [ytr[str_ == s].mean() if (str_ == s).any() else ytr.mean() for s in range(16)]
        )

        def code_features(codes):
            return np.concatenate([codes.mean(2), codes.std(2)], 1)

        def style_codes(rows):
            pos = p.positions
            x = np.stack(
                [pos[s : s + self.window].reshape(self.window, -1) for s in p.windows[rows, 1]]
            )
            x = ((x - st.stats["pos3d_mean"]) / st.stats["pos3d_std"]).transpose(0, 2, 1)
            return batched(st, "style_encoder_3d", "positions3d", x.astype(np.float32))

        feats = {
            "content code E_C (time mean + sd, 288)": (
                code_features(self.train_codes), code_features(self.test_codes)),
            "style code E_S^3D (144)": (style_codes(self.train_rows), style_codes(self.test_rows)),
            "E_C input, normalised rotations (time mean, 84)": (
                self.train_x.mean(2), self.test_x.mean(2)),
        }  # fmt: skip
        out = {}
        base = style_mean[ste]
        out["style label alone (training mean lean of the style)"] = {
            "r2": float(1 - np.mean((base - yte) ** 2) / np.var(yte)),
            "rmse_deg": rms(base - yte),
        }
        self.plots["probe"] = {"true": yte}
        for name, (a, b) in feats.items():
            r = ridge_probe(a, ytr, b, yte, groups)
            w = ridge_probe(a, ytr - style_mean[str_], b, yte - style_mean[ste], groups)
            out[name] = {
                "r2": r["r2"],
                "rmse_deg": r["rmse_deg"],
                "within_style_r2": w["r2"],
                "within_style_rmse_deg": w["rmse_deg"],
            }
            self.plots["probe"][name] = r["pred"]
        self.report["b_posture_probe"] = {
            "target": "mean trunk lean of each 32-frame window (neck over hips, deg); trained "
            f"on {len(ytr)} training windows, tested on the {len(yte)} held-out windows "
            f"(lean sd {np.std(yte):.1f} deg); within_style: the lean minus its style's "
            "training mean",
            "probes": out,
        }

    def fixed_code_decoding(self) -> None:
        """Every held-out walk of every style decoded with the library's normal code, network
        alone: does the output's lean follow the content's?"""
        st = self.st
        code = st.library_code("normal")
        rows = []
        for name, style, motion in self.contents["bandai held-out walks"]:
            out, _ = st.transfer(motion, code, residual=0.0, foot_fix=False)
            rows.append((name, style, lean(motion), lean(out)))
        c, o = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
        slope = float(np.polyfit(c, o, 1)[0])
        self.report["b_fixed_code"] = {
            "what": "held-out Bandai walks of all styles, each decoded with the library's "
            "'normal' code (network alone: residual 0, no foot fix): output lean against "
            "content lean",
            "takes": len(rows),
            "content_lean_sd_deg": float(c.std()),
            "output_lean_sd_deg": float(o.std()),
            "slope_output_on_content": slope,
            "corr": float(np.corrcoef(c, o)[0, 1]),
        }
        self.plots["fixed"] = (c, o)

    def spine_pitch(self) -> None:
        """A static spine pitch on the held-out normal walks: the content's lean, E_C's code
        and the output's lean (fixed library code, network alone)."""
        st = self.st
        code = st.library_code("normal")
        rows = []
        for _, _, motion in self.contents["bandai held-out normal walks"]:
            axis, sign = lean_axis(motion)
            enc = steps.encode_content(st, st.canonical(motion))
            c0 = st.run("content_encoder", content=windows_of(enc.x, self.window, self.step))
            out0 = lean(st.transfer(motion, code, residual=0.0, foot_fix=False)[0])
            for deg in (-15.0, 15.0):
                turned = spine_turned(motion, axis, sign * deg)
                enc1 = steps.encode_content(st, st.canonical(turned))
                x1 = windows_of(enc1.x, self.window, self.step)
                c1 = st.run("content_encoder", content=x1)
                out1 = lean(st.transfer(turned, code, residual=0.0, foot_fix=False)[0])
                rows.append(
                    {
                        "spine_deg": deg,
                        "content_lean_change_deg": lean(turned) - lean(motion),
                        "input_change_rms_sd": rms(enc1.x - enc.x),
                        "code_change_over_nn_scale": float(
                            np.median(np.linalg.norm((c1 - c0).reshape(len(c0), -1), axis=1))
                            / self.nn_scale
                        ),
                        "output_lean_change_deg": out1 - out0,
                    }
                )
        keys = [k for k in rows[0] if k != "spine_deg"]
        self.report["b_spine_pitch"] = {
            "what": "the Spine joint of each held-out normal walk turned by +-15 deg about its "
            "lean axis (static); code change: median window-code distance over the held-out "
            "windows' median distance to their nearest training code",
            **{
                f"{d:+.0f}": {
                    k: float(np.mean([r[k] for r in rows if r["spine_deg"] == d])) for k in keys
                }
                for d in (-15.0, 15.0)
            },
        }

    # (c) ---------------------------------------------------------------------------------
    def leans(self, motion: Motion) -> dict:
        """The lean (shared definition) on the motion's own rig, on the canonical rig (the
        motion retargeted there: the same body point whatever the rig), and at the chest
        (the Chest joint over the hips, on the canonical rig)."""
        canon = rigs.to_canonical(motion)
        loc = M.motion_local(canon)
        names = canon.skeleton.names
        return {
            "own_rig": lean(motion),
            "canonical": M.figures_of_local(loc, names).lean_deg,
            "chest": M.lean_deg(loc, names.index("Chest"), names.index("Hips")),
        }

    def data_style_lean(self) -> dict:
        """The training takes' own lean over normal, walks (every walk content), per style:
        per dataset the style's mean take lean minus the normal takes', pooled by takes."""
        p = self.p
        starts = p.clip_starts
        test = np.zeros(len(p.meta["clips"]), bool)
        test[p.windows[p.window_is_test, 0]] = True
        per: dict = {}
        for i, c in enumerate(p.meta["clips"]):
            if test[i] or not c["content"].startswith("walk"):
                continue
            pos = p.positions[starts[i] : starts[i + 1]]
            v = (frame_lean(pos, self.neck).mean(), frame_lean(pos, self.chest).mean())
            per.setdefault((c["dataset"], c["style"]), []).append(v)
        out = {}
        for style in ("normal", *POSTURE_STYLES):
            diffs, n = [], []
            for ds in ("dataset-1", "dataset-2"):
                if (ds, style) in per and (ds, "normal") in per:
                    diffs.append(np.mean(per[(ds, style)], 0) - np.mean(per[(ds, "normal")], 0))
                    n.append(len(per[(ds, style)]))
            over = np.average(diffs, axis=0, weights=n)
            out[style] = {
                "over_normal_deg": float(over[0]),
                "chest_over_normal_deg": float(over[1]),
                "takes": int(sum(n)),
                "lean_deg": float(
                    np.mean(sum((per.get((d, style), []) for d in ("dataset-1", "dataset-2")), []))
                ),
            }
        return out

    def sensitivity(self, groups) -> None:
        from model import pipeline  # the product's transfer (here, so that --help needs less)

        st = self.st
        names = st.library.names
        data = self.data_style_lean()
        table, jac_rows = {}, {}
        for group in groups:
            rows: dict = {s: {} for s in ("normal", *POSTURE_STYLES)}
            jac: dict[str, list[float]] = {s: [] for s in names}
            full: dict[str, list[float]] = {s: [] for s in names}
            dist: dict[str, list[float]] = {s: [] for s in names}
            own_net: dict = {}
            for _, _, motion in self.contents[group]:
                base = self.leans(motion)
                enc = steps.encode_content(st, st.canonical(motion))
                cc = st.run("content_encoder", content=steps.even_frames(enc.x)[None])
                t = enc.x.shape[1]

                def f(z, cc=cc, t=t):
                    return st.run("decoder", content_code=cc, style_code=z[None])[0][:, :t]

                y0 = f(enc.own_code)
                for s in names:
                    d = st.library_code(s) - enc.own_code
                    n = float(np.linalg.norm(d))
                    jac[s].append(rms(f(enc.own_code + EPS * d) - y0) / (EPS * n))
                    full[s].append(rms(f(enc.own_code + d) - y0))
                    dist[s].append(n)
                net0 = self.leans(
                    st.transfer(motion, enc.own_code, residual=0.0, foot_fix=False)[0]
                )
                for where in net0:
                    own_net.setdefault(where, []).append(net0[where] - base[where])
                for s in rows:
                    style = pipeline.library_style(st, s)
                    out = {
                        "net": st.transfer(motion, style.code, residual=0.0, foot_fix=False)[0],
                        "product": pipeline.transfer(st, motion, style, TransferOptions())[0],
                        "product_posture0": pipeline.transfer(
                            st, motion, style, TransferOptions(keep_posture=0.0)
                        )[0],
                    }
                    if len(self.lean_checks) < 12 and s in ("sad", "elderly"):
                        made = out["product"]
                        self.lean_checks.append(self.shared_lean(made) - lean(made))
                    for variant, motion_out in out.items():
                        got = self.leans(motion_out)
                        ref = net0 if variant == "net" else base
                        for where in got:
                            key = f"{variant}_{where}"
                            rows[s].setdefault(key, []).append(got[where] - ref[where])
            table[group] = {
                "content_lean_deg": {
                    w: float(np.mean([self.leans(m)[w] for _, _, m in self.contents[group]]))
                    for w in ("own_rig", "canonical", "chest")
                },
                "network_own_code_lean_change_deg": {
                    w: float(np.mean(v)) for w, v in own_net.items()
                },
                "styles": {
                    s: {k: float(np.mean(v)) for k, v in r.items()} for s, r in rows.items()
                },
            }
            jac_rows[group] = {
                "jacobian_rms_per_code_unit": float(np.mean([np.mean(v) for v in jac.values()])),
                "output_change_rms_full_step": float(np.mean([np.mean(v) for v in full.values()])),
                "code_distance_own_to_library": float(np.mean([np.mean(v) for v in dist.values()])),
                "per_style_jacobian": {s: float(np.mean(v)) for s, v in jac.items()},
            }
        self.report["c_style_sensitivity"] = {
            "what": "F's output (normalised rotation channels, RMS over channels and frames) "
            f"from the content's own E_S^3D code to {EPS:g} of the way to each library code, "
            "per unit of code distance (jacobian), and the whole way (full step); averaged "
            "over the 16 library styles and the group's clips",
            "groups": jac_rows,
        }
        self.report["c_added_lean"] = {
            "what": "lean added by library styles (deg): net = network alone (residual 0, no "
            "foot fix), the style's code against the content's own code; product = "
            "pipeline.transfer defaults (strength 1, keep_posture 0.5, foot fix) against the "
            "content; product_posture0 = keep_posture 0. data = training walks' own lean over "
            "the normal walks' of their dataset",
            "data": data,
            "groups": table,
        }

    def input_intervention(self, groups) -> None:
        """E_C's input as it is, clipped to +-3 training sds, and with the channels the
        training holds nearly constant (sd < TIGHT_SD) put at their training mean: the
        window codes' distance to the training codes and the decoder's lean (network alone,
        canonical rig) for the content's own code and the sad code; and the range of lean
        the decoder gives over all library codes."""
        st = self.st
        tight = self.std < TIGHT_SD
        variants = {
            "as is": lambda x: x,
            "clipped to 3 sd": lambda x: np.clip(x, -3, 3),
            f"sd < {TIGHT_SD:g} channels at their mean": lambda x: np.where(tight[:, None], 0, x),
        }
        codes = {s: st.library_code(s) for s in st.library.names}
        out: dict = {}
        for group in groups:
            out[group] = {}
            for vname, change in variants.items():
                nn, own, sad, span = [], [], [], []
                for _, _, motion in self.contents[group]:
                    enc = steps.encode_content(st, st.canonical(motion))
                    enc = replace(enc, x=change(enc.x).astype(np.float32))
                    c = st.run("content_encoder", content=windows_of(enc.x, self.window, self.step))
                    nn.append(float(np.median(self.nearest(c))) / self.nn_scale)
                    content = self.leans(motion)["canonical"]

                    def net(z, enc=enc):
                        return self.leans(steps.decode(st, enc, z, 1.0, residual=0.0))["canonical"]

                    base = net(enc.own_code)
                    own.append(base - content)
                    sad.append(net(codes["sad"]) - base)
                    if vname == "as is":
                        leans = [net(z) for z in codes.values()]
                        span.append((min(leans), max(leans), content))
                row: dict[str, Any] = {
                    "nn_distance_ratio_median": float(np.mean(nn)),
                    "own_code_lean_change_deg": float(np.mean(own)),
                    "sad_added_lean_deg": float(np.mean(sad)),
                }
                if span:
                    a = np.array(span)
                    row["library_lean_range_deg"] = [float(a[:, 0].mean()), float(a[:, 1].mean())]
                    row["content_lean_deg"] = float(a[:, 2].mean())
                out[group][vname] = row
        self.report["d_input_intervention"] = {
            "what": "E_C's normalised input changed before encoding (the style codes are the "
            "content's own E_S^3D code and the library's); network alone, lean at the neck on "
            f"the canonical rig; {int(tight.sum())} channels have a training sd < {TIGHT_SD:g}; "
            "library_lean_range: the lowest and highest lean the decoder gives the content "
            "over the 16 library codes",
            "tight_channels": [
                f"{j}.{c}"
                for k, (j, c) in enumerate((j, c) for j in st.joints for c in "wxyz")
                if tight[k]
            ],
            "groups": out,
        }

    # (d) ---------------------------------------------------------------------------------
    def input_range(self) -> None:
        st = self.st
        ref = rep.average_rotations(
            self.p.features[self.p.windows[self.train_rows, 1]].reshape(-1, len(st.joints), 4)
        )
        labels = [f"{j}.{c}" for j in st.joints for c in "wxyz"]
        out = {}
        for group, clips in self.contents.items():
            beyond, share, mx = [], [], []
            tops: dict[str, int] = {}
            spine: dict[str, list[float]] = {j: [] for j in SPINE}
            for _, _, motion in clips:
                x = steps.encode_content(st, st.canonical(motion)).x
                m = x.mean(1)
                beyond.append(int((np.abs(m) > 3).sum()))
                share.append(float((np.abs(x) > 3).mean()))
                mx.append(float(np.abs(x).max()))
                for k in np.argsort(-np.abs(m))[:3]:
                    tops[labels[k]] = tops.get(labels[k], 0) + 1
                q = st.model_rotations(st.canonical(motion))
                avg = rep.average_rotations(q[:, 1:])  # the root's yaw is the facing
                for j in SPINE[1:]:
                    i = st.joints.index(j)
                    spine[j].append(float(np.degrees(R.angle_between(avg[i - 1], ref[i]))))
            out[group] = {
                "clips": len(clips),
                "channels_clip_mean_beyond_3sd": float(np.mean(beyond)),
                "share_entries_beyond_3sd": float(np.mean(share)),
                "max_abs_sd": float(np.max(mx)),
                "most_off_channels": dict(sorted(tops.items(), key=lambda kv: -kv[1])[:5]),
                "spine_mean_rotation_from_training_deg": {
                    j: float(np.mean(v)) for j, v in spine.items() if v
                },
            }
        self.report["d_input_range"] = {
            "what": "E_C's normalised input (content features, (x - mean) / sd of the "
            "training frames) on the product's path (Stylizer.canonical, "
            "transfer.encode_content); spine: angle between the clip's mean local rotation "
            "and the training frames' mean, per joint",
            "groups": out,
        }

    def retargeting(self) -> None:
        """Lean in the content's own rig (shared script), on the canonical rig, and in the
        network's own FK; the round trip's rotation error."""
        st = self.st
        rows = {}
        for group, clips in self.contents.items():
            own, canon_l, fk, err, check = [], [], [], [], []
            for k, (_, _, motion) in enumerate(clips):
                canon = st.canonical(motion)
                own.append(lean(motion))
                canon_l.append(lean(canon))
                enc = steps.encode_content(st, canon)
                fk.append(float(frame_lean(enc.positions, self.neck).mean()))
                if k < 2:  # the shared script on the written file
                    check.append(abs(self.shared_lean(motion) - own[-1]))
                if group != "bandai held-out walks" and group in self.originals:
                    orig = st.model_rotations(st.canonical(self.originals[group][k]))
                    back = st.model_rotations(canon)
                    n = min(len(orig), len(back))
                    err.append(
                        float(np.degrees(R.angle_between(orig[:n, 1:], back[:n, 1:])).mean())
                    )
            rows[group] = {
                "lean_own_rig_deg": float(np.mean(own)),
                "lean_canonical_deg": float(np.mean(canon_l)),
                "lean_network_fk_deg": float(np.mean(fk)),
                "lean_check_shared_script_max_abs_diff_deg": float(max(check)),
            }
            if err:
                rows[group]["round_trip_joint_rotation_error_deg"] = float(np.mean(err))
        self.report["d_retargeting"] = {
            "what": "mean lean (deg) of the content in its own rig, after the product's "
            "canonical retargeting, and in the network's FK of its features; round trip: mean "
            "angle per joint (root excluded) between the original take on the canonical rig "
            "and the take given in the other rig",
            "groups": rows,
        }


# --- borrowed from scripts/posture_probe.py's definitions -----------------------------------


def spine_turned(motion: Motion, axis: int, degrees: float) -> Motion:
    j = motion.skeleton.index("Spine")
    turn = R.from_axis_angle(np.eye(3)[axis], np.array(np.radians(degrees)))
    rotations = motion.rotations.copy()
    rotations[:, j] = R.multiply(turn, rotations[:, j])
    return motion.copy(rotations=rotations)


def lean_axis(motion: Motion) -> tuple[int, float]:
    base = lean(motion)
    change = [lean(spine_turned(motion, a, 10.0)) - base for a in range(3)]
    axis = int(np.argmax(np.abs(change)))
    return axis, float(np.sign(change[axis]))


# --- output ---------------------------------------------------------------------------------


def print_tables(rep_: dict) -> None:
    a = rep_["a_content_code_range"]["groups"]
    print("\n(a) E_C content code against the training codes")
    print(
        f"{'group':48s} {'win':>4s} {'|z|':>5s} {'>3sd':>6s} {'ch>2sd':>6s} "
        f"{'nn med':>6s} {'nn max':>6s}"
    )
    for g, r in a.items():
        print(
            f"{g:48s} {r['windows']:4d} {r['mean_abs_z']:5.2f} "
            f"{r['share_entries_beyond_3sd']:6.3f} "
            f"{r['channels_time_mean_beyond_2sd']:6.1f} {r['nn_distance_ratio_median']:6.2f} "
            f"{r['nn_distance_ratio_max']:6.2f}"
        )
    print("\n(b) lean probes on held-out windows (R^2, RMSE deg; within-style R^2)")
    for g, r in rep_["b_posture_probe"]["probes"].items():
        w = f"{r['within_style_r2']:6.2f}" if "within_style_r2" in r else "     -"
        print(f"{g:52s} {r['r2']:6.2f} {r['rmse_deg']:6.2f} {w}")
    fc = rep_["b_fixed_code"]
    print(
        f"fixed normal code, network alone: {fc['takes']} walks, output-on-content lean slope "
        f"{fc['slope_output_on_content']:.3f} (corr {fc['corr']:.2f})"
    )
    for d in ("-15", "+15"):
        s = rep_["b_spine_pitch"][d]
        print(
            f"spine {d} deg: content lean {s['content_lean_change_deg']:+.1f}, input change "
            f"{s['input_change_rms_sd']:.2f} sd, code change {s['code_change_over_nn_scale']:.2f} "
            f"x nn, output lean {s['output_lean_change_deg']:+.2f}"
        )
    print("\n(c) F per unit style code")
    for g, r in rep_["c_style_sensitivity"]["groups"].items():
        print(
            f"{g:48s} jac {r['jacobian_rms_per_code_unit']:.4f}  "
            f"full {r['output_change_rms_full_step']:.3f}"
            f"  |dz| {r['code_distance_own_to_library']:.2f}"
        )
    c = rep_["c_added_lean"]
    print("\n(c) added lean (deg) per posture style; data = training walks, style over normal")
    print(f"{'group / measure':62s} " + " ".join(f"{s:>11s}" for s in ("normal", *POSTURE_STYLES)))
    for key, label in (("over_normal_deg", "neck"), ("chest_over_normal_deg", "chest")):
        cells = " ".join(f"{c['data'][s][key]:11.1f}" for s in ("normal", *POSTURE_STYLES))
        print(f"{'data (training walks), ' + label:62s} {cells}")
    measures = {
        "net_canonical": "network alone, canonical rig",
        "net_chest": "network alone, chest",
        "product_own_rig": "product, content's rig",
        "product_canonical": "product, canonical rig",
        "product_chest": "product, chest",
        "product_posture0_own_rig": "keep_posture 0, content's rig",
    }
    for g, r in c["groups"].items():
        own = r["network_own_code_lean_change_deg"]
        lean0 = r["content_lean_deg"]
        print(
            f"{g}: content lean {lean0['own_rig']:.1f} (own rig) {lean0['canonical']:.1f} "
            f"(canonical) {lean0['chest']:.1f} (chest); own-code decoding changes it by "
            f"{own['canonical']:+.1f} (canonical)"
        )
        for key, label in measures.items():
            cells = " ".join(f"{r['styles'][s][key]:11.1f}" for s in ("normal", *POSTURE_STYLES))
            print(f"{'  ' + label:62s} {cells}")
    print("\n(d) E_C input changed (network alone; nn ratio, own-code lean change, sad adds)")
    for g, r in rep_["d_input_intervention"]["groups"].items():
        for v, x in r.items():
            extra = ""
            if "library_lean_range_deg" in x:
                lo, hi = x["library_lean_range_deg"]
                extra = (
                    f"  library codes give {lo:.1f}..{hi:.1f} (content {x['content_lean_deg']:.1f})"
                )
            print(
                f"{g:38s} {v:30s} nn {x['nn_distance_ratio_median']:5.2f} own "
                f"{x['own_code_lean_change_deg']:+6.1f} sad {x['sad_added_lean_deg']:+5.1f}{extra}"
            )
    print("\n(d) normalised input")
    for g, r in rep_["d_input_range"]["groups"].items():
        sp = " ".join(f"{k} {v:.1f}" for k, v in r["spine_mean_rotation_from_training_deg"].items())
        print(
            f"{g:40s} ch>3sd {r['channels_clip_mean_beyond_3sd']:5.1f} entries>3sd "
            f"{r['share_entries_beyond_3sd']:.3f} max {r['max_abs_sd']:5.1f} | {sp}"
        )
    for g, r in rep_["d_retargeting"]["groups"].items():
        rt = r.get("round_trip_joint_rotation_error_deg")
        print(
            f"{g:40s} lean own {r['lean_own_rig_deg']:5.1f} canon {r['lean_canonical_deg']:5.1f} "
            f"fk {r['lean_network_fk_deg']:5.1f} "
            f"check {r['lean_check_shared_script_max_abs_diff_deg']:.3f}"
            + (f" round trip {rt:.2f} deg" if rt is not None else "")
        )


def plot(d: Diagnosis, folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = ["0.4", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:red"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    bins = np.linspace(-6, 6, 61)
    shown = [g for g in d.plots["z"] if g != "xia neutral sample"]  # a part of "xia samples"
    for g, c in zip(shown, colours, strict=True):
        z = d.plots["z"][g]
        ax[0].hist(np.clip(z, -6, 6), bins, density=True, histtype="step", color=c, label=g, lw=1.4)
    ax[0].set_yscale("log")
    ax[0].set_xlabel("E_C code entry, z-score against the training codes (clipped at 6)")
    ax[0].set_ylabel("density")
    ax[0].legend(fontsize=7)
    groups = shown
    ax[1].boxplot([d.plots["nn"][g] for g in groups], orientation="horizontal", tick_labels=groups)
    for k, g in enumerate(groups):
        v = d.plots["nn"][g]
        ax[1].plot(v, np.full(len(v), k + 1) + np.random.default_rng(k).uniform(-0.2, 0.2, len(v)),
                   ".", ms=2, color=colours[k % len(colours)], alpha=0.5)  # fmt: skip
    ax[1].axvline(1, color="k", lw=0.5)
    ax[1].set_xlabel("nearest training code's distance / held-out Bandai median")
    ax[1].tick_params(axis="y", labelsize=7)
    fig.suptitle("(a) Is E_C's content code out of its training range?")
    fig.tight_layout()
    first = folder / "where-the-style-goes-codes.png"
    fig.savefig(first, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    true = d.plots["probe"]["true"]
    for name, c in zip([k for k in d.plots["probe"] if k != "true"], colours[1:], strict=False):
        r2 = d.report["b_posture_probe"]["probes"][name]["r2"]
        ax[0].plot(true, d.plots["probe"][name], ".", ms=2, alpha=0.4, color=c,
                   label=f"{name.split(' (')[0]}: R2 {r2:.2f}")  # fmt: skip
    lim = [np.percentile(true, 0.5), np.percentile(true, 99.5)]
    ax[0].plot(lim, lim, "k-", lw=0.6)
    ax[0].set_xlabel("window lean (deg), held-out Bandai")
    ax[0].set_ylabel("probe's prediction (deg)")
    ax[0].legend(fontsize=7, markerscale=4)
    ax[0].set_title("(b) linear probes of the lean", fontsize=9)
    c, o = d.plots["fixed"]
    ax[1].plot(c, o, "o", ms=3)
    span = [min(c.min(), o.min()) - 1, max(c.max(), o.max()) + 1]
    ax[1].plot(span, span, "k:", lw=0.6, label="output = content")
    ax[1].set_xlim(span)
    ax[1].set_ylim(span)
    ax[1].set_aspect("equal")
    ax[1].legend(fontsize=7)
    slope = d.report["b_fixed_code"]["slope_output_on_content"]
    ax[1].set_xlabel("content lean (deg), held-out Bandai walks")
    ax[1].set_ylabel("output lean (deg), network alone")
    ax[1].set_title(f"(b) one fixed code ('normal'): slope {slope:.2f}", fontsize=9)
    ca = d.report["c_added_lean"]
    groups = ["bandai held-out normal walks", "xia samples"]
    width = 0.8 / (1 + 2 * len(groups))
    xs = np.arange(len(POSTURE_STYLES))
    ax[2].bar(xs, [ca["data"][s]["over_normal_deg"] for s in POSTURE_STYLES], width,
              color="k", label="training walks: style over normal")  # fmt: skip
    k = 1
    for g, col in zip(groups, ("tab:blue", "tab:red"), strict=True):
        for key, hatch, what in (
            ("net_canonical", "", "network alone (own code -> style)"),
            ("product_canonical", "//", "product, defaults (content -> output)"),
        ):
            vals = [ca["groups"][g]["styles"][s][key] for s in POSTURE_STYLES]
            ax[2].bar(xs + k * width, vals, width, color=col, hatch=hatch, label=f"{g}: {what}")
            k += 1
    ax[2].axhline(0, color="k", lw=0.5)
    ax[2].set_xticks(xs + 0.4 - width / 2, POSTURE_STYLES)
    ax[2].set_ylabel("added lean (deg)")
    ax[2].set_title("(c) lean added by the posture styles (neck, canonical rig)", fontsize=9)
    low = min(min(ca["groups"][g]["styles"][s]["product_canonical"] for s in POSTURE_STYLES)
              for g in groups)  # fmt: skip
    ax[2].set_ylim(bottom=low - 12)  # room for the legend below the bars
    ax[2].legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    second = folder / "where-the-style-goes-lean.png"
    fig.savefig(second, dpi=110)
    plt.close(fig)
    return [str(first), str(second)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=None, help="exported model folder (default bundled)")
    parser.add_argument("--data", default=str(ROOT / "cache/bandai.npz"), help="prepared cache")
    parser.add_argument("--samples", default=str(ROOT / "data/samples/bvh"), help="Xia BVHs")
    parser.add_argument(
        "-o", "--output", default=str(ROOT / "runs/style_diagnosis.json"), help="JSON out"
    )
    parser.add_argument("--figures", default=None, help="folder for the two PNG figures")
    parser.add_argument("--train-windows", type=int, default=6000, help="training windows used")
    parser.add_argument("--max-walks", type=int, default=None, help="cap on held-out walks")
    args = parser.parse_args(argv)
    t0 = time.time()
    mm, mm_path = shared_metrics()
    st = Stylizer.load(args.model, threads=1)
    prepared = load(args.data)
    styles = {c["name"]: c["style"] for c in prepared.meta["clips"]}

    walks = held_out_clips(prepared, None, keep=lambda c: c["content"].startswith("walk"))
    walks = [(n, styles[n], m) for n, m in walks]
    normal = [w for w in walks if w[1] == "normal"]
    if args.max_walks:  # a quick run: fewer walks, the normal ones first
        walks = (normal + [w for w in walks if w[1] != "normal"])[: args.max_walks]
        normal = normal[: max(2, args.max_walks // 4)]
    xia = [(n, "xia", bvh.load(Path(args.samples) / f"{n}.bvh")) for n in XIA]
    cmu = xia[0][2].skeleton
    wide = rescaled(normal[0][2].skeleton)
    contents = {
        "bandai held-out walks": walks,
        "bandai held-out normal walks": normal,
        "bandai normal walks -> CMU (Xia) rig": [
            (n, s, rigs.retarget(m, cmu)) for n, s, m in normal
        ],
        "bandai normal walks -> rescaled Bandai rig": [
            (n, s, rigs.retarget(m, wide)) for n, s, m in normal
        ],
        "xia samples": xia,
        "xia neutral sample": xia[:1],
    }
    print(f"{len(walks)} held-out walks ({len(normal)} normal), read in {time.time() - t0:.0f} s")
    d = Diagnosis(st, prepared, contents, cmu)
    d.mm = mm
    d.originals = {
        "bandai normal walks -> CMU (Xia) rig": [m for _, _, m in normal],
        "bandai normal walks -> rescaled Bandai rig": [m for _, _, m in normal],
    }
    for step in (
        lambda: d.training_codes(args.train_windows),
        d.code_range,
        d.posture_probe,
        d.fixed_code_decoding,
        d.spine_pitch,
        lambda: d.sensitivity(
            [
                "bandai held-out normal walks",
                "bandai normal walks -> CMU (Xia) rig",
                "bandai normal walks -> rescaled Bandai rig",
                "xia samples",
                "xia neutral sample",
            ]
        ),
        lambda: d.input_intervention(
            [
                "bandai held-out normal walks",
                "bandai normal walks -> CMU (Xia) rig",
                "xia samples",
                "xia neutral sample",
            ]
        ),
        d.input_range,
        d.retargeting,
    ):
        step()
        print(f"  ... {time.time() - t0:.0f} s")
    d.report["setup"] = {
        "model": str(st.model_dir),
        "lean_definition": mm_path,
        "groups": {g: [n for n, _, _ in c] for g, c in contents.items()},
        "rescaled_rig_bone_scale": RESCALE,
        "seconds": round(time.time() - t0, 1),
        "lean_check_outputs_max_abs_diff_deg": float(np.max(np.abs(d.lean_checks))),
        "input_check_product_vs_cache_max_abs": d.input_check,
    }
    print_tables(d.report)
    if args.figures:
        d.report["setup"]["figures"] = plot(d, Path(args.figures))
    Path(args.output).write_text(json.dumps(d.report, indent=1) + "\n")
    print(f"\nwrote {args.output} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
