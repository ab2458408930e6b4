"""The one place ONNX sessions are made: the style transfer networks (model.runtime) and the
keypoint models (pose2d). It lives in the lowest layer so that neither imports the other or
reaches up a layer for it (motion < pose2d < model < service)."""

from __future__ import annotations

import os
from pathlib import Path

import onnxruntime as ort


def default_threads() -> int:
    return max(1, min(4, os.cpu_count() or 1))


def open_session(path: str | Path | bytes, threads: int | None = None) -> ort.InferenceSession:
    """A CPU session on `threads` intra-op threads (default: the CPU count, at most 4), of an
    ONNX file or of a serialised model (bytes)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads or default_threads()
    options.inter_op_num_threads = 1
    # Spinning workers steal the cores the decode thread and other processes need; on a
    # shared 2-core box that made inference 2x slower when the machine was busy.
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    model = path if isinstance(path, bytes) else str(path)
    return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
