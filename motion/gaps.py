"""Linear interpolation over missing frames of a time series: the one gap filler.

pose2d uses it to bridge short gaps where no person was found; the model's 2D style input
uses it per joint, holding the first and last seen values at the ends.
"""

from __future__ import annotations

import numpy as np


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True in a 1D bool array."""
    padded = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def fill_gaps(
    values: np.ndarray, valid: np.ndarray, max_gap: int | None = None, hold_ends: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """values (T, ...) with the frames where `valid` (T,) is False filled in.

    A gap between two valid frames is interpolated linearly; a gap at either end is held at
    the nearest valid frame when hold_ends, else left as it is. Gaps longer than max_gap
    frames stay. Returns the filled copy and the (T,) bool mask of frames filled.
    """
    filled = values.copy()
    changed = np.zeros(len(values), bool)
    if not np.any(valid):
        return filled, changed
    for start, stop in runs(~np.asarray(valid, bool)):
        if max_gap is not None and stop - start > max_gap:
            continue
        if start == 0 or stop == len(values):
            if not hold_ends:
                continue
            filled[start:stop] = values[stop] if start == 0 else values[start - 1]
        else:
            before, after = values[start - 1], values[stop]
            weights = (np.arange(start, stop) - (start - 1)) / (stop - start + 1)
            weights = weights.reshape(-1, *([1] * (values.ndim - 1)))
            filled[start:stop] = (1 - weights) * before + weights * after
        changed[start:stop] = True
    return filled, changed
