"""Style transfer at inference time: numpy + onnxruntime only (the service never imports torch).

`Stylizer.load()` opens the bundled model (model/bundled/: four ONNX networks, model.json,
stats.npz and the named style library styles.json) and then:

- encodes a style code z_s (144,) from a 3D motion in any rig motion.rigs maps (E_S^3D), or
  from pose2d tracks (E_S^2D);
- transfers a content motion with a style code: F(E_C(content) | code), with the strength
  factor code = c_content + s (c_style - c_content) where c_content is E_S^3D of the content
  itself, the paper's foot-contact cleanup (contacts from the content input, before the
  warp) and its global velocity warp by V_sty / V_con (section 3.1);
- looks up, mixes (section 5.4) and ranks named library styles.

All network work happens in the canonical rig at the model's 30 fps; the result is
retargeted back onto the content's own skeleton and resampled to its frame time.
Bad input raises a subclass of motion.errors.InputError.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from model.runtime import representation as rep
from motion import rotations as R
from motion.errors import InputError
from motion.skeleton import Motion

BUNDLED_DIR = Path(__file__).resolve().parent.parent / "bundled"
NETWORKS = {
    "content_encoder": "content_encoder.onnx",
    "style_encoder_3d": "style_encoder_3d.onnx",
    "style_encoder_2d": "style_encoder_2d.onnx",
    "decoder": "decoder.onnx",
}
LIBRARY_FILE = "styles.json"
TRACKS_CLIP_STD = 3.0  # see style_code_from_tracks
# Below half a second at 30 fps the strided encoders see too little to say anything.
MIN_FRAMES = 16
# The warp factor is clamped: a near-static style clip (V_sty ~ 0) would otherwise freeze the
# output, and the paper's heuristic is only meant for moderate tempo changes.
WARP_RANGE = (0.5, 2.0)
class ModelInputError(InputError):
    """An input the model cannot use (too short, no visible joints, bad style code...)."""


class UnknownStyleError(ModelInputError, KeyError):
    """A style name that is not in the library."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class Stylizer:
    """The bundled (or any exported) model, ready to encode styles and transfer motions."""

    def __init__(self, model_dir: Path, sessions: dict, description: dict, stats: dict,
                 library: dict):
        self.model_dir = Path(model_dir)
        self.sessions = sessions
        self.description = description
        self.stats = stats
        self.fps = float(description["fps"])
        self.joints = tuple(description["rotation_joints"])
        self.parents = np.asarray(stats["parents"], dtype=np.int64)
        self.offsets = np.asarray(stats["offsets"], dtype=np.float64)
        self.style2d_joints = tuple(description["style2d_joints"])
        self.joints2d = np.asarray(stats["joints2d"], dtype=np.int64)
        self.library = library
        entries = library.get("styles", {})
        self.styles: list[str] = sorted(entries)
        self._codes = {k: np.asarray(v["code"], dtype=np.float32) for k, v in entries.items()}
        self._velocities = {k: v.get("velocity") for k, v in entries.items()}
        # E[V_2D / V_3D] of training clips under the training's random projections: a 2D view
        # loses the depth component of every joint's speed.
        self.velocity_2d_calibration = float(library.get("velocity_2d_calibration", 1.0))

    # --- loading ------------------------------------------------------------------------

    @classmethod
    def load(cls, model_dir: Path | str | None = None, threads: int | None = None) -> Stylizer:
        model_dir = Path(model_dir) if model_dir else BUNDLED_DIR
        if not (model_dir / "model.json").exists():
            raise FileNotFoundError(f"no model at {model_dir} (model.json missing)")
        description = json.loads((model_dir / "model.json").read_text())
        with np.load(model_dir / "stats.npz") as z:
            stats = {k: z[k] for k in z.files}
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
        files = description.get("export", {}).get("files", NETWORKS)
        sessions = {
            name: ort.InferenceSession(str(model_dir / files[name]), options,
                                       providers=["CPUExecutionProvider"])
            for name in NETWORKS
        }
        library_path = model_dir / LIBRARY_FILE
        library = json.loads(library_path.read_text()) if library_path.exists() else {}
        return cls(model_dir, sessions, description, stats, library)

    # --- the networks, batched ----------------------------------------------------------

    def run(self, network: str, **inputs: np.ndarray) -> np.ndarray:
        """One ONNX network on a batch: inputs named as in model/CONTRACT.md, (N, C, T)."""
        feed = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in inputs.items()}
        return self.sessions[network].run(None, feed)[0]

    # --- representations ----------------------------------------------------------------

    def canonical(self, motion: Motion) -> Motion:
        """The motion on the canonical rig at the model's frame rate."""
        from motion.resample import resample
        from motion.rigs import to_canonical

        if not isinstance(motion, Motion):
            raise ModelInputError("expected a Motion")
        # Resample first: retargeting is per frame, and the model runs at 30 fps anyway.
        canon = to_canonical(resample(motion, self.fps))
        if canon.num_frames < MIN_FRAMES:
            raise ModelInputError(
                f"the motion is too short: {motion.duration:.2f} s, the model needs at least "
                f"{MIN_FRAMES / self.fps:.2f} s"
            )
        if not (np.isfinite(canon.rotations).all() and np.isfinite(canon.root_translation).all()):
            raise ModelInputError("the motion has non-finite values")
        return canon

    def _model_indices(self, skeleton) -> list[int]:
        try:
            return [skeleton.index(n) for n in self.joints]
        except ValueError as exc:
            raise ModelInputError(f"canonical motion lacks a model joint: {exc}") from exc

    def model_rotations(self, canon: Motion) -> np.ndarray:
        """(T, J, 4) local rotations of the network's joints from a canonical motion: the
        21 body joints, the static `joint_Root` folded into Hips (rep.drop_static_root)."""
        body = rep.drop_static_root(canon)
        idx = self._model_indices(body.skeleton)
        return body.rotations[:, idx]

    def content_input(self, canon: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(network input (4J, T), facing yaw (T, 4), content features (T, 4J))."""
        features, yaw = rep.content_features(
            self.model_rotations(canon), self.parents, self.offsets, self.joints,
            reference=self.stats.get("content_reference"),
        )
        x = rep.normalise(features, self.stats["content_mean"], self.stats["content_std"])
        return x, yaw, features

    def positions_3d(self, features: np.ndarray) -> np.ndarray:
        """(T, J, 3) root-relative, facing-aligned joint positions (the 3D style input)."""
        return rep.positions_3d(features, self.parents, self.offsets)

    def style_input_3d(self, positions: np.ndarray) -> np.ndarray:
        return rep.normalise(positions.reshape(len(positions), -1), self.stats["pos3d_mean"],
                             self.stats["pos3d_std"])

    def style_input_2d(self, positions2d: np.ndarray, clip: float | None = None) -> np.ndarray:
        """Normalised 2D style input; `clip` bounds each channel to +-clip training stds."""
        x = rep.normalise(positions2d.reshape(len(positions2d), -1), self.stats["pos2d_mean"],
                          self.stats["pos2d_std"])
        return x if clip is None else np.clip(x, -clip, clip)

    # --- style codes --------------------------------------------------------------------

    def style_code_from_motion(self, motion: Motion) -> np.ndarray:
        """E_S^3D of a 3D motion in any mapped rig: (144,) float32."""
        canon = self.canonical(motion)
        _, _, features = self.content_input(canon)
        return self._code_3d(self.positions_3d(features))

    def _code_3d(self, positions: np.ndarray) -> np.ndarray:
        x = _even(self.style_input_3d(positions))
        return self.run("style_encoder_3d", positions3d=x[None])[0]

    def style_code_from_tracks(self, tracks) -> np.ndarray:
        """E_S^2D of pose2d tracks (a Tracks object, any source): (144,) float32."""
        positions2d = self.tracks_positions(tracks)
        # Detected keypoints can stray far outside anything the encoder saw in training (a
        # misplaced hip, a wrist swap); bounding each channel keeps one joint from
        # dominating the code.
        x = _even(self.style_input_2d(positions2d, clip=TRACKS_CLIP_STD))
        return self.run("style_encoder_2d", positions2d=x[None])[0]

    def tracks_positions(self, tracks) -> np.ndarray:
        """(T, J2, 2) 2D style input from tracks: the model's 2D joints at its frame rate,
        gaps filled, root-relative, y up, scaled from pixels to the training's scale (the
        training samples projection scales 0.8-1.2, so the size estimate need only be
        roughly right)."""
        from pose2d.joints import STYLE_JOINTS, style_input

        try:
            pixels, confidence = style_input(_without_unseen_keypoints(tracks), fps=self.fps)
        except KeyError as exc:
            raise ModelInputError(f"the tracks lack a joint the style encoder needs: {exc}") \
                from exc
        order = [STYLE_JOINTS.index(n) for n in self.style2d_joints]
        pixels, confidence = pixels[:, order], confidence[:, order]
        if len(pixels) < MIN_FRAMES:
            raise ModelInputError(
                f"the tracks have {len(pixels)} usable frames at {self.fps:g} fps; the model "
                f"needs at least {MIN_FRAMES}"
            )
        pixels = _fill_gaps(pixels, confidence > 0, self.style2d_joints)
        xy = rep.style_2d_from_tracks(pixels, self.style2d_joints,
                                      float(self.stats["pos2d_scale_reference"]))
        return self.match_rig_joints(xy)

    def match_rig_joints(self, xy: np.ndarray) -> np.ndarray:
        """Move the two 2D joints a detector cannot see where the training's rig had them.

        In training, the root is the rig's Hips joint, ~2 cm above the midpoint of the two
        thigh joints, and the Neck joint sits above the midpoint of the shoulders. A detector
        gives those midpoints instead (its hip centre; OpenPose's neck, or BlazePose's mean
        shoulder). The encoder is very sensitive to both: the thighs' height below the root
        varies by only ~0.4 cm in training, so normalisation turns a 2 cm shift into 5 std;
        on rendered tracks of held-out clips, the midpoints alone put the 2D code farther
        from its own 3D code than codes of different clips are from each other. So: root =
        thigh midpoint + the training's mean (Hips - thigh midpoint), Neck = shoulder
        midpoint + the training's mean (Neck - shoulder midpoint), both from `pos2d_mean`.
        """
        names = list(self.style2d_joints)
        mean = np.asarray(self.stats["pos2d_mean"]).reshape(-1, 2)

        def midpoint(a, b, of):
            return 0.5 * (of[:, names.index(a)] + of[:, names.index(b)])

        hips = midpoint("UpperLeg_L", "UpperLeg_R", xy) - midpoint("UpperLeg_L", "UpperLeg_R",
                                                                    mean[None])
        out = xy - hips[:, None]
        out[:, names.index("Hips")] = 0.0
        neck = names.index("Neck")
        out[:, neck] = midpoint("UpperArm_L", "UpperArm_R", out) + (
            mean[neck] - midpoint("UpperArm_L", "UpperArm_R", mean[None]))
        return out.astype(np.float32)

    # --- velocity factors (paper eq. 2) -------------------------------------------------

    def style_velocity_from_motion(self, motion: Motion) -> float:
        """V of a 3D motion (paper eq. 2): mean over frames of the fastest joint relative to
        the root, in the facing-aligned frame, in canonical leg lengths per second."""
        canon = self.canonical(motion)
        _, _, features = self.content_input(canon)
        return self._velocity(self.positions_3d(features))

    def style_velocity_from_tracks(self, tracks) -> float:
        """V of 2D tracks in the same unit, divided by the 2D/3D calibration of the library."""
        return self._velocity(self.tracks_positions(tracks)) / self.velocity_2d_calibration

    def _velocity(self, positions: np.ndarray) -> float:
        """V of root-relative positions (T, J, 2 or 3) in the model skeleton's units. Every
        V here (content, 3D and 2D styles, the library) is measured this one way, so their
        ratios are meaningful."""
        root = 0 if positions.shape[-1] == 3 else self.style2d_joints.index("Hips")
        return velocity_factor(positions, self.fps, self.leg_length, root)

    @property
    def leg_length(self) -> float:
        """The canonical rig's leg length (motion.rigs): the unit of every V."""
        from motion.rigs import CANONICAL, leg_length

        return float(leg_length(CANONICAL))

    # --- the library ----------------------------------------------------------------------

    def library_code(self, style: str) -> np.ndarray:
        if style not in self._codes:
            raise UnknownStyleError(
                f"unknown style {style!r}; the library has: {', '.join(self.styles)}"
            )
        return self._codes[style].copy()

    def library_velocity(self, style: str) -> float | None:
        """The mean velocity factor of the style's training clips (None if not recorded)."""
        self.library_code(style)  # same error for an unknown name
        v = self._velocities.get(style)
        return None if v is None else float(v)

    def nearest_styles(self, code, k: int = 3) -> list[tuple[str, float]]:
        """The k library styles nearest to `code`, by Euclidean distance, nearest first."""
        code = self._check_code(code)
        dist = sorted((float(np.linalg.norm(code - c)), n) for n, c in self._codes.items())
        return [(n, d) for d, n in dist[: max(0, int(k))]]

    def mix(self, codes: list[np.ndarray], weights: list[float]) -> np.ndarray:
        """Linear interpolation of style codes (section 5.4); weights are normalised to sum 1."""
        if len(codes) == 0 or len(codes) != len(weights):
            raise ModelInputError("mix needs as many weights as codes, at least one")
        w = np.asarray(weights, dtype=np.float64)
        if not np.isfinite(w).all() or abs(w.sum()) < 1e-9:
            raise ModelInputError("mix weights must be finite and must not sum to zero")
        stacked = np.stack([self._check_code(c) for c in codes]).astype(np.float64)
        return (w[:, None] * stacked).sum(0).astype(np.float32) / np.float32(w.sum())

    def _check_code(self, code) -> np.ndarray:
        code = np.asarray(code, dtype=np.float32).reshape(-1)
        size = self.sessions["decoder"].get_inputs()[1].shape[1]
        if isinstance(size, int) and code.shape != (size,):
            raise ModelInputError(f"a style code has {size} values, got {code.size}")
        if not np.isfinite(code).all():
            raise ModelInputError("the style code has non-finite values")
        return code

    # --- transfer -------------------------------------------------------------------------

    def transfer(self, content: Motion, style_code: np.ndarray, *, strength: float = 1.0,
                 foot_fix: bool = True, velocity_warp: bool = True,
                 style_velocity: float | None = None) -> tuple[Motion, dict]:
        """The content performed in the style of `style_code`, in the content's own rig and
        frame time, and an info dict (timings per stage in ms, velocity factors, ...).

        velocity_warp needs `style_velocity` (V of the style input, from
        style_velocity_from_motion / _from_tracks / library_velocity); without it the warp is
        skipped and info says so.
        """
        from motion.resample import resample
        from motion.rigs import CANONICAL_NAMES, retarget

        if not np.isfinite(strength):
            raise ModelInputError("strength must be a finite number")
        style_code = self._check_code(style_code)
        timings: dict[str, float] = {}
        info: dict = {"timings_ms": timings, "strength": float(strength)}
        clock = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[stage] = round(1000.0 * (now - clock), 2)
            clock = now

        start = clock
        canon = self.canonical(content)
        lap("to_canonical")

        x, yaw, features = self.content_input(canon)
        positions = self.positions_3d(features)
        own_code = self._code_3d(positions)
        code = own_code + np.float32(strength) * (style_code - own_code)
        lap("encode")

        t = x.shape[1]
        content_code = self.run("content_encoder", content=_even(x)[None])
        y = self.run("decoder", content_code=content_code, style_code=code[None])[0][:, :t]
        out_features = rep.denormalise(y, self.stats["content_mean"], self.stats["content_std"])
        out = self._canonical_motion(canon, rep.rotations_from_features(out_features, yaw))
        lap("decode")

        if foot_fix:
            out, fix_info = _fix_feet(canon, out)
            info["foot_fix"] = fix_info
            lap("foot_fix")
        else:
            info["foot_fix"] = "off"

        v_con = self._velocity(positions)
        info["velocity_content"] = v_con
        if velocity_warp and style_velocity is not None:
            if not (np.isfinite(style_velocity) and style_velocity > 0):
                raise ModelInputError("style_velocity must be a positive number")
            target = v_con + strength * (float(style_velocity) - v_con)
            raw = target / max(v_con, 1e-9)
            factor = float(np.clip(raw, *WARP_RANGE))
            out = _time_warp(out, factor)
            info.update(velocity_style=float(style_velocity), warp_factor=factor,
                        warp_factor_unclamped=float(raw))
            lap("velocity_warp")
        else:
            info["warp_factor"] = 1.0
            info["velocity_warp"] = "off" if not velocity_warp else "skipped: no style velocity"

        if content.skeleton.names != CANONICAL_NAMES:
            out = retarget(out, content.skeleton)
        else:
            out = out.copy(skeleton=content.skeleton)
        out = resample(out, content.fps)
        if info["warp_factor"] == 1.0:
            out = _match_length(out, content.num_frames)
        out.frame_time = content.frame_time
        lap("to_content_rig")
        timings["total"] = round(1000.0 * (time.perf_counter() - start), 2)
        info["frames_in"] = content.num_frames
        info["frames_out"] = out.num_frames
        if not (np.isfinite(out.rotations).all() and np.isfinite(out.root_translation).all()):
            raise RuntimeError("transfer produced non-finite values")  # a bug, not bad input
        return out, info

    def _canonical_motion(self, canon: Motion, q: np.ndarray) -> Motion:
        """`canon` with the network joints' rotations replaced by q: the inverse of
        model_rotations. Unlike rep.add_static_root it keeps the content's own skeleton and
        animated translations (a Bandai content comes back bit for bit in its rig), and the
        root path stays the content's, as the paper does."""
        idx = self._model_indices(canon.skeleton)
        out = canon.copy()
        parent = canon.skeleton.parents[idx[0]]
        if parent >= 0:  # undo the fold of joint_Root into Hips
            q = q.copy()
            q[:, 0] = R.multiply(R.inverse(_global_rotation(canon, parent)), q[:, 0])
        out.rotations[:, idx] = q
        return out


# --- helpers ---------------------------------------------------------------------------------


def velocity_factor(positions: np.ndarray, fps: float, unit: float, root: int = 0) -> float:
    """Paper eq. 2 (motion.velocity) of positions (T, J, 2 or 3) at `fps`, in `unit`s per
    second, relative to joint `root`."""
    from motion.velocity import velocity_factor_positions

    return velocity_factor_positions(positions, 1.0 / fps, root=root, scale=unit)


def _global_rotation(motion: Motion, joint: int) -> np.ndarray:
    """(T, 4) global rotation of one joint (product along its chain)."""
    chain = []
    while joint >= 0:
        chain.append(joint)
        joint = motion.skeleton.parents[joint]
    q = R.identity((motion.num_frames,))
    for j in reversed(chain):
        q = R.multiply(q, motion.rotations[:, j])
    return q


def _even(x: np.ndarray, multiple: int = 4) -> np.ndarray:
    """(C, T) padded at the end to a multiple of 4 frames by repeating the last frame: the
    strided convs halve T, and F doubles it back (model/CONTRACT.md)."""
    pad = -x.shape[1] % multiple
    return x if pad == 0 else np.concatenate([x, np.repeat(x[:, -1:], pad, axis=1)], axis=1)


def _fill_gaps(points: np.ndarray, valid: np.ndarray, names) -> np.ndarray:
    """Linear interpolation over time of each joint's missing frames (held at the ends)."""
    out = points.astype(np.float64).copy()
    frames = np.arange(len(points))
    for j in range(points.shape[1]):
        ok = valid[:, j]
        if not ok.any():
            raise ModelInputError(f"the joint {names[j]} is never visible in the tracks")
        if not ok.all():
            for d in range(points.shape[2]):
                out[:, j, d] = np.interp(frames, frames[ok], points[ok, j, d])
    return out


def _without_unseen_keypoints(tracks):
    """The tracks without keypoints the detector never found (e.g. the far ear in a side
    view), so that pose2d's joint table falls back to its next recipe (the nose for the
    head) instead of leaving that style joint empty for the whole clip."""
    from dataclasses import replace

    seen = np.isfinite(tracks.keypoints[..., 0]) & (np.nan_to_num(tracks.keypoints[..., 2]) > 0)
    keep = np.flatnonzero(seen.any(axis=0))
    if len(keep) == len(tracks.joints):
        return tracks
    return replace(tracks, joints=tuple(tracks.joints[i] for i in keep),
                   keypoints=tracks.keypoints[:, keep])


def _match_length(motion: Motion, frames: int) -> Motion:
    """Crop or extend (holding the last frame) to exactly `frames` frames: the round trip
    through 30 fps can gain or lose a frame at the end."""
    n = motion.num_frames
    if n == frames:
        return motion
    idx = np.minimum(np.arange(frames), n - 1)
    return Motion(motion.skeleton, motion.rotations[idx], motion.root_translation[idx],
                  motion.frame_time,
                  None if motion.translations is None else motion.translations[idx])


def _fix_feet(content: Motion, output: Motion) -> tuple[Motion, dict]:
    """The paper's foot-contact cleanup with contacts from the content input."""
    from motion.contacts import foot_contacts
    from motion.foot_cleanup import fix_foot_contacts

    contacts = foot_contacts(content)  # (T, 4): left ankle, left toes, right ankle, right toes
    fixed = fix_foot_contacts(output, contacts)
    return fixed, {"contact_share": [round(float(v), 3) for v in contacts.mean(axis=0)]}


def _time_warp(motion: Motion, factor: float) -> Motion:
    """Global velocity warp: played `factor` = V_sty / V_con times faster (motion.velocity)."""
    from motion.velocity import time_warp

    return time_warp(motion, factor)
