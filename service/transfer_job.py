"""A prepared transfer: what it runs, as a stored job's spec and back (a worker's or a
restarted server's), and the headers its answer carries."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from model.options import TransferOptions, build
from service.engine import Engine, StyleSource, Timings, TransferResult
from service.metrics import Metrics
from service.uploads import remove_upload


@dataclass
class Prepared:
    """A transfer's inputs, checked and copied so a worker can run it after the response."""

    content: bytes | None
    motion_id: str | None
    style: StyleSource
    options: TransferOptions
    format: str
    variations: int | None = None
    seed: int | None = None
    variation_spread: float | None = None
    extend: float | None = None
    variation_timing: float | None = None
    variation_noise: float | None = None

    def cleanup(self) -> None:
        remove_upload(self.style.video)
        remove_upload(self.style.keypoints)

    def job_spec(self) -> tuple[dict, dict[str, bytes | Path]]:
        """What a job stores to run again after a restart: the options, and the input files
        (bytes to write, upload paths to move) by their names in the job's folder."""
        files = self.style.job_files()
        if self.content is not None:
            files["content.bvh"] = self.content
        spec = {
            "motion_id": self.motion_id,
            "options": self.options.model_dump(mode="json"),
            "format": self.format,
            **self.style.job_fields(),
            "variations": self.variations,
            "seed": self.seed,
            "variation_spread": self.variation_spread,
            "extend": self.extend,
            "variation_timing": self.variation_timing,
            "variation_noise": self.variation_noise,
            "files": sorted(files),
        }
        return spec, files

    @classmethod
    def from_job(cls, spec: dict, folder: Path) -> Prepared:
        style = StyleSource.from_job(spec, folder)
        content = (folder / "content.bvh").read_bytes() if "content.bvh" in spec["files"] else None
        if "options" in spec:
            options = TransferOptions.model_validate(spec["options"])
        else:  # a job stored before the options model: its three options
            options = build(
                strength=spec.get("strength"),
                foot_fix=spec.get("foot_fix"),
                velocity_warp=spec.get("velocity_warp"),
            )
        return cls(
            content,
            spec["motion_id"],
            style,
            options,
            spec.get("format", "bvh"),
            spec.get("variations"),
            spec.get("seed"),
            spec.get("variation_spread"),
            spec.get("extend"),
            spec.get("variation_timing"),
            spec.get("variation_noise"),
        )


def run_transfer(
    engine: Engine,
    job: Prepared,
    timings: Timings,
    progress=None,
    checkpoint: Callable[[], None] | None = None,
) -> TransferResult:
    content = job.content
    if content is None:
        assert job.motion_id is not None  # prepare() required one of the two
        content = engine.stored_motion_bytes(job.motion_id, job.style.owner)
    kwargs: dict = {} if progress is None else {"progress": progress}
    if checkpoint is not None:
        kwargs["checkpoint"] = checkpoint
    if job.variations is not None:
        kwargs.update(variations=job.variations, seed=job.seed or 0)
    if job.extend is not None:
        kwargs.update(extend=job.extend, seed=job.seed or 0)
    if job.variation_spread is not None:
        kwargs["variation_spread"] = job.variation_spread
    if job.variation_timing is not None:
        kwargs["variation_timing"] = job.variation_timing
    if job.variation_noise is not None:
        kwargs["variation_noise"] = job.variation_noise
    return engine.transfer(
        content, job.style, options=job.options, fmt=job.format, timings=timings, **kwargs
    )


def run_job(engine: Engine, metrics: Metrics, spec: dict, folder: Path, progress, checkpoint):
    """A stored transfer job: its result and the headers to keep."""
    timings = Timings()
    result = run_transfer(engine, Prepared.from_job(spec, folder), timings, progress, checkpoint)
    metrics.observe_stages(timings.stages)
    meta = {"headers": result_headers(result, timings.header())}
    return result.data, {**meta, "media_type": result.media_type}


def result_headers(result: TransferResult, timing_header: str) -> dict[str, str]:
    info = result.info
    suffix = "zip" if result.variations else result.format
    headers = {
        "Content-Disposition": f'attachment; filename="stylized.{suffix}"',
        "Server-Timing": timing_header,
        "X-Style-Source": result.style.source,
        "X-Up-Axis": str(info.get("up_axis", "Y")),
        "X-Frame-Range": "{}-{}".format(*info.get("frame_range", [0, 0])),
        "X-Frames": str(info.get("frames_out", "")),
    }
    if result.style.code_id:
        headers["X-Style-Code-Id"] = result.style.code_id
    if result.style.source == "library":
        headers["X-Style"] = result.style.facts.get("style", "")
    facts = result.style.facts
    if "frame_range" in facts:
        headers["X-Style-Frame-Range"] = "{}-{}".format(*facts["frame_range"])
        headers["X-Style-Confidence"] = f"{facts['confidence']:.3f}"
    if result.content_facts.get("end_note"):
        headers["X-Trim-Warning"] = result.content_facts["end_note"]
    if result.content_facts.get("rig"):
        headers["X-Content-Rig"] = result.content_facts["rig"]
    if "timeline" in facts:
        headers["X-Timeline"] = json.dumps(facts["timeline"], separators=(",", ":"))
    if result.variations:
        headers["X-Variations"] = str(result.variations)
        headers["X-Seed"] = str(info.get("seed", 0))
    return headers
