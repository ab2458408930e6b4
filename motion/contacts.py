"""Foot contact labels from height and speed, in units of the rig's own leg length."""

from __future__ import annotations

import numpy as np

from motion import rigs
from motion.gaps import runs
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

# Thresholds as fractions of the leg length (hips to ankles, about 0.5 of body height).
HEIGHT = 0.06  # a foot joint this close to its lowest height in the clip may be planted...
SPEED = 0.6  # ...if it also moves slower than this many leg lengths per second
# Contacts and gaps between contacts shorter than this (seconds) are noise of the thresholds
# (a heel that trembles at the height limit), not steps: a one-frame gap in a stance made
# the cleanup release and re-pin the foot within four frames (model/README.md).
SHORTEST = 0.1


def foot_contacts(
    motion: Motion, name_map=None, height: float = HEIGHT, speed: float = SPEED
) -> np.ndarray:
    """(T, 4) bool: contact of (left ankle, left toes, right ankle, right toes).

    The columns follow rigs.FEET. A rig without toe joints reports each ankle twice. A joint's
    ground level is its own low percentile over the clip (rigs disagree on how high an ankle
    stands), so the clip must touch the ground somewhere, as locomotion does.
    """
    found = rigs.joint_map(motion.skeleton, name_map)
    joints = []
    for ankle, toes in (("Foot_L", "Toes_L"), ("Foot_R", "Toes_R")):
        joints += [found[ankle], found.get(toes, found[ankle])]
    positions, _ = forward_kinematics(motion)
    unit = rigs.leg_length(motion.skeleton, name_map)
    return contacts_from_positions(positions[:, joints], motion.frame_time, unit, height, speed)


def contacts_from_positions(
    feet: np.ndarray,
    frame_time: float,
    unit: float,
    height: float = HEIGHT,
    speed: float = SPEED,
) -> np.ndarray:
    """(T, F) bool contacts of foot joint positions (T, F, 3), Y up, thresholds in `unit`s."""
    feet = np.asarray(feet, dtype=np.float64)
    if len(feet) < 2:
        return np.ones(feet.shape[:2], dtype=bool)
    ground = np.percentile(feet[..., 1], 2.0, axis=0)
    low = feet[..., 1] - ground < height * unit
    # Central differences: a frame's speed looks both ways, so planted frames next to a lift
    # are not cut short.
    velocity = np.gradient(feet, frame_time, axis=0)
    slow = np.linalg.norm(velocity, axis=-1) < speed * unit
    frames = max(1, round(SHORTEST / frame_time))
    return np.stack([_debounced(c, frames) for c in (low & slow).T], axis=1)


def _debounced(planted: np.ndarray, frames: int) -> np.ndarray:
    """planted (T,) bool with gaps shorter than `frames` between two contacts filled, then
    contacts shorter than `frames` dropped; runs that touch the clip's ends may be cut by
    it and stay. Filling first favours stances: a stance that flickers twice stays one."""
    out = planted.copy()
    inside = lambda start, stop: start > 0 and stop < len(out)  # noqa: E731
    for start, stop in runs(~out):
        if inside(start, stop) and stop - start < frames:
            out[start:stop] = True
    for start, stop in runs(out):
        if inside(start, stop) and stop - start < frames:
            out[start:stop] = False
    return out


def skating(feet: np.ndarray, contacts: np.ndarray, frame_time: float) -> float:
    """Mean horizontal speed (units per second) of foot joints over their contact frames."""
    step = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) / frame_time
    both = contacts[1:] & contacts[:-1]
    return float(step[both].mean()) if np.any(both) else 0.0
