"""What a stored job runs (service/jobs.py's runner), by its spec's kind: a transfer
(POST /jobs/transfer, and POST /transfer with a broker) or, with a broker, a style code
(POST /style-code). The one place that knows both routers' job functions."""

from __future__ import annotations

from pathlib import Path

from service import transfer_job
from service.engine import Engine
from service.metrics import Metrics
from service.routers import style_codes


def run(engine: Engine, metrics: Metrics, spec: dict, folder: Path, progress, checkpoint):
    if spec.get("kind") == "style_code":
        return style_codes.run_style_code_job(engine, metrics, spec, folder, progress, checkpoint)
    return transfer_job.run_job(engine, metrics, spec, folder, progress, checkpoint)
