"""Analytic two-bone leg IK and the paper's foot-contact cleanup (section 3.1, "Foot Contact").

The network's output slides its feet a little where the input stood still. The cleanup takes
the contact labels of the content input, pins each foot to one position per contact (where
the output put the foot on average during that contact, on the ground), solves leg IK on the
output so the foot stays there, and blends into and out of each contact over a few frames so
nothing pops.
"""

from __future__ import annotations

import numpy as np

from motion import rotations as R
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

_EPS = 1e-9


def two_bone_ik(
    hip: np.ndarray,
    knee: np.ndarray,
    ankle: np.ndarray,
    target: np.ndarray,
    thigh: np.ndarray,
    shin: np.ndarray,
    bend_normal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """New global rotations (thigh, shin) that put the ankle at `target` (or as near as the
    bones reach), keeping the leg in its current bending plane.

    hip, knee, ankle, target: (..., 3) world positions; thigh, shin: (..., 4) the global
    rotations of the hip and knee joints. bend_normal (..., 3): the knee's hinge axis to use
    where the leg is too straight to tell (for a forward-bending knee, the body's left).
    The caller keeps the ankle's own global rotation, so the foot keeps its orientation.
    """
    upper = knee - hip
    lower = ankle - knee
    a = np.linalg.norm(upper, axis=-1, keepdims=True)
    b = np.linalg.norm(lower, axis=-1, keepdims=True)
    to_target = target - hip
    dist = np.linalg.norm(to_target, axis=-1, keepdims=True)
    # Keep the leg a hair short of straight so the hinge stays defined.
    dist = np.clip(dist, np.abs(a - b) + 1e-6 * (a + b), (a + b) * (1.0 - 1e-6))
    direction = to_target / np.maximum(np.linalg.norm(to_target, axis=-1, keepdims=True), _EPS)

    normal = np.cross(upper, lower)
    size = np.linalg.norm(normal, axis=-1, keepdims=True)
    straight = size < 1e-4 * a * b
    if bend_normal is None:
        bend_normal = np.broadcast_to(np.array([1.0, 0.0, 0.0]), normal.shape)
    normal = np.where(straight, bend_normal, normal / np.maximum(size, _EPS))
    # The bending plane must contain the new hip-to-ankle direction.
    normal = normal - np.sum(normal * direction, axis=-1, keepdims=True) * direction
    normal = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), _EPS)
    side = np.cross(direction, normal)  # towards the knee, for a leg bending about `normal`

    cos_hip = np.clip((a * a + dist * dist - b * b) / (2 * a * dist), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip * cos_hip)
    new_knee = hip + a * (cos_hip * direction + sin_hip * side)
    new_thigh = R.multiply(R.between(upper, new_knee - hip), thigh)

    swung_lower = R.rotate(R.multiply(new_thigh, R.inverse(thigh)), lower)
    new_ankle = hip + dist * direction
    new_shin = R.multiply(
        R.between(swung_lower, new_ankle - new_knee),
        R.multiply(R.multiply(new_thigh, R.inverse(thigh)), shin),
    )
    return R.normalize(new_thigh), R.normalize(new_shin)


def fix_foot_contacts(
    motion: Motion, contacts: np.ndarray, name_map=None, blend: int = 4
) -> Motion:
    """The output motion with each foot pinned during the content's contacts.

    contacts: (T, 4) bool, columns as contacts.foot_contacts (left ankle, left toes, right
    ankle, right toes), from the content input. For each contact the joint is held at one
    point (its mean position over the contact, as the output has it): the ankle while the
    ankle is down, else the toes while they are (heel off). The leg is solved by two-bone
    IK to put the ankle there, and over `blend` frames either side the target eases from the
    output's own path to the pin and back. The foot keeps the output's orientation, so
    pinned toes follow from the ankle; the root is not moved.
    """
    from motion import rigs  # rigs uses two_bone_ik; import late to keep the modules acyclic

    contacts = np.asarray(contacts, dtype=bool)
    n = motion.num_frames
    if contacts.shape != (n, 4):
        raise ValueError(f"contacts must be ({n}, 4), got {contacts.shape}")
    skeleton = motion.skeleton
    found = rigs.joint_map(skeleton, name_map)
    parents = skeleton.parents
    out = motion.copy()
    for side, cols in (("L", (0, 1)), ("R", (2, 3))):
        hip, knee, ankle = (found[f"{j}_{side}"] for j in ("UpperLeg", "LowerLeg", "Foot"))
        if parents[knee] != hip or parents[ankle] != knee:
            raise rigs.RigError(f"leg {side}: IK needs hip, knee and ankle joined directly")
        toes = found.get(f"Toes_{side}")
        if not (contacts[:, cols[0]].any() or contacts[:, cols[1]].any()):
            continue
        positions, glob = forward_kinematics(out)
        path = positions[:, ankle]
        offset, weight = _pin_offsets(path, contacts[:, cols[0]], blend)
        has_toes = toes is not None and parents[toes] == ankle
        if has_toes:
            # Heel off, toes down: pin the toes, i.e. move the ankle as the toes' pin moves
            # them (the foot keeps the output's orientation until the toe step below).
            toe_offset, toe_weight = _pin_offsets(positions[:, toes], contacts[:, cols[1]], blend)
            use = toe_weight > weight
            offset[use], weight[use] = toe_offset[use], toe_weight[use]
        goal = path + offset
        touched = weight > 0
        bend = R.rotate(glob[:, hip], np.broadcast_to(_hinge(skeleton, hip, knee, ankle),
                                                      (n, 3)))
        thigh, shin = two_bone_ik(positions[:, hip], positions[:, knee], path, goal,
                                  glob[:, hip], glob[:, knee], bend)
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
            positions, glob = forward_kinematics(out)
            turn = R.between(positions[:, toes] - positions[:, ankle],
                             toe_pin - positions[:, ankle])
            turn = R.slerp(R.identity((n,)), turn, toe_weight[:, None])
            foot = R.multiply(turn, glob[:, ankle])
            down = toe_weight > 0
            rot[down, ankle] = R.normalize(R.multiply(R.inverse(glob[down, knee]), foot[down]))
    out.rotations = R.make_continuous(out.rotations)
    return out


def _pin_offsets(path: np.ndarray, planted: np.ndarray, blend: int):
    """(offset (T, 3), weight (T,)): where to move a joint on `path` (T, 3) so that it holds
    one point (its mean position) through each planted stretch, and how much of the pin
    each frame has.

    Inside a contact the offset is pin - path. Over `blend` frames either side it eases
    (smoothstep) from the offset at the contact's edge to nothing: easing the offset, not
    the position, keeps the joint's own motion outside the contact, so the only change
    there is a small, smooth shift (easing the position towards a fixed pin while the foot
    swings away put a jerk in every step).
    """
    n = len(path)
    offset = np.zeros_like(path)
    weight = np.zeros(n)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], planted.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        pin = path[start:stop].mean(axis=0)
        offset[start:stop] = pin - path[start:stop]
        weight[start:stop] = 1.0
        for k in range(1, blend + 1):
            w = 1.0 - k / (blend + 1)
            w = w * w * (3 - 2 * w)
            for t, edge in ((start - k, start), (stop - 1 + k, stop - 1)):
                if 0 <= t < n and w > weight[t]:
                    offset[t], weight[t] = w * (pin - path[edge]), w
    return offset, weight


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
