"""The named style library (model/bundled/styles.json): a mean style code per training style,
and the spread of each style's training-window codes around it (style_spread.npz: principal
directions and the standard deviation along each), which variations sample within.

model/training/library.py builds both; this reads them and answers lookups.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from model.runtime.errors import ModelInputError, UnknownStyleError

LIBRARY_FILE = "styles.json"
SPREAD_FILE = "style_spread.npz"


class StyleLibrary:
    def __init__(
        self, document: dict, spread: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
    ):
        self.document = document
        # style -> ((K, 144) principal directions, (K,) std along each) of its window codes
        self.spreads = spread or {}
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
        spread: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if (Path(model_dir) / SPREAD_FILE).exists():
            with np.load(Path(model_dir) / SPREAD_FILE) as z:
                for k, name in enumerate(z["styles"].tolist()):
                    spread[str(name)] = (z["directions"][k], z["scales"][k])
        return cls(json.loads(path.read_text()) if path.exists() else {}, spread)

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

    def spread(self, style: str) -> tuple[np.ndarray, np.ndarray]:
        """((K, 144) principal directions, (K,) standard deviations) of the style's training
        window codes; ModelInputError when the model has no spread for it."""
        self.code(style)
        if style not in self.spreads:
            raise ModelInputError(
                f"the model has no recorded spread for style {style!r} ({SPREAD_FILE}); "
                "build it with `stylize data spread`"
            )
        return self.spreads[style]
