"""Wall time per stage: one mechanism for the transfer's info and the Server-Timing header."""

from __future__ import annotations

import time
from contextlib import contextmanager


class Timings:
    """Seconds per named stage (a stage entered twice adds up), plus sub-stages in `detail`
    that are shown but not added to the total."""

    def __init__(self):
        self.stages: dict[str, float] = {}
        self.detail: dict[str, float] = {}
        self._started = time.perf_counter()

    @contextmanager
    def stage(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.stages[name] = self.stages.get(name, 0.0) + time.perf_counter() - start

    def milliseconds(self) -> dict[str, float]:
        """{stage: ms} and `total`, the wall time since this object was made."""
        out = {name: round(1000.0 * s, 2) for name, s in self.stages.items()}
        out["total"] = round(1000.0 * (time.perf_counter() - self._started), 2)
        return out

    def header(self) -> str:
        """The Server-Timing header value: every stage and detail, and the stages' total."""
        parts = [f"{name};dur={seconds * 1000:.1f}" for name, seconds in self.stages.items()]
        parts += [f"{name};dur={seconds * 1000:.1f}" for name, seconds in self.detail.items()]
        total = sum(self.stages.values())
        return ", ".join([*parts, f"total;dur={total * 1000:.1f}"])
