"""Left-right mirror images of the network's representations (a training augmentation).

The mirror image of a performance is the same performance by someone of the other
handedness: its style is the same. In the facing-aligned frame (+Z forward, +Y up, x the
body's left) it negates x and swaps every `_L` joint with its `_R` partner.

Positions mirror directly. Local rotations do not, because the Bandai rig's joint frames are
not mirror images of each other by one global rule (the left arm's bones run along +x of its
frames, the right arm's along -x, the hips' lateral axis is local y). For each joint j with
partner j' there is a fixed reflection N_j of its local frame with N_j o_k = o_k' for its
children's offsets; the mirrored global rotation of j' is then M G_j N_j (M the world
reflection), and its local rotation N_parent(j) L_j N_j: forward kinematics of the mirrored
rotations gives the mirrored positions. Each N_j is one of the four axis reflections (det -1),
chosen where the offsets leave it open (twist axes, end joints) so that the mirrored average
rotation of j matches the average rotation of j' in the data.
"""

from __future__ import annotations

import itertools

import numpy as np

from motion import rotations as R

WORLD_FLIP = np.array([-1.0, 1.0, 1.0])  # x is the body's left in the facing-aligned frame
WORLD = np.diag(WORLD_FLIP)
# The axis reflections a joint's local frame can need (det -1).
REFLECTIONS = [np.diag(s) for s in itertools.product((1.0, -1.0), repeat=3) if np.prod(s) < 0]


def partners(joints) -> np.ndarray:
    """Index of each joint's mirror partner (`_L` <-> `_R`; itself for the middle joints)."""
    names = list(joints)
    other = {"_L": "_R", "_R": "_L"}
    swap = [
        names.index(n[:-2] + other[n[-2:]]) if n[-2:] in other else i for i, n in enumerate(names)
    ]
    if swap == list(range(len(names))):
        raise ValueError(f"no _L / _R joint pairs to swap among {names}")
    return np.array(swap)


def positions(p: np.ndarray, joints) -> np.ndarray:
    """The mirror image of positions (..., J, 3) in the facing-aligned frame."""
    return p[..., partners(joints), :] * WORLD_FLIP.astype(p.dtype)


def local_reflections(parents, offsets, joints, reference) -> np.ndarray:
    """(J, 3, 3) each joint's local reflection N_j (see the module's docstring).

    offsets (J, 3): the rig's joint offsets in their parents' frames; reference (J, 4): the
    data's average local rotation per joint (stats.npz `content_reference`)."""
    parents, offsets = np.asarray(parents), np.asarray(offsets, dtype=np.float64)
    swap = partners(joints)
    ref = R.to_matrix(R.normalize(np.asarray(reference, dtype=np.float64).reshape(-1, 4)))
    out = np.zeros((len(swap), 3, 3))
    for j in range(len(swap)):  # parents come before their children
        above = WORLD if parents[j] < 0 else out[parents[j]]
        children = np.flatnonzero(parents == j)
        scale = max(1.0, float(np.abs(offsets[children]).max())) if len(children) else 1.0

        def misfit(n, j=j, above=above, children=children, scale=scale):
            bones = max(
                (np.abs(n @ offsets[k] - offsets[swap[k]]).max() for k in children), default=0.0
            )
            rotation = np.abs(above @ ref[j] @ n - ref[swap[j]]).max()
            return (round(bones / scale, 2), rotation)  # the offsets first, the data second

        out[j] = min(REFLECTIONS, key=misfit)
        worst = misfit(out[j])[0]
        if worst > 0.05:
            raise ValueError(f"joint {joints[j]}: no reflection maps its bones onto its partner's")
    return out


def features(f: np.ndarray, parents, reflections: np.ndarray, joints, reference) -> np.ndarray:
    """The mirror image of content features (..., 4J): local rotations N_p L_j N_j, moved to
    the partner joint, each sign chosen in the partner's reference hemisphere as data prep
    does."""
    parents = np.asarray(parents)
    q = f.reshape(*f.shape[:-1], -1, 4).astype(np.float64)
    above = np.stack([WORLD if p < 0 else reflections[p] for p in parents])
    m = above @ R.to_matrix(R.normalize(q)) @ reflections
    mirrored = R.from_matrix(m)[..., partners(joints), :]
    ref = np.asarray(reference, dtype=np.float64).reshape(-1, 4)
    sign = np.where(np.sum(mirrored * ref, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return (mirrored * sign).reshape(f.shape).astype(f.dtype)
