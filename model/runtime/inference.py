"""The trained model at inference time: numpy + onnxruntime only (the service never imports torch).

`Stylizer.load()` opens the bundled model (model/bundled/: four ONNX networks, model.json,
stats.npz and the named style library styles.json) and then:

- encodes a style code z_s (144,) from a 3D motion in any rig motion.rigs maps (E_S^3D), or
  from 2D style positions (E_S^2D; model/pipeline.py makes them from pose2d tracks);
- transfers a content motion with a style code (model/runtime/transfer.py, step by step);
- looks up, mixes (section 5.4) and ranks named library styles (model/runtime/library.py).

All network work happens in the canonical rig at the model's 30 fps; the result is
retargeted back onto the content's own skeleton and resampled to its frame time.
Bad input raises a subclass of motion.errors.InputError.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np

from model.runtime import aggregate as agg
from model.runtime import representation as rep
from model.runtime import transfer as steps
from model.runtime.aggregate import Aggregate
from model.runtime.errors import ModelInputError, UnknownStyleError
from model.runtime.library import LIBRARY_FILE, StyleLibrary
from model.runtime.modulation import split_decoder
from model.runtime.timeline import Timeline
from model.runtime.variations import ContentNoise
from motion import rotations as R
from motion.onnx_session import open_session
from motion.resample import resample
from motion.rigs import CANONICAL, leg_length, to_canonical
from motion.skeleton import Motion
from motion.velocity import velocity_factor_positions

__all__ = [
    "BUNDLED_DIR",
    "LIBRARY_FILE",
    "ModelInputError",
    "Stylizer",
    "UnknownStyleError",
    "velocity_factor",
]

BUNDLED_DIR = Path(__file__).resolve().parent.parent / "bundled"
NETWORKS = {
    "content_encoder": "content_encoder.onnx",
    "style_encoder_3d": "style_encoder_3d.onnx",
    "style_encoder_2d": "style_encoder_2d.onnx",
    "decoder": "decoder.onnx",
}
TRACKS_CLIP_STD = 3.0  # see code_2d (models before the detector format only)
DETECTOR_FORMAT = "detector-v1"  # model.json style2d_format of a detector-trained E_S^2D
# Below half a second at 30 fps the strided encoders see too little to say anything.
MIN_FRAMES = 16
WARP_RANGE = steps.WARP_RANGE


class Stylizer:
    """The bundled (or any exported) model, ready to encode styles and transfer motions."""

    def __init__(
        self, model_dir: Path, sessions: dict, description: dict, stats: dict, library: StyleLibrary
    ):
        self.model_dir = Path(model_dir)
        self.sessions = sessions
        self.description = description
        self.stats = stats
        self.fps = float(description["fps"])
        self.window = int(description.get("window", 32))  # frames of a training window
        self.joints = tuple(description["rotation_joints"])
        self.parents = np.asarray(stats["parents"], dtype=np.int64)
        self.offsets = np.asarray(stats["offsets"], dtype=np.float64)
        self.style2d_joints = tuple(description["style2d_joints"])
        self.joints2d = np.asarray(stats["joints2d"], dtype=np.int64)
        self.library = library
        self.styles: list[str] = library.names
        self.velocity_2d_calibration = library.velocity_2d_calibration
        self._split: dict = {}  # the decoder split at its modulation, made on first use
        self._split_lock = threading.Lock()
        self.threads: int | None = None

    # --- loading ------------------------------------------------------------------------

    @classmethod
    def load(cls, model_dir: Path | str | None = None, threads: int | None = None) -> Stylizer:
        model_dir = Path(model_dir) if model_dir else BUNDLED_DIR
        if not (model_dir / "model.json").exists():
            raise FileNotFoundError(f"no model at {model_dir} (model.json missing)")
        description = json.loads((model_dir / "model.json").read_text())
        with np.load(model_dir / "stats.npz") as z:
            stats = {k: z[k] for k in z.files}
        files = description.get("export", {}).get("files", NETWORKS)
        sessions = {name: open_session(model_dir / files[name], threads) for name in NETWORKS}
        stylizer = cls(model_dir, sessions, description, stats, StyleLibrary.load(model_dir))
        stylizer.threads = threads
        return stylizer

    # --- the networks, batched ----------------------------------------------------------

    def run(self, network: str, **inputs: np.ndarray) -> np.ndarray:
        """One ONNX network on a batch: inputs named as in model/CONTRACT.md, (N, C, T)."""
        feed = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in inputs.items()}
        return self.sessions[network].run(None, feed)[0]

    def modulated_sessions(self) -> dict:
        """{"mlp", "modulated"}: the decoder split at its style modulation
        (model/runtime/modulation.py), from the loaded decoder's own file, made once."""
        with self._split_lock:
            if not self._split:
                files = self.description.get("export", {}).get("files", NETWORKS)
                split = split_decoder((self.model_dir / files["decoder"]).read_bytes())
                self._split = {
                    "mlp": open_session(split.mlp, self.threads),
                    "modulated": open_session(split.modulated, self.threads),
                }
            return self._split

    def decode_frames(self, content_code: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """F(content_code | a style code per frame): content_code (1, 144, T/2) from E_C,
        codes (T', 144) one per frame at the model's rate (T' <= T; the last is held to
        T); (84, T) normalised rotations, as the decoder's. The AdaIN parameters of each of
        F's half-rate steps come from the mean code of the two frames it spans."""
        sessions = self.modulated_sessions()
        half = content_code.shape[2]
        index = np.minimum(np.arange(2 * half), len(codes) - 1)
        per_step = codes[index].reshape(half, 2, -1).mean(axis=1)
        feed = {"style_code": np.ascontiguousarray(per_step, dtype=np.float32)}
        adain = sessions["mlp"].run(None, feed)[0]  # (T/2, P)
        feed = {
            "content_code": np.ascontiguousarray(content_code, dtype=np.float32),
            "adain": np.ascontiguousarray(adain.T[None], dtype=np.float32),
        }
        return sessions["modulated"].run(None, feed)[0][0]

    # --- representations ----------------------------------------------------------------

    def canonical(self, motion: Motion, name_map: dict[str, str] | None = None) -> Motion:
        """The motion on the canonical rig at the model's frame rate (name_map: its rig's
        {canonical joint: joint} where the joint names are not a known convention)."""
        if not isinstance(motion, Motion):
            raise ModelInputError("expected a Motion")
        # Resample first: retargeting is per frame, and the model runs at 30 fps anyway.
        canon = to_canonical(resample(motion, self.fps), name_map)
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
            self.model_rotations(canon),
            self.parents,
            self.offsets,
            self.joints,
            reference=self.stats.get("content_reference"),
        )
        x = rep.normalise(features, self.stats["content_mean"], self.stats["content_std"])
        return x, yaw, features

    def positions_3d(self, features: np.ndarray) -> np.ndarray:
        """(T, J, 3) root-relative, facing-aligned joint positions (the 3D style input)."""
        return rep.positions_3d(features, self.parents, self.offsets)

    def style_input_3d(self, positions: np.ndarray) -> np.ndarray:
        return rep.normalise(
            positions.reshape(len(positions), -1), self.stats["pos3d_mean"], self.stats["pos3d_std"]
        )

    def style_input_2d(self, positions2d: np.ndarray, clip: float | None = None) -> np.ndarray:
        """Normalised 2D style input; `clip` bounds each channel to +-clip training stds."""
        x = rep.normalise(
            positions2d.reshape(len(positions2d), -1),
            self.stats["pos2d_mean"],
            self.stats["pos2d_std"],
        )
        return x if clip is None else np.clip(x, -clip, clip)

    # --- style from a 3D motion (E_S^3D) -------------------------------------------------

    def style_from_motion(
        self, motion: Motion, name_map: dict[str, str] | None = None
    ) -> tuple[np.ndarray, float]:
        """(E_S^3D code (144,) float32, velocity factor V) of a motion in any mapped rig,
        from one retargeting of it."""
        positions = self._style_positions_3d(motion, name_map)
        return self.code_3d(positions), self.velocity(positions)

    def style_code_from_motion(self, motion: Motion) -> np.ndarray:
        return self.code_3d(self._style_positions_3d(motion))

    def style_velocity_from_motion(self, motion: Motion) -> float:
        """V of a 3D motion (paper eq. 2): mean over frames of the fastest joint relative to
        the root, in the facing-aligned frame, in canonical leg lengths per second."""
        return self.velocity(self._style_positions_3d(motion))

    def _style_positions_3d(self, motion: Motion, name_map=None) -> np.ndarray:
        _, _, features = self.content_input(self.canonical(motion, name_map))
        return self.positions_3d(features)

    def code_3d(self, positions: np.ndarray) -> np.ndarray:
        """E_S^3D of 3D style positions (T, J, 3)."""
        x = steps.even_frames(self.style_input_3d(positions))
        return self.run("style_encoder_3d", positions3d=x[None])[0]

    # --- style from 2D keypoints (E_S^2D) -------------------------------------------------

    def positions_2d(self, pixels: np.ndarray, seen: np.ndarray, names) -> np.ndarray:
        """(T, J2, 2) 2D style positions from keypoint pixels (T, len(names), 2) at the
        model's frame rate (`seen` marks detected ones): the model's 2D joints, gaps filled,
        root-relative, y up, scaled from pixels to the training's scale (the training
        samples projection scales 0.8-1.2, so the size estimate need only be roughly right)."""
        order = [list(names).index(n) for n in self.style2d_joints]
        pixels, seen = pixels[:, order], seen[:, order]
        if len(pixels) < MIN_FRAMES:
            raise ModelInputError(
                f"the tracks have {len(pixels)} usable frames at {self.fps:g} fps; the model "
                f"needs at least {MIN_FRAMES}"
            )
        for j, name in enumerate(self.style2d_joints):
            if not seen[:, j].any():
                raise ModelInputError(f"the joint {name} is never visible in the tracks")
        xy = rep.style_positions_from_pixels(
            pixels, seen, self.style2d_joints, float(self.stats["pos2d_scale_reference"])
        )
        return self.model_2d(xy)

    def model_2d(self, xy: np.ndarray) -> np.ndarray:
        """2D style positions of detected keypoints as this model's E_S^2D takes them: as
        they are for a model trained on what a detector sees; with the hips and neck moved
        to the rig's joints (match_rig_joints) for the first model, trained on those."""
        return xy.astype(np.float32) if self.detector_format else self.match_rig_joints(xy)

    @property
    def detector_format(self) -> bool:
        """E_S^2D was trained on detector-format views (model.json `style2d_format`,
        model/training/detector_views.py): no re-rooting or clipping of tracks."""
        return self.description.get("style2d_format") == DETECTOR_FORMAT

    def code_2d(self, positions2d: np.ndarray) -> np.ndarray:
        """E_S^2D of 2D style positions (T, J2, 2)."""
        # Detected keypoints can stray far outside anything the encoder saw in training (a
        # misplaced hip, a wrist swap); bounding each channel keeps one joint from
        # dominating the code.
        clip = None if self.detector_format else TRACKS_CLIP_STD
        x = steps.even_frames(self.style_input_2d(positions2d, clip=clip))
        return self.run("style_encoder_2d", positions2d=x[None])[0]

    def code_2d_windows(self, positions2d: np.ndarray, confidence: np.ndarray) -> Aggregate:
        """The robust code of a clip's 2D style positions (T, J2, 2) from its training-size
        windows, weighted by the keypoint confidence (T, J2) of their frames
        (model/runtime/aggregate.py). ModelInputError when no window is usable."""
        window, step = int(self.description["window"]), int(self.description["step"])
        if len(positions2d) < MIN_FRAMES:
            raise ModelInputError(
                f"too little usable motion: {len(positions2d)} frames at {self.fps:g} fps, "
                f"the model needs at least {MIN_FRAMES} ({MIN_FRAMES / self.fps:.2f} s)"
            )
        clip = None if self.detector_format else TRACKS_CLIP_STD
        x = self.style_input_2d(positions2d, clip=clip)  # (C, T)
        starts = agg.window_starts(x.shape[1], window, step)
        size = min(window, x.shape[1]) // 2 * 2
        batch = np.stack([x[:, s : s + size] for s in starts])
        codes = self.run("style_encoder_2d", positions2d=batch)
        frame_conf = np.asarray(confidence, dtype=np.float64).mean(axis=1)
        window_conf = np.array([frame_conf[s : s + size].mean() for s in starts])
        result = agg.aggregate(codes, window_conf)
        if result is None:
            raise ModelInputError(
                "too little usable motion: no half second of the clip has keypoints with a "
                f"mean confidence of {agg.MIN_WINDOW_CONFIDENCE} or more"
            )
        return result

    def velocity_2d(self, positions2d: np.ndarray) -> float:
        """V of 2D style positions in the unit of V in 3D: divided by the library's 2D/3D
        calibration."""
        return self.velocity(positions2d) / self.velocity_2d_calibration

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

        hips = midpoint("UpperLeg_L", "UpperLeg_R", xy) - midpoint(
            "UpperLeg_L", "UpperLeg_R", mean[None]
        )
        out = xy - hips[:, None]
        out[:, names.index("Hips")] = 0.0
        neck = names.index("Neck")
        out[:, neck] = midpoint("UpperArm_L", "UpperArm_R", out) + (
            mean[neck] - midpoint("UpperArm_L", "UpperArm_R", mean[None])
        )
        return out.astype(np.float32)

    # --- velocity factors (paper eq. 2) -------------------------------------------------

    def velocity(self, positions: np.ndarray) -> float:
        """V of root-relative positions (T, J, 2 or 3) in the model skeleton's units. Every
        V here (content, 3D and 2D styles, the library) is measured this one way, so their
        ratios are meaningful."""
        root = 0 if positions.shape[-1] == 3 else self.style2d_joints.index("Hips")
        return velocity_factor(positions, self.fps, self.leg_length, root)

    @property
    def leg_length(self) -> float:
        """The canonical rig's leg length (motion.rigs): the unit of every V."""
        return float(leg_length(CANONICAL))

    # --- style codes and the library ----------------------------------------------------------

    def library_code(self, style: str) -> np.ndarray:
        return self.library.code(style)

    def library_velocity(self, style: str) -> float | None:
        return self.library.velocity(style)

    def nearest_styles(self, code, k: int = 3) -> list[tuple[str, float]]:
        """The k library styles nearest to `code`, by Euclidean distance, nearest first."""
        return self.library.nearest(self.check_code(code), k)

    def mix(self, codes: list[np.ndarray], weights: list[float]) -> np.ndarray:
        """Linear interpolation of style codes (section 5.4); weights are normalised to sum 1."""
        if len(codes) == 0 or len(codes) != len(weights):
            raise ModelInputError("mix needs as many weights as codes, at least one")
        w = np.asarray(weights, dtype=np.float64)
        if not np.isfinite(w).all() or abs(w.sum()) < 1e-9:
            raise ModelInputError("mix weights must be finite and must not sum to zero")
        stacked = np.stack([self.check_code(c) for c in codes]).astype(np.float64)
        return (w[:, None] * stacked).sum(0).astype(np.float32) / np.float32(w.sum())

    def check_code(self, code) -> np.ndarray:
        """`code` as a (144,) float32 style code, or ModelInputError."""
        code = np.asarray(code, dtype=np.float32).reshape(-1)
        size = self.sessions["decoder"].get_inputs()[1].shape[1]
        if isinstance(size, int) and code.shape != (size,):
            raise ModelInputError(f"a style code has {size} values, got {code.size}")
        if not np.isfinite(code).all():
            raise ModelInputError("the style code has non-finite values")
        return code

    # --- transfer -------------------------------------------------------------------------

    def transfer(
        self,
        content: Motion,
        style_code: np.ndarray | Timeline,
        *,
        strength: float = 1.0,
        foot_fix: bool = True,
        velocity_warp: bool = False,
        style_velocity: float | None = None,
        residual: float = steps.CONTENT_RESIDUAL,
        stages: dict[str, Motion] | None = None,
        name_map: dict[str, str] | None = None,
        smoothing: float = steps.OUTPUT_SMOOTHING,
        noise: ContentNoise | None = None,
        posture: float | None = None,
    ) -> tuple[Motion, dict]:
        """The content performed in the style of `style_code`, in the content's own rig and
        frame time, and an info dict (timings per stage in ms, velocity factors, ...).

        The strength factor: code = c_content + s (c_style - c_content), c_content being
        E_S^3D of the content itself; s in [0, 2], above 1 an exaggeration: the code goes on
        along the same line, the residual's weights stay at their s = 1 values
        (steps.decode). velocity_warp needs `style_velocity` (V of the style
        input: style_from_motion, velocity_2d or library_velocity); without it the warp is
        skipped and info says so. residual: the weight of the content residual (0: the
        decoder's output alone, as in the paper; 1: only what the decoder changes, applied to
        the content). posture: the same for its slow part, the take's own posture (1: kept
        whatever the style, 0: the style's typical posture; None: the residual's weight).
        smoothing: sigma in frames of the low-pass on the decoder's output (0: none).
        stages: filled with the motion after each step. name_map: the content rig's
        {canonical joint: joint}, for names no registry entry knows. noise: a variation's
        content noise (model/runtime/variations.py ContentNoise), None for none. The steps:
        model/runtime/transfer.py.
        """
        return steps.transfer(
            self,
            content,
            style_code,
            strength=strength,
            foot_fix=foot_fix,
            velocity_warp=velocity_warp,
            style_velocity=style_velocity,
            residual=residual,
            stages=stages,
            name_map=name_map,
            smoothing=smoothing,
            noise=noise,
            posture=posture,
        )

    def canonical_motion(self, canon: Motion, q: np.ndarray) -> Motion:
        """`canon` with the network joints' rotations replaced by q: the inverse of
        model_rotations. Unlike rep.add_static_root it keeps the content's own skeleton and
        animated translations (a Bandai content comes back bit for bit in its rig), and the
        root path stays the content's, as the paper does."""
        idx = self._model_indices(canon.skeleton)
        out = canon.copy()
        parent = canon.skeleton.parents[idx[0]]
        if parent >= 0:  # undo the fold of joint_Root into Hips
            q = q.copy()
            q[:, 0] = R.multiply(R.inverse(steps.global_rotation(canon, parent)), q[:, 0])
        out.rotations[:, idx] = q
        return out


def velocity_factor(positions: np.ndarray, fps: float, unit: float, root: int = 0) -> float:
    """Paper eq. 2 (motion.velocity) of positions (T, J, 2 or 3) at `fps`, in `unit`s per
    second, relative to joint `root`."""
    return velocity_factor_positions(positions, 1.0 / fps, root=root, scale=unit)
