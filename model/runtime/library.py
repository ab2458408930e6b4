"""The named style library (model/bundled/styles.json): a mean style code per training style.

model/training/library.py builds it; this reads it and answers lookups.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from model.runtime.errors import UnknownStyleError

LIBRARY_FILE = "styles.json"


class StyleLibrary:
    def __init__(self, document: dict):
        self.document = document
        entries = document.get("styles", {})
        self.names: list[str] = sorted(entries)
        self._codes = {k: np.asarray(v["code"], dtype=np.float32) for k, v in entries.items()}
        self._velocities = {k: v.get("velocity") for k, v in entries.items()}
        # E[V_2D / V_3D] of training clips under the training's random projections: a 2D view
        # loses the depth component of every joint's speed.
        self.velocity_2d_calibration = float(document.get("velocity_2d_calibration", 1.0))

    @classmethod
    def load(cls, model_dir: Path) -> StyleLibrary:
        """The library of a model folder (empty when it has none)."""
        path = Path(model_dir) / LIBRARY_FILE
        return cls(json.loads(path.read_text()) if path.exists() else {})

    def code(self, style: str) -> np.ndarray:
        if style not in self._codes:
            raise UnknownStyleError(
                f"unknown style {style!r}; the library has: {', '.join(self.names)}"
            )
        return self._codes[style].copy()

    def velocity(self, style: str) -> float | None:
        """The mean velocity factor of the style's training clips (None if not recorded)."""
        self.code(style)  # same error for an unknown name
        v = self._velocities.get(style)
        return None if v is None else float(v)

    def nearest(self, code: np.ndarray, k: int = 3) -> list[tuple[str, float]]:
        """The k styles nearest to `code`, by Euclidean distance, nearest first."""
        dist = sorted((float(np.linalg.norm(code - c)), n) for n, c in self._codes.items())
        return [(n, d) for d, n in dist[: max(0, int(k))]]
