"""A content motion and a style code -> the stylized motion, step by step (paper section 3).

    canonical        content motion -> the canonical rig at the model's 30 fps (Stylizer)
    encode_content   -> network input, facing, 3D style input, the content's own style code
    decode           F(E_C(content) | code) -> a canonical motion, with the content's path;
                     with the content residual, only what F changes is applied to the content
    fix_feet         the paper's foot-contact cleanup, contacts from the content input
    warp_velocity    the global velocity warp by V_sty / V_con (eq. 2)
    to_content_rig   back onto the content's own skeleton and frame time

`transfer` runs them in that order. The steps take a Stylizer (model/runtime/inference.py)
for its networks and statistics.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from model.runtime import representation as rep
from model.runtime.errors import ModelInputError
from model.runtime.timeline import Timeline
from model.runtime.timings import Timings
from model.runtime.variations import ContentNoise
from motion import rotations as R
from motion.contacts import contacts_from_positions
from motion.foot_cleanup import fix_foot_contacts
from motion.kinematics import forward_kinematics
from motion.resample import resample
from motion.rigs import CANONICAL_NAMES, FEET, leg_length, retarget
from motion.skeleton import Motion
from motion.velocity import time_warp

# Weight of the content residual at full strength (see decode): 1 applies to the content
# exactly what the decoder changes between its reconstruction and its translation, 0 is the
# decoder's output alone (the paper). Measured on the held-out takes (model/README.md): 1 keeps
# posture and smoothness best but weakens the style (style accuracy 0.58 against 0.78); 0.5
# keeps most of the style (0.70) and halves the reconstruction error. Lower strengths take
# out more of the error, so that strength 0 gives the content back exactly.
CONTENT_RESIDUAL = 0.5

# Weight at full strength of the residual's slow part, the take's own posture (see decode):
# the decoder gives every take its style's typical posture (model/README.md, "Where the
# posture goes"), so a take's own lean or hunch is in its reconstruction error, most of that
# error being such a slow offset. 1 keeps the take's posture against its style's typical one
# whatever the target style, 0 gives the target style's typical posture. Measured on the
# held-out takes (model/README.md, "The take's posture apart from its motion"): this weight,
# not the motion's, trades style for reconstruction (at a motion weight of 0.5: posture 1,
# style accuracy 0.59 and 2.8 cm; 0.5, 0.71 and 3.9 cm; 0, 0.79 and 5.6 cm). The default is
# the residual's own weight: one turn by the whole error, as before the split (the default
# of TransferOptions.keep_posture; Stylizer.transfer's posture=None follows its residual).
CONTENT_POSTURE = CONTENT_RESIDUAL
# What "slow" means: the residual low-passed by a Gaussian of this sigma (seconds); a 32-frame
# window's posture is about its mean, a long take's may change along it.
POSTURE_SIGMA_S = 1.0

# Gaussian low-pass of the decoder's output along time, sigma in frames at the model's 30 fps
# (see decode and model/README.md, "Motion quality"): real mocap has 1-2 % of its velocity
# energy above 5 Hz, this model's raw output several times that. The filter's gain is 0.82 at
# 3 Hz, 0.58 at 5 Hz, 0.11 at 10 Hz; on real clips it moves joints by 0.003 body heights.
OUTPUT_SMOOTHING = 1.0
MAX_SMOOTHING = 4.0

# Strength runs from 0 (the content's own style) through 1 (the target's) to MAX_STRENGTH,
# an exaggeration: the style code carried on along the same line past the target's, the
# content residual's weights held at their full-strength values (see decode). Further out
# the decoder meets codes ever further from any it was trained on (docs/strength.md).
MAX_STRENGTH = 2.0

# The warp factor is clamped: a near-static style clip (V_sty ~ 0) would otherwise freeze the
# output, and the paper's heuristic is only meant for moderate tempo changes.
WARP_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class EncodedContent:
    canon: Motion  # the content on the canonical rig at the model's frame rate
    x: np.ndarray  # (4J, T) normalised network input
    yaw: np.ndarray  # (T, 4) the content's facing, put back on the output
    positions: np.ndarray  # (T, J, 3) its 3D style input
    rotations: np.ndarray  # (T, J, 4) its network-joint rotations, root facing +Z
    own_code: np.ndarray  # (144,) E_S^3D of the content itself (for the strength factor)


def encode_content(stylizer, canon: Motion) -> EncodedContent:
    """What the networks need of a content already on the canonical rig."""
    x, yaw, features = stylizer.content_input(canon)
    positions = stylizer.positions_3d(features)
    return EncodedContent(
        canon, x, yaw, positions, rep.rotations_from_features(features), stylizer.code_3d(positions)
    )


def decode(
    stylizer,
    content: EncodedContent,
    style_code: np.ndarray,
    strength: float,
    residual: float = CONTENT_RESIDUAL,
    weights: np.ndarray | None = None,
    smoothing: float = OUTPUT_SMOOTHING,
    noise: ContentNoise | None = None,
    posture: float | None = None,
) -> Motion:
    """The decoder's motion for code = c_content + strength (c_style - c_content).

    strength in [0, MAX_STRENGTH]: 0 the content, 1 the target style, above 1 an
    exaggeration. Up to 1 the code and the residual's weights below both move with strength.
    Above 1 only the code does, along the same line past the style's (2: c_content +
    2 (c_style - c_content)), and the weights hold their full-strength values (residual
    and posture as given): the change beyond 1 is what F itself makes of the extrapolated
    code. Letting the weights fall on instead (1 - strength (1 - weight), 0 at 2 for the
    default 0.5) would take out the rest of the content's own posture, which is not the
    style's: on the Xia samples, whose posture F does not reproduce, `sad` at strength 2
    then took 31 degrees off a 28-degree lean, against 12 at strength 1 (docs/strength.md),
    and keep_posture would no longer mean what it says above 1.

    A style timeline: style_code holds its K segments' codes (K, 144) and `weights` (T, K)
    each one's share at each frame (model/runtime/timeline.py); F runs once per code on the
    whole content, one code after the other, and its outputs are mixed frame by frame with
    those weights (mixed_output).
    Away from the blends each segment is then exactly the constant-style transfer of its
    code; AdaIN parameters that change over time inside F leak from one segment into the
    others through its instance normalisation over the whole clip (measured in
    docs/timeline-variations.md).

    residual in [0, 1]: how much of the decoder's reconstruction error to take out at full
    strength. The decoder's rotations q_style are turned by (q_own^-1 q_content)^w, q_own
    being its output for the content's own code, with w = 1 - min(strength, 1) (1 -
    residual): at
    w = 1 the content receives exactly what F changes from its reconstruction to its
    translation, so what F loses (a lean it cannot reproduce, the jitter of a short training)
    cancels, and strength 0 gives the content back. residual 0 turns it off: F's output
    alone, as in the paper.

    posture in [0, 1]: the same for the error's slow part (low-passed over POSTURE_SIGMA_S),
    the take's own posture against its style's typical one: w_posture = 1 - min(strength,
    1) (1 - posture) turns by that part, w by the rest, so strength 0 still gives the content
    back (posture_share). None: the residual's weight (one turn by the whole error), so
    residual 0 alone is still F alone.

    smoothing: the sigma (frames) of a Gaussian low-pass over time of F's output (both of its
    decodings), which takes out the jitter a short training leaves (OUTPUT_SMOOTHING); 0 is
    F's output as it is.

    noise: added to the content code of the styled decoding only (a variation's own way of
    moving, model/runtime/variations.py); the reconstruction the residual compares against
    keeps the content's code, so the residual does not take the noise back out.
    """
    if not (np.isfinite(residual) and 0.0 <= residual <= 1.0):
        raise ModelInputError("the content residual must be between 0 and 1")
    if posture is None:
        posture = residual
    if not (np.isfinite(posture) and 0.0 <= posture <= 1.0):
        raise ModelInputError("the content posture weight must be between 0 and 1")
    if not (np.isfinite(smoothing) and 0.0 <= smoothing <= MAX_SMOOTHING):
        raise ModelInputError(f"smoothing must be between 0 and {MAX_SMOOTHING:g} frames")
    weight = residual_weight(strength, residual)
    posture_weight = posture_share(strength, posture, residual)
    code = content.own_code + np.float32(strength) * (style_code - content.own_code)
    t = content.x.shape[1]
    content_code = stylizer.run("content_encoder", content=even_frames(content.x)[None])
    styled_code = content_code
    if noise is not None:
        styled_code = content_code + noise.sample(content_code, stylizer.fps / 2)

    def rotations(z: np.ndarray, weights=None, content_code=content_code) -> np.ndarray:
        """(T, J, 4), root facing +Z"""
        if weights is None:
            y = stylizer.run("decoder", content_code=content_code, style_code=z[None])[0][:, :t]
        else:
            y = mixed_output(stylizer, content_code, z, weights, t)
        y = low_pass(y, smoothing)
        return rep.rotations_from_features(
            rep.denormalise(y, stylizer.stats["content_mean"], stylizer.stats["content_std"])
        )

    q = rotations(code, weights, styled_code)
    if weight > 0 or posture_weight > 0:
        recon = rotations(content.own_code)
        sigma = POSTURE_SIGMA_S * stylizer.fps
        q = with_residual(q, recon, content.rotations, weight, posture_weight, sigma)
    q[:, 0] = R.multiply(content.yaw, q[:, 0])
    return stylizer.canonical_motion(content.canon, q)


def mixed_output(
    stylizer, content_code: np.ndarray, codes: np.ndarray, weights: np.ndarray, frames: int
) -> np.ndarray:
    """(C, frames) float64: sum over k of weights[:, k] F(content_code | codes[k]), the first
    `frames` frames of F's outputs (content_code (1, C', S), codes (K, 144), weights
    (frames, K)).

    F runs for one code at a time and each output is added into one buffer where its weight
    is not zero, so the memory is that of one decoding whatever K: a variation of a long clip
    has a knot every ~2 s, and a batch of all K held K outputs and K times F's activations
    (22.7 GB for 4 variations of 20,000 frames). F still sees the whole clip for each code:
    its instance normalisation is over the whole clip, so decoding only a code's own frames
    would change them."""
    out: np.ndarray | None = None
    for k in range(len(codes)):
        w = weights[:, k]
        used = np.flatnonzero(w)
        if used.size == 0:
            continue  # no frame has this code
        y = stylizer.run("decoder", content_code=content_code, style_code=codes[k : k + 1])
        y = y[0, :, :frames]
        if out is None:
            out = np.zeros(y.shape, dtype=np.result_type(y, w))
        a, b = used[0], used[-1] + 1
        out[:, a:b] += y[:, a:b] * w[a:b]
        del y
    if out is None:
        raise ModelInputError("the timeline's weights give no frame a code")
    return out


def low_pass(y: np.ndarray, sigma: float) -> np.ndarray:
    """y (..., T) smoothed along its last axis by a Gaussian of `sigma` frames (edges held)."""
    if sigma <= 0:
        return y
    from scipy.ndimage import gaussian_filter1d  # deferred: scipy costs start-up time

    return gaussian_filter1d(y, sigma, axis=-1, mode="nearest")


def with_residual(
    q: np.ndarray,
    reconstruction: np.ndarray,
    content: np.ndarray,
    weight: float,
    posture_weight: float | None = None,
    posture_sigma: float = 0.0,
) -> np.ndarray:
    """Decoder rotations q (..., T, J, 4) turned by the part of the content its
    reconstruction misses, e = reconstruction^-1 content (see decode): by e^weight, or, with
    another posture_weight, by slow^posture_weight fast^weight, slow being e low-passed over
    time (Gaussian of posture_sigma frames) and fast = slow^-1 e what moves about it."""
    error = R.multiply(R.inverse(reconstruction), content)
    if posture_weight is None or posture_weight == weight:
        return R.normalize(R.multiply(q, _power(error, weight)))
    slow = posture_part(error, posture_sigma)
    fast = R.multiply(R.inverse(slow), error)
    turn = R.multiply(_power(slow, posture_weight), _power(fast, weight))
    return R.normalize(R.multiply(q, turn))


def posture_part(error: np.ndarray, sigma: float) -> np.ndarray:
    """The slow part of rotations (..., T, J, 4): a Gaussian average along T of `sigma`
    frames over the frames there are (no padding: near a clip's ends, and over a window
    shorter than the kernel, it is the mean of what is there), renormalised. Signs are made
    continuous first, so that q and -q average as one rotation."""
    from scipy.ndimage import gaussian_filter1d  # deferred: scipy costs start-up time

    continuous = R.make_continuous(error, axis=-3)
    # zeros outside the clip: every frame's weights scale alike, which renormalising undoes
    return R.normalize(gaussian_filter1d(continuous, sigma, axis=-3, mode="constant"))


def _power(q: np.ndarray, weight: float) -> np.ndarray:
    """q^weight, 0 <= weight <= 1 (slerp from the identity)."""
    if weight >= 1:
        return q
    return R.slerp(R.identity(q.shape[:-1]), q, np.float64(weight))


def residual_weight(strength: float, residual: float) -> float:
    """The share of the decoder's reconstruction error taken out at `strength` (see decode);
    residual 0 turns the residual off at every strength (the paper's decoder alone)."""
    if residual <= 0:
        return 0.0
    return _toward_one(strength, residual)


def posture_share(strength: float, posture: float, residual: float) -> float:
    """The weight of the residual's slow part at `strength` (see decode): 1 - min(strength,
    1) (1 - posture), so that strength 0 gives the content's posture back whatever `posture`;
    off only where the residual is too (both 0: the paper's decoder alone)."""
    if posture <= 0 and residual <= 0:
        return 0.0
    return _toward_one(strength, posture)


def _toward_one(strength: float, weight: float) -> float:
    """`weight` at full strength and above (an exaggeration moves the code only), 1 at
    strength 0, linear between: 1 - min(strength, 1) (1 - weight)."""
    return float(np.clip(1.0 - min(float(strength), 1.0) * (1.0 - weight), 0.0, 1.0))


def fix_feet(content: EncodedContent, output: Motion) -> tuple[Motion, dict]:
    """The output with its feet pinned where the content input's feet were planted."""
    # (T, 4): left ankle, left toes, right ankle, right toes (motion.contacts.foot_contacts
    # on the canonical rig, from one FK pass of the feet shared with the heights below)
    canon = content.canon
    positions, _ = forward_kinematics(canon, only=FEET)
    feet = positions[:, list(FEET)]
    contacts = contacts_from_positions(feet, canon.frame_time, leg_length(canon.skeleton))
    # The pins stand at the content's foot heights: the output's feet may hover.
    heights = feet[..., 1]
    fixed = fix_foot_contacts(output, contacts, heights=heights)
    return fixed, {"contact_share": [round(float(v), 3) for v in contacts.mean(axis=0)]}


def warp_factor(
    content_velocity: float, style_velocity: float, strength: float
) -> tuple[float, float]:
    """(clamped, unclamped) time warp factor V_target / V_con, V_target moved by strength
    (beyond V_sty above 1; a target at or below 0 is clamped like any slow one)."""
    if not (np.isfinite(style_velocity) and style_velocity > 0):
        raise ModelInputError("style_velocity must be a positive number")
    target = content_velocity + strength * (float(style_velocity) - content_velocity)
    raw = target / max(content_velocity, 1e-9)
    return float(np.clip(raw, *WARP_RANGE)), float(raw)


def to_content_rig(
    output: Motion, content: Motion, warped: bool, keep=None, name_map=None
) -> Motion:
    """A canonical-rig output on the content's own skeleton and frame time (`keep` receives
    the retargeted motion before resampling; name_map: the content rig's, if it has one)."""
    if content.skeleton.names != CANONICAL_NAMES or name_map is not None:
        out = retarget(output, content.skeleton, name_map)
    else:
        out = output.copy(skeleton=content.skeleton)
    if keep is not None:
        keep("retarget", out)
    out = resample(out, content.fps)
    if not warped:
        out = match_length(out, content.num_frames)
    out.frame_time = content.frame_time
    return out


def transfer(
    stylizer,
    content: Motion,
    style_code: np.ndarray | Timeline,
    *,
    strength: float = 1.0,
    foot_fix: bool = True,
    velocity_warp: bool = False,
    style_velocity: float | None = None,
    residual: float = CONTENT_RESIDUAL,
    stages: dict[str, Motion] | None = None,
    name_map: dict[str, str] | None = None,
    smoothing: float = OUTPUT_SMOOTHING,
    noise: ContentNoise | None = None,
    posture: float | None = None,
) -> tuple[Motion, dict]:
    """The content performed in the style of `style_code` (or of a Timeline of codes,
    model/runtime/timeline.py), and an info dict (ms per stage,
    velocity factors, ...). See Stylizer.transfer. `stages`, when given, receives the motion
    after each step (the per-stage quality table of model/README.md). name_map: the
    content rig's {canonical joint: joint}, used on the way in and out."""
    if not (np.isfinite(strength) and 0.0 <= strength <= MAX_STRENGTH):
        error = ModelInputError(f"strength must be between 0 and {MAX_STRENGTH:g}")
        error.field = "strength"
        raise error
    timeline = style_code if isinstance(style_code, Timeline) else None
    code = None if isinstance(style_code, Timeline) else stylizer.check_code(style_code)
    timings = Timings()
    info: dict = {"timings_ms": {}, "strength": float(strength)}

    with timings.stage("to_canonical"):
        canon = stylizer.canonical(content, name_map)
    weights = None
    if timeline is not None:
        timeline = checked_timeline(stylizer, timeline, canon)
        code = np.stack([s.code for s in timeline.segments])
        weights = timeline.weights(canon.num_frames, stylizer.fps)
        info["timeline"] = timeline_info(timeline, canon.num_frames, stylizer.fps)
    assert code is not None
    with timings.stage("encode"):
        encoded = encode_content(stylizer, canon)
    posture = residual if posture is None else posture
    with timings.stage("decode"):
        out = decode(
            stylizer, encoded, code, strength, residual, weights, smoothing, noise, posture
        )
    info["content_residual"] = residual_weight(strength, residual)
    info["content_posture"] = posture_share(strength, posture, residual)
    info["smoothing"] = float(smoothing)
    keep = stages.__setitem__ if stages is not None else lambda *_: None
    keep("network", out)

    if foot_fix:
        with timings.stage("foot_fix"):
            out, info["foot_fix"] = fix_feet(encoded, out)
        keep("foot_fix", out)
    else:
        info["foot_fix"] = "off"

    v_con = stylizer.velocity(encoded.positions)
    info["velocity_content"] = v_con
    if velocity_warp and style_velocity is not None:
        with timings.stage("velocity_warp"):
            factor, raw = warp_factor(v_con, style_velocity, strength)
            out = time_warp(out, factor)
        keep("velocity_warp", out)
        info.update(
            velocity_style=float(style_velocity), warp_factor=factor, warp_factor_unclamped=raw
        )
    else:
        info["warp_factor"] = 1.0
        info["velocity_warp"] = "off" if not velocity_warp else "skipped: no style velocity"

    with timings.stage("to_content_rig"):
        out = to_content_rig(
            out, content, warped=info["warp_factor"] != 1.0, keep=keep, name_map=name_map
        )
    info["timings_ms"] = timings.milliseconds()
    info["frames_in"] = content.num_frames
    info["frames_out"] = out.num_frames
    if not (np.isfinite(out.rotations).all() and np.isfinite(out.root_translation).all()):
        raise RuntimeError("transfer produced non-finite values")  # a bug, not bad input
    return out, info


def checked_timeline(stylizer, timeline: Timeline, canon: Motion) -> Timeline:
    """The timeline with its codes checked, or ModelInputError (field `timeline`) for one
    the canonical content cannot carry."""
    checked = Timeline(
        tuple(replace(s, code=stylizer.check_code(s.code)) for s in timeline.segments)
    )
    checked.check(canon.num_frames / stylizer.fps, stylizer.window / stylizer.fps)
    return checked


def timeline_info(timeline: Timeline, frames: int, fps: float) -> dict:
    mask = timeline.blend_mask(frames, fps)
    return {
        "segments": [{"start": s.start, "blend": s.blend} for s in timeline.segments],
        "blend_frames": int(mask.sum()),
    }


def even_frames(x: np.ndarray, multiple: int = 4) -> np.ndarray:
    """(C, T) padded at the end to a multiple of 4 frames by repeating the last frame: the
    strided convs halve T, and F doubles it back (model/CONTRACT.md)."""
    pad = -x.shape[1] % multiple
    return x if pad == 0 else np.concatenate([x, np.repeat(x[:, -1:], pad, axis=1)], axis=1)


def match_length(motion: Motion, frames: int) -> Motion:
    """Crop or extend (holding the last frame) to exactly `frames` frames: the round trip
    through 30 fps can gain or lose a frame at the end."""
    n = motion.num_frames
    if n == frames:
        return motion
    idx = np.minimum(np.arange(frames), n - 1)
    return Motion(
        motion.skeleton,
        motion.rotations[idx],
        motion.root_translation[idx],
        motion.frame_time,
        None if motion.translations is None else motion.translations[idx],
    )


def global_rotation(motion: Motion, joint: int) -> np.ndarray:
    """(T, 4) global rotation of one joint (product along its chain)."""
    chain = []
    while joint >= 0:
        chain.append(joint)
        joint = motion.skeleton.parents[joint]
    q = R.identity((motion.num_frames,))
    for j in reversed(chain):
        q = R.multiply(q, motion.rotations[:, j])
    return q
