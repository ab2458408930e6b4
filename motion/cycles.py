"""Cyclic motions (a walk, a run) prolonged by repeating their cycle.

    find_loop   the frames i < j where the clip comes back to the same pose moving the same
                way (root-relative, facing-aligned joint positions and velocities), the
                longest stretch among the good matches
    extend      the clip played to frame j, then [i, j) again and again until it lasts the
                given seconds; each repeat is turned about the vertical and moved so that it
                continues from where the last one ended (the hips' facing and place)
    prolong     the clip played to its end and on: the frame most like its last one found,
                and the stretch after it repeated the same way (the variations' phase
                shift, model/pipeline.py `variations`, shows a walk from a later frame)
    landings    the frames where each foot comes down
    stride_frames   a walk's stride (frames between two landings of one foot), None for a
                content whose feet do not step

Y-up motions (model/pipeline.py turns any input Y-up first). The model/pipeline.py function
`extended` transfers such a prolonged clip with a chain of style variations over it, so the
repeats are not performed alike.
"""

from __future__ import annotations

import numpy as np

from motion import rigs
from motion import rotations as R
from motion.contacts import foot_contacts
from motion.errors import InputError
from motion.kinematics import facing_direction, forward_kinematics, yaw_rotation
from motion.skeleton import Motion

MIN_CYCLE_SECONDS = 0.6
MIN_SWING_SECONDS = 0.2  # a foot off the ground this long, then down: a landing
# A loop is good when its pose and velocity mismatch is within this factor of the best one.
GOOD_MATCH = 1.25


def _body(motion: Motion, name_map=None) -> tuple[np.ndarray, np.ndarray, int]:
    """(world positions (T, J, 3), facing yaw quaternions (T, 4), hips index)."""
    found = rigs.joint_map(motion.skeleton, name_map)
    positions, _ = forward_kinematics(motion)
    forward = facing_direction(
        positions,
        found["UpperLeg_L"],
        found["UpperLeg_R"],
        found["UpperArm_L"],
        found["UpperArm_R"],
    )
    return positions, yaw_rotation(forward), found["Hips"]


def body_poses(motion: Motion, name_map=None) -> tuple[np.ndarray, np.ndarray]:
    """(poses (T, B, 3), velocities (T, B, 3)): the body's joints (the hips and all below
    them) relative to the hips, facing-aligned, and their change over one frame. Joints
    above the hips (a static world anchor such as the Bandai rig's joint_Root) are left
    out: relative to the hips they only say where in the room the body is."""
    positions, yaw, hips = _body(motion, name_map)
    body = joints_below(motion.skeleton.parents, hips)
    local = R.rotate(R.inverse(yaw)[:, None], positions[:, body] - positions[:, hips : hips + 1])
    return local, np.diff(local, axis=0, append=local[-1:])


def body_joints(skeleton, name_map=None) -> list[int]:
    """The hips and every joint below them: a joint above (the Bandai rig's joint_Root, a
    static anchor) says where in the room the body is, not how it moves."""
    return joints_below(skeleton.parents, rigs.joint_map(skeleton, name_map)["Hips"])


def joints_below(parents, joint: int) -> list[int]:
    """The joint and all its descendants (parents: each joint's parent, parents first)."""
    inside = np.zeros(len(parents), dtype=bool)
    inside[joint] = True
    for j, parent in enumerate(parents):
        if parent >= 0 and inside[parent]:
            inside[j] = True
    return [int(j) for j in np.flatnonzero(inside)]


def _mismatch(local, velocity, frames: np.ndarray, j: int) -> np.ndarray:
    """The mean joint distance between frame j and each of `frames` (pose plus velocity)."""
    pose = np.linalg.norm(local[frames] - local[j], axis=-1).mean(axis=1)
    move = np.linalg.norm(velocity[frames] - velocity[j], axis=-1).mean(axis=1)
    return pose + move


def _shortest_cycle(motion: Motion) -> int:
    shortest = int(np.ceil(MIN_CYCLE_SECONDS * motion.fps))
    if motion.num_frames < 2 * shortest:
        error = InputError(
            f"the content is {motion.duration:.2f} s long; extending it needs a cyclic clip "
            f"of at least {2 * MIN_CYCLE_SECONDS:.1f} s"
        )
        error.field = "extend"
        raise error
    return shortest


def find_loop(motion: Motion, name_map=None) -> tuple[int, int, float]:
    """(i, j, mismatch): frame j continues like frame i. The mismatch is the mean distance
    between the two poses (root-relative, facing-aligned) plus that of their velocities over
    one frame, in the motion's units."""
    shortest = _shortest_cycle(motion)
    local, velocity = body_poses(motion, name_map)
    t = motion.num_frames
    cost = np.full((t, t), np.inf)
    for j in range(shortest, t):
        cost[: j - shortest + 1, j] = _mismatch(local, velocity, np.arange(j - shortest + 1), j)
    best = float(cost.min())
    good = np.argwhere(cost <= GOOD_MATCH * best + 1e-9)
    i, j = max(good.tolist(), key=lambda p: (p[1] - p[0], -cost[p[0], p[1]]))
    return int(i), int(j), float(cost[i, j])


def loop_to_end(motion: Motion, name_map=None) -> tuple[int, int, float]:
    """(i, last frame, mismatch): the earlier frame that the clip's last one continues like
    best (at least one shortest cycle before it), as find_loop measures it."""
    shortest = _shortest_cycle(motion)
    local, velocity = body_poses(motion, name_map)
    j = motion.num_frames - 1
    cost = _mismatch(local, velocity, np.arange(j - shortest + 1), j)
    i = int(np.argmin(cost))
    return i, j, float(cost[i])


def landings(motion: Motion, name_map=None) -> tuple[np.ndarray, np.ndarray]:
    """The frames where the left and the right ankle come down. A landing ends a swing of
    at least MIN_SWING_SECONDS: the contact labels flicker as the heel and the toes come
    down, and those are one landing."""
    contacts = foot_contacts(motion, name_map)
    shortest = max(1, int(round(MIN_SWING_SECONDS * motion.fps)))
    out = []
    for column in (0, 2):  # the two ankles (rigs.FEET)
        down = contacts[:, column]
        out.append(
            np.array(
                [
                    t
                    for t in range(shortest, len(down))
                    if down[t] and not down[t - shortest : t].any()
                ],
                dtype=np.int64,
            )
        )
    return out[0], out[1]


def stride_frames(motion: Motion, name_map=None) -> float | None:
    """The median number of frames between two landings of the same foot (a stride), or
    None when either foot lands fewer than 3 times (the content does not walk or run)."""
    left, right = landings(motion, name_map)
    if min(len(left), len(right)) < 3:
        return None
    return float(np.median(np.concatenate([np.diff(left), np.diff(right)])))


def extend(motion: Motion, seconds: float, name_map=None) -> tuple[Motion, dict]:
    """The motion prolonged to `seconds` by repeating its cycle (see the module), and an
    info dict (loop frames, mismatch, repeats)."""
    frames = int(round(seconds * motion.fps))
    if frames <= motion.num_frames:
        error = InputError(
            f"extend {seconds:g} s is not longer than the content ({motion.duration:.2f} s)"
        )
        error.field = "extend"
        raise error
    i, j, mismatch = find_loop(motion, name_map)
    out, repeats = _repeat(motion, frames, i, j, name_map)
    info = {"loop_frames": [i, j], "loop_mismatch": round(mismatch, 4), "repeats": repeats}
    return out, info


def prolong(motion: Motion, frames: int, name_map=None) -> Motion:
    """The motion played to its end and on, to `frames` frames: the stretch after the frame
    most like its last one (loop_to_end) repeats, continuing from where the clip ends."""
    if frames <= motion.num_frames:
        return motion
    i, j, _ = loop_to_end(motion, name_map)
    return _repeat(motion, frames, i, j, name_map)[0]


def _repeat(motion: Motion, frames: int, i: int, j: int, name_map=None) -> tuple[Motion, int]:
    """The motion to frame j, then [i, j) again and again until it has `frames` frames,
    and the number of repeats."""
    positions, yaw, hips = _body(motion, name_map)
    # The rigid move (yaw about the vertical, horizontal shift) that takes frame i's hips
    # placement onto frame j's: each repeat gets one more of it.
    turn = R.multiply(yaw[j], R.inverse(yaw[i]))
    pieces_rot = [motion.rotations[:j]]
    pieces_root = [motion.root_translation[:j]]
    pieces_tr = None if motion.translations is None else [motion.translations[:j]]
    total, so_far = j, R.identity(())
    offset = np.zeros(3)
    last_end = positions[j, hips]  # where the clip's frame j has the hips
    repeats = 0
    while total < frames:
        # This repeat's placement: its frame i where the last repeat's frame j would be,
        # facing the same way (the hips keep their own height).
        so_far = R.multiply(turn, so_far)
        shift = last_end - (R.rotate(so_far, positions[i, hips]) + offset)
        shift[1] = 0.0
        offset = offset + shift
        rot = motion.rotations[i:j].copy()
        rot[:, 0] = R.multiply(so_far[None], rot[:, 0])
        root = R.rotate(so_far[None], motion.root_translation[i:j]) + offset
        # Where this repeat's "frame j" would be: the next one starts there.
        last_end = R.rotate(so_far, positions[j, hips]) + offset
        pieces_rot.append(rot)
        pieces_root.append(root)
        if pieces_tr is not None:
            assert motion.translations is not None
            tr = motion.translations[i:j].copy()
            tr[:, 0] = root
            pieces_tr.append(tr)
        total += j - i
        repeats += 1
    out = motion.copy(
        rotations=np.concatenate(pieces_rot)[:frames],
        root_translation=np.concatenate(pieces_root)[:frames],
        translations=None if pieces_tr is None else np.concatenate(pieces_tr)[:frames],
    )
    return out, repeats
