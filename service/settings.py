"""Service settings: one object, read from STYLIZE_* environment variables (or passed in)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


def default_data_dir() -> Path:
    """$XDG_DATA_HOME/stylize, else ~/.local/share/stylize: survives reboots, per user."""
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "stylize"


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="STYLIZE_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir)
    # None: the bundled model that ships with the package (model/bundled/).
    model_dir: Path | None = None
    max_upload_bytes: int = Field(100 * 1024 * 1024, ge=1)
    max_video_seconds: float = Field(60.0, gt=0)
    # 20k frames: 11 min at 30 fps, nearly 3 min at 120 fps (minutes of CPU per request).
    max_bvh_frames: int = Field(20_000, ge=1)
    max_bvh_joints: int = Field(512, ge=1)
    # Comma-separated or a JSON list: STYLIZE_CORS_ORIGINS=https://a.example,https://b.example
    cors_origins: Annotated[list[str], NoDecode] = []
    # When set, every API call must send it in the X-API-Key header.
    api_key: str | None = None
    workers: int = Field(2, ge=1, le=64)
    queue_length: int = Field(8, ge=0, le=10_000)
    job_result_ttl_seconds: float = Field(3600.0, gt=0)
    # Load the models in the background at start (False: load before serving, as tests may want).
    load_in_background: bool = True
    # The 2D keypoint model for videos: a name in pose2d/keypoint_models.py.
    keypoint_model: str = "blazepose_full"
    # onnxruntime threads per network (None: the CPU count, at most 4).
    onnx_threads: int | None = Field(None, ge=1, le=64)
    # Where records and blobs live: a name in service/storage/__init__.py's STORES.
    store: str = "local"

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value):
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                import json

                return json.loads(text)
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @property
    def tmp_dir(self) -> Path:
        return self.data_dir / "tmp"
