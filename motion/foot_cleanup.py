"""The paper's foot-contact cleanup (section 3.1, "Foot Contact").

The network's output slides its feet a little where the input stood still. The cleanup takes
the contact labels of the content input, pins each foot to one position per contact (where
the output put the foot on average during that contact, on the ground), solves leg IK on the
output so the foot stays there, and blends into and out of each contact over a few frames so
nothing pops.
"""

from __future__ import annotations

import numpy as np

from motion import rotations as R
from motion.errors import RigError
from motion.gaps import runs
from motion.ik import two_bone_ik
from motion.kinematics import forward_kinematics
from motion.rigs import joint_map
from motion.skeleton import Motion

# The last share of the leg's reach that IK approaches softly (motion.ik.soft_reach): a pinned
# foot under a hip that moves a little snapped a nearly straight knee between bent and
# straight, most of the cleanup's jitter (the knees' energy above 5 Hz ~4.5x that of real
# clips; model/README.md, "Motion quality"). At 1 % the ankle stops at most 0.37 % of the
# reach (~0.3 cm on the canonical rig's 80 cm leg) short of where a hard limit puts it. The
# share follows the pin's weight, so frames no pin acts on keep the leg's own pose.
SOFT_REACH = 0.01

# How long (seconds) each pin takes to ease in before a contact and over its first frames,
# and out over its last frames and after it: the foot reaches and leaves the pin with its
# own velocity. A pin that took hold in one frame stopped a foot arriving at 2 H/s dead
# (30-70 H/s^2 at the contacts' edges, against 15-35 in the content; docs/foot-cleanup.md).
EASE_OUTSIDE_S = 0.25
EASE_INSIDE_S = 0.07


def ease_frames(frame_time: float) -> tuple[int, int]:
    """(inside, outside): the eases' lengths in frames of a motion (EASE_INSIDE_S,
    EASE_OUTSIDE_S)."""
    return (
        max(1, int(round(EASE_INSIDE_S / frame_time))),
        max(1, int(round(EASE_OUTSIDE_S / frame_time))),
    )


def fix_foot_contacts(
    motion: Motion,
    contacts: np.ndarray,
    name_map=None,
    heights: np.ndarray | None = None,
) -> Motion:
    """The output motion with each foot pinned during the content's contacts.

    contacts: (T, 4) bool, columns as contacts.foot_contacts (left ankle, left toes, right
    ankle, right toes), from the content input. For each contact the joint is held at one
    point (where the output has it on average, weighted as below): the ankle while the
    ankle is down, the toes while they are (heel off). Each pin's weight rises from 0 to 1
    over the contact's first `ease` seconds and falls back over its last (_pin_weights, a
    quintic smootherstep), and the joint goes to path + weight (pin - path): position,
    velocity and acceleration stay continuous, and outside the contacts nothing moves. The
    toes' pin acts on what the ankle's leaves, goal = ankle pin x w_a + toes pin x (1 - w_a)
    w_t, so the heel lifting hands over from one pin to the other without a jump. The leg is
    solved by two-bone IK to put the ankle there (softly near full reach, SOFT_REACH); the
    knee bends about the axis it bends about elsewhere in the clip (_own_hinge), not about
    whatever plane a nearly straight leg happens to have. The foot keeps the output's
    orientation, then turns about the ankle towards the toes' pin by the toes' weight; the
    root is not moved. heights: (T, 4) the content's heights of the same joints; given,
    each pin stands at the content's median height over the contact instead of the
    output's (a stylized foot hovering above the floor would otherwise be pinned in the air).
    """
    contacts = np.asarray(contacts, dtype=bool)
    n = motion.num_frames
    if contacts.shape != (n, 4):
        raise ValueError(f"contacts must be ({n}, 4), got {contacts.shape}")
    frames = ease_frames(motion.frame_time)
    skeleton = motion.skeleton
    found = joint_map(skeleton, name_map)
    parents = skeleton.parents
    out = motion.copy()
    for side, cols in (("L", (0, 1)), ("R", (2, 3))):
        hip, knee, ankle = (found[f"{j}_{side}"] for j in ("UpperLeg", "LowerLeg", "Foot"))
        if parents[knee] != hip or parents[ankle] != knee:
            raise RigError(f"leg {side}: IK needs hip, knee and ankle joined directly")
        toes = found.get(f"Toes_{side}")
        if not (contacts[:, cols[0]].any() or contacts[:, cols[1]].any()):
            continue
        leg = [ankle] if toes is None else [ankle, toes]
        positions, glob = forward_kinematics(out, only=leg)  # the leg and what carries it
        path = positions[:, ankle]
        floor = (lambda c: None) if heights is None else (lambda c: heights[:, c])
        offset, weight = _pin_offsets(path, contacts[:, cols[0]], frames, floor(cols[0]))
        has_toes = toes is not None and parents[toes] == ankle
        if has_toes:
            # Heel off, toes down: the toes' pin moves the ankle as it moves the toes (the
            # foot keeps its orientation until the toe step below), where the ankle's pin
            # leaves off: both presences are smooth, so the sum is.
            toe_offset, toe_weight = _pin_offsets(
                positions[:, toes], contacts[:, cols[1]], frames, floor(cols[1])
            )
            free = (1.0 - weight)[:, None]
            offset = offset + free * toe_offset
            weight = weight + free[:, 0] * toe_weight
        goal = path + offset
        touched = weight > 0
        hinge = _own_hinge(positions, glob, hip, knee, ankle)
        if hinge is None:
            hinge = _hinge(skeleton, hip, knee, ankle)
        bend = R.rotate(glob[:, hip], np.broadcast_to(hinge, (n, 3)))
        # The hinge steers the bend wherever a pin acts, and eases in and out over as many
        # frames on either side, so the leg turns from its own plane into the hinge's
        # while nothing else changes (a zero hinge gives the leg's own pose back).
        steer = _widen(touched, frames[1])
        touched = steer > 0
        thigh, shin = two_bone_ik(
            positions[:, hip], positions[:, knee], path, goal, glob[:, hip], glob[:, knee],
            bend, hinge=bend * steer[:, None], soft=SOFT_REACH * weight[:, None],
        )  # fmt: skip
        rot = out.rotations
        new_hip = R.multiply(R.inverse(glob[:, parents[hip]]), thigh)
        new_knee = R.multiply(R.inverse(thigh), shin)
        new_ankle = R.multiply(R.inverse(shin), glob[:, ankle])
        for j, q in ((hip, new_hip), (knee, new_knee), (ankle, new_ankle)):
            rot[touched, j] = R.normalize(q[touched])
        if has_toes:
            # Toes down too: turn the foot about the (now held) ankle towards the toes' pin,
            # by the toes' weight (all the way during the contact).
            toe_pin = positions[:, toes] + toe_offset
            positions, glob = forward_kinematics(out, only=leg)
            now = positions[:, toes]
            aim = now + toe_weight[:, None] * (toe_pin - now)
            turn = R.between(now - positions[:, ankle], aim - positions[:, ankle])
            foot = R.multiply(turn, glob[:, ankle])
            down = toe_weight > 0
            rot[down, ankle] = R.normalize(R.multiply(R.inverse(glob[down, knee]), foot[down]))
    out.rotations = R.make_continuous(out.rotations)
    return out


def _pin_offsets(path: np.ndarray, planted: np.ndarray, frames: tuple[int, int], height=None):
    """(offset (T, 3), presence (T,)): where to move a joint on `path` (T, 3) so that it
    stands still through each planted stretch, and how much each frame is a pin's (1 on
    the stretches, easing to 0 after and before them).

    Inside a stretch the joint keeps (1 - w) of its own velocity, w rising from 0 to 1 over
    the stretch's first `inside` frames and falling back over its last (smootherstep,
    _inner_weights): the foot slows down to the pin and speeds up off it with its own
    velocity, nothing in one frame. The still part stands at the pin, the path's mean over
    the stretch weighted by w (height (T,), given: the median height there). What this
    leaves between the joint and its own path at the stretch's ends (the slide the pin
    held back, the pin's height) is eased out over the `outside` frames after the stretch
    and in over those before it (smootherstep, zero slope at the stretch, where the
    difference stops changing), within the gap to the joint's next stretch if that is
    shorter: position and velocity stay continuous everywhere (docs/foot-cleanup.md).
    """
    inside, outside = frames
    n = len(path)
    planted = np.asarray(planted, dtype=bool)
    offset = np.zeros_like(path)
    presence = planted.astype(float)
    stretches = runs(planted)
    for i, (start, stop) in enumerate(stretches):
        w = _inner_weights(stop - start, inside, start > 0, stop < n)
        step = np.diff(path[start:stop], axis=0) * (1.0 - 0.5 * (w[1:] + w[:-1]))[:, None]
        held = np.concatenate([path[start : start + 1], path[start] + np.cumsum(step, axis=0)])
        pin = (w[:, None] * path[start:stop]).sum(axis=0) / max(w.sum(), 1e-12)
        if height is not None:
            pin[1] = np.median(height[start:stop])
        if w.sum() > 0:
            held += pin - (w[:, None] * held).sum(axis=0) / w.sum()
        offset[start:stop] = held - path[start:stop]
        # The eases: after this stretch, up to the next one (or the clip's end); before it,
        # back to the previous one. Two eases in one gap add (each is 0 at the other's end).
        after = (stretches[i + 1][0] if i + 1 < len(stretches) else n) - stop
        before = start - (stretches[i - 1][1] if i > 0 else 0)
        for k in range(1, min(outside, after) + 1):
            g = _smootherstep(1.0 - k / (min(outside, after) + 1))
            offset[stop - 1 + k] += g * offset[stop - 1]
            presence[stop - 1 + k] = 1.0 - (1.0 - presence[stop - 1 + k]) * (1.0 - g)
        for k in range(1, min(outside, before) + 1):
            g = _smootherstep(1.0 - k / (min(outside, before) + 1))
            offset[start - k] += g * offset[start]
            presence[start - k] = 1.0 - (1.0 - presence[start - k]) * (1.0 - g)
    return offset, presence


def _inner_weights(length: int, frames: int, ease_in: bool, ease_out: bool) -> np.ndarray:
    """(length,) how still a planted stretch holds its joint: 1, but rising from 0 over its
    first `frames` frames (ease_in) and falling to 0 over its last (ease_out), smootherstep;
    a stretch too short for both takes their product."""
    i = np.arange(length, dtype=float)
    w = np.ones(length)
    if ease_in:
        w *= _smootherstep(i / (frames + 1))
    if ease_out:
        w *= _smootherstep((length - 1 - i) / (frames + 1))
    return w


def _smootherstep(x):
    """The cleanup's easing curve: 0 -> 1 on [0, 1], zero slope and curvature at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def _smoothstep(x):
    """0 -> 1 on [0, 1] with zero slope at both ends (the hinge's widening)."""
    return x * x * (3 - 2 * x)


def _widen(frames: np.ndarray, blend: int) -> np.ndarray:
    """(T,) weights: 1 on the frames (T,) bool, easing (smoothstep) to 0 over `blend`
    frames either side."""
    out = frames.astype(float)
    for k in range(1, blend + 1):
        w = _smoothstep(1.0 - k / (blend + 1))
        out[k:] = np.maximum(out[k:], w * frames[:-k])
        out[:-k] = np.maximum(out[:-k], w * frames[k:])
    return out


def _own_hinge(positions, glob, hip, knee, ankle) -> np.ndarray | None:
    """The knee's bending axis in the thigh's frame as the motion itself bends it: the
    leg-plane normals of all frames, in the thigh's frame, weighted by how bent the knee is
    (so the frames where it bends most decide); None for a leg that never bends."""
    upper = positions[:, knee] - positions[:, hip]
    lower = positions[:, ankle] - positions[:, knee]
    normals = R.rotate(R.inverse(glob[:, hip]), np.cross(upper, lower))
    total = normals.sum(axis=0)
    size = np.linalg.norm(total)
    scale = np.linalg.norm(upper, axis=-1).mean() * np.linalg.norm(lower, axis=-1).mean()
    if size < 1e-3 * len(normals) * scale:
        return None
    return total / size


def _hinge(skeleton, hip, knee, ankle) -> np.ndarray:
    """The knee's bending axis in the thigh's frame, for legs too straight to show it: the
    rest-pose normal of the leg plane, else the thigh frame's axis across the leg."""
    upper, lower = skeleton.offsets[knee], skeleton.offsets[ankle]
    axis = np.cross(upper, lower)
    if np.linalg.norm(axis) > 1e-6 * np.linalg.norm(upper) * np.linalg.norm(lower):
        return axis / np.linalg.norm(axis)
    helper = np.eye(3)[np.argmin(np.abs(upper))]
    axis = np.cross(upper, helper)
    return axis / np.linalg.norm(axis)
