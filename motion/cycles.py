"""Cyclic motions (a walk, a run) prolonged by repeating their cycle.

    find_loop   the frames i < j where the clip comes back to the same pose moving the same
                way (root-relative, facing-aligned joint positions and velocities), the
                longest stretch among the good matches
    extend      the clip played to frame j, then [i, j) again and again until it lasts the
                given seconds; each repeat is turned about the vertical and moved so that it
                continues from where the last one ended (the hips' facing and place)

Y-up motions (model/pipeline.py turns any input Y-up first). The model/pipeline.py function
`extended` transfers such a prolonged clip with a chain of style variations over it, so the
repeats are not performed alike.
"""

from __future__ import annotations

import numpy as np

from motion import rigs
from motion import rotations as R
from motion.errors import InputError
from motion.kinematics import facing_direction, forward_kinematics, yaw_rotation
from motion.skeleton import Motion

MIN_CYCLE_SECONDS = 0.6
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


def find_loop(motion: Motion, name_map=None) -> tuple[int, int, float]:
    """(i, j, mismatch): frame j continues like frame i. The mismatch is the mean distance
    between the two poses (root-relative, facing-aligned) plus that of their velocities over
    one frame, in the motion's units."""
    positions, yaw, hips = _body(motion, name_map)
    local = R.rotate(R.inverse(yaw)[:, None], positions - positions[:, hips : hips + 1])
    velocity = np.diff(local, axis=0, append=local[-1:])
    t = motion.num_frames
    shortest = int(np.ceil(MIN_CYCLE_SECONDS * motion.fps))
    if t < 2 * shortest:
        error = InputError(
            f"the content is {motion.duration:.2f} s long; extending it needs a cyclic clip "
            f"of at least {2 * MIN_CYCLE_SECONDS:.1f} s"
        )
        error.field = "extend"
        raise error
    flat = local.reshape(t, -1)
    speed = velocity.reshape(t, -1)
    cost = np.full((t, t), np.inf)
    joints = local.shape[1]
    for i in range(t - shortest):
        pose = np.linalg.norm((flat[i + shortest :] - flat[i]).reshape(-1, joints, 3), axis=-1)
        move = np.linalg.norm((speed[i + shortest :] - speed[i]).reshape(-1, joints, 3), axis=-1)
        cost[i, i + shortest :] = pose.mean(axis=1) + move.mean(axis=1)
    best = float(cost.min())
    good = np.argwhere(cost <= GOOD_MATCH * best + 1e-9)
    i, j = max(good.tolist(), key=lambda p: (p[1] - p[0], -cost[p[0], p[1]]))
    return int(i), int(j), float(cost[i, j])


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
    info = {"loop_frames": [i, j], "loop_mismatch": round(mismatch, 4), "repeats": repeats}
    return out, info
