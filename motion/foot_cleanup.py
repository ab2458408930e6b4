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


def fix_foot_contacts(
    motion: Motion,
    contacts: np.ndarray,
    name_map=None,
    blend: int = 4,
    heights: np.ndarray | None = None,
) -> Motion:
    """The output motion with each foot pinned during the content's contacts.

    contacts: (T, 4) bool, columns as contacts.foot_contacts (left ankle, left toes, right
    ankle, right toes), from the content input. For each contact the joint is held at one
    point (its mean position over the contact, as the output has it): the ankle while the
    ankle is down, else the toes while they are (heel off). The leg is solved by two-bone
    IK to put the ankle there (softly near full reach, SOFT_REACH), and over `blend` frames
    either side the pin's offset eases in and out (see _pin_offsets); where the toes' pin
    takes over from the ankle's, the difference between the two eases in over `blend`
    frames too. The knee bends about the axis it bends about elsewhere in the clip
    (_own_hinge), not about whatever plane a nearly straight leg happens to have. The foot
    keeps the output's orientation, so pinned toes follow from the ankle; the root is not
    moved. heights: (T, 4) the content's
    heights of the same joints; given, each pin stands at the content's median height over
    the contact instead of the output's (a stylized foot hovering above the floor would
    otherwise be pinned in the air).
    """
    contacts = np.asarray(contacts, dtype=bool)
    n = motion.num_frames
    if contacts.shape != (n, 4):
        raise ValueError(f"contacts must be ({n}, 4), got {contacts.shape}")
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
        offset, weight = _pin_offsets(path, contacts[:, cols[0]], blend, floor(cols[0]))
        has_toes = toes is not None and parents[toes] == ankle
        if has_toes:
            # Heel off, toes down: pin the toes, i.e. move the ankle as the toes' pin moves
            # them (the foot keeps the output's orientation until the toe step below).
            toe_offset, toe_weight = _pin_offsets(
                positions[:, toes], contacts[:, cols[1]], blend, floor(cols[1])
            )
            use = toe_weight > weight
            offset[use], weight[use] = toe_offset[use], toe_weight[use]
            # Where the ankle's pin hands over to the toes' (heel off) or back, the two
            # offsets differ: taken as they are, the leg jumps in one frame, which was most
            # of the cleanup's jitter (model/README.md, "Foot cleanup").
            offset = _ease_jumps_into_toes(offset, weight, use, blend)
        goal = path + offset
        touched = weight > 0
        hinge = _own_hinge(positions, glob, hip, knee, ankle)
        if hinge is None:
            hinge = _hinge(skeleton, hip, knee, ankle)
        bend = R.rotate(glob[:, hip], np.broadcast_to(hinge, (n, 3)))
        # The hinge steers the bend wherever a pin acts, and eases in and out over `blend`
        # more frames on either side, so the leg turns from its own plane into the hinge's
        # while nothing else changes (a zero hinge gives the leg's own pose back).
        steer = _widen(touched, blend)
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
            # Toes down too: turn the foot about the (now held) ankle onto the toes' pin, by
            # as much of that turn as the toes' weight says (all of it during the contact).
            toe_pin = positions[:, toes] + toe_offset
            positions, glob = forward_kinematics(out, only=leg)
            turn = R.between(
                positions[:, toes] - positions[:, ankle], toe_pin - positions[:, ankle]
            )
            turn = R.slerp(R.identity((n,)), turn, toe_weight[:, None])
            foot = R.multiply(turn, glob[:, ankle])
            down = toe_weight > 0
            rot[down, ankle] = R.normalize(R.multiply(R.inverse(glob[down, knee]), foot[down]))
    out.rotations = R.make_continuous(out.rotations)
    return out


def _pin_offsets(path: np.ndarray, planted: np.ndarray, blend: int, height=None):
    """(offset (T, 3), weight (T,)): where to move a joint on `path` (T, 3) so that it holds
    one point (its mean position) through each planted stretch, and how much of the pin
    each frame has. height (T,), given: the pin's height is its median over the stretch.

    Inside a contact the offset is pin - path. Over `blend` frames either side it eases
    (smoothstep) from the offset at the contact's edge to nothing: easing the offset, not
    the position, keeps the joint's own motion outside the contact, so the only change
    there is a small, smooth shift (easing the position towards a fixed pin while the foot
    swings away put a jerk in every step). Where the eases of two contacts meet in a short
    gap, the gap takes both: their offsets averaged by their weights, the weight
    1 - (1 - w1)(1 - w2); taking the larger one instead switched between two offsets in one
    frame (model/README.md, "Foot cleanup").
    """
    n = len(path)
    planted = np.asarray(planted, dtype=bool)
    offset = np.zeros_like(path)
    eased = np.zeros_like(path)  # sum of weight x offset of the eases reaching a frame
    total = np.zeros(n)  # sum of their weights
    unpinned = np.ones(n)  # product of (1 - weight)
    for start, stop in runs(planted):
        pin = path[start:stop].mean(axis=0)
        if height is not None:
            pin[1] = np.median(height[start:stop])
        offset[start:stop] = pin - path[start:stop]
        for k in range(1, blend + 1):
            w = _smoothstep(1.0 - k / (blend + 1))
            for t, edge in ((start - k, start), (stop - 1 + k, stop - 1)):
                if 0 <= t < n and not planted[t]:
                    eased[t] += w * (pin - path[edge])
                    total[t] += w
                    unpinned[t] *= 1.0 - w
    weight = np.where(planted, 1.0, 1.0 - unpinned)
    near = ~planted & (total > 0)
    offset[near] = weight[near, None] * eased[near] / total[near, None]
    return offset, weight


def _smoothstep(x):
    """The cleanup's one easing curve: 0 -> 1 on [0, 1] with zero slope at both ends."""
    return x * x * (3 - 2 * x)


def _ease_jumps_into_toes(
    offset: np.ndarray, weight: np.ndarray, toes_pinned: np.ndarray, frames: int
) -> np.ndarray:
    """offset (T, 3) without jumps where toes_pinned (T,) bool switches between two pinned
    frames (weight > 0 on both sides): each jump is eased out over up to `frames` frames on
    the toes' side (smoothstep), never past the next switch, so the ankle's own pin is not
    moved. The toes' step still turns the foot onto the toes' pin, so over those frames the
    toes sit up to the eased part of the jump off it (skating during contacts 0.62 -> 0.93
    cm/s on the held-out clips, against a jump in one frame)."""
    offset = offset.copy()
    n = len(offset)
    share = 1.0 - _smoothstep(np.arange(frames) / frames)  # all of it next to the jump
    switches = np.flatnonzero(toes_pinned[1:] != toes_pinned[:-1]) + 1
    for i, t in enumerate(switches):
        if weight[t - 1] == 0 or weight[t] == 0:
            continue  # a blend that ended: nothing jumps
        jump = offset[t] - offset[t - 1]
        if toes_pinned[t]:  # heel off: the toes' frames follow, up to the next switch
            end = switches[i + 1] if i + 1 < len(switches) else n
            for k, g in enumerate(share[: end - t]):
                offset[t + k] -= g * jump
        else:  # toes first, then the heel comes down: the toes' frames come before
            begin = switches[i - 1] if i > 0 else 0
            for k, g in enumerate(share[: t - begin]):
                offset[t - 1 - k] += g * jump
    return offset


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
