"""The motion data model: a Skeleton (the rig) and a Motion (its animation).

Conventions used everywhere in the project:
- Quaternions are (w, x, y, z), unit length, Hamilton product, active rotations of column
  vectors: v' = q v q*.
- A joint's global rotation is parent_global * local; its world position is
  parent_position + parent_global.rotate(local_translation).
- Euler orders are written as the BVH channel order, e.g. "ZXY" means R = Rz @ Rx @ Ry.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy with its rest pose and the channel layout of each joint."""

    names: tuple[str, ...]
    parents: np.ndarray  # (J,) int, -1 for the root; parents[j] < j
    offsets: np.ndarray  # (J, 3) rest translation of each joint relative to its parent
    channels: tuple[tuple[str, ...], ...]  # per joint, the BVH channel names in file order
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)  # joint -> End Site offset

    def __post_init__(self):
        object.__setattr__(self, "parents", np.asarray(self.parents, dtype=np.int64))
        object.__setattr__(self, "offsets", np.asarray(self.offsets, dtype=np.float64))
        if len(self.names) != len(self.parents) or self.offsets.shape != (len(self.names), 3):
            raise ValueError("names, parents and offsets disagree on the joint count")
        if any(p >= j for j, p in enumerate(self.parents)):
            raise ValueError("joints must come after their parents")

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rotation_order(self, joint: int) -> str:
        """The joint's Euler order as written in the file, e.g. 'ZXY' ('ZXY' if it has none)."""
        order = "".join(c[0] for c in self.channels[joint] if c in ROTATION_CHANNELS)
        return order if len(order) == 3 else "ZXY"

    def has_position_channels(self, joint: int) -> bool:
        return any(c in POSITION_CHANNELS for c in self.channels[joint])

    def children(self, joint: int) -> list[int]:
        return [j for j, p in enumerate(self.parents) if p == joint]


@dataclass(eq=False)
class Motion:
    """An animation of a skeleton: plain numpy arrays, nothing hidden.

    rotations:        (T, J, 4) local joint rotations, unit quaternions (w, x, y, z)
    root_translation: (T, 3) the root joint's position
    translations:     (T, J, 3) per-joint local translations where the file animates them
                      (joints without position channels hold their rest offset), else None
    frame_time:       seconds per frame
    """

    skeleton: Skeleton
    rotations: np.ndarray
    root_translation: np.ndarray
    frame_time: float
    translations: np.ndarray | None = None

    def __post_init__(self):
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.root_translation = np.asarray(self.root_translation, dtype=np.float64)
        t, j = self.rotations.shape[:2]
        if self.rotations.shape != (t, self.skeleton.num_joints, 4):
            raise ValueError(f"rotations must be (T, {self.skeleton.num_joints}, 4)")
        if self.root_translation.shape != (t, 3):
            raise ValueError("root_translation must be (T, 3)")
        if self.translations is not None:
            self.translations = np.asarray(self.translations, dtype=np.float64)
            if self.translations.shape != (t, j, 3):
                raise ValueError("translations must be (T, J, 3)")

    @property
    def num_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        return self.num_frames * self.frame_time

    def local_translations(self) -> np.ndarray:
        """(T, J, 3) translation of every joint relative to its parent, root included."""
        if self.translations is not None:
            local = self.translations.copy()
        else:
            local = np.broadcast_to(
                self.skeleton.offsets, (self.num_frames, self.skeleton.num_joints, 3)
            ).copy()
        local[:, 0] = self.root_translation
        return local

    def copy(self, **changes) -> Motion:
        """A deep copy, with any fields replaced."""
        fresh = replace(
            self,
            rotations=self.rotations.copy(),
            root_translation=self.root_translation.copy(),
            translations=None if self.translations is None else self.translations.copy(),
        )
        return replace(fresh, **changes) if changes else fresh
