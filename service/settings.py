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


def _default_keypoint_model() -> str:
    from pose2d.keypoint_models import DEFAULT  # reads the CPU's flags: only when needed

    return DEFAULT


EMPTY_KEY = (
    "STYLIZE_API_KEY is set but empty: set it to the key clients must send, or unset it "
    "(an empty value never turns API keys off)"
)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="STYLIZE_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir)
    # None: the bundled model that ships with the package (model/bundled/).
    model_dir: Path | None = None
    max_upload_bytes: int = Field(100 * 1024 * 1024, ge=1)
    max_video_seconds: float = Field(60.0, gt=0)
    # Files in a keypoints zip (one OpenPose JSON per frame): 60 s at 240 fps is 14,400.
    max_keypoint_files: int = Field(20_000, ge=1)
    # Pixels per frame (4K UHD): decoding and person detection cost grows with it.
    max_video_pixels: int = Field(3840 * 2160, ge=1)
    # 20k frames: 11 min at 30 fps, nearly 3 min at 120 fps (minutes of CPU per request).
    max_bvh_frames: int = Field(20_000, ge=1)
    max_bvh_joints: int = Field(512, ge=1)
    # The work of a transfer follows the clip's duration (it is resampled to the model's
    # 30 fps), not its frame count: 10 min is 18k frames at 30 fps.
    max_bvh_seconds: float = Field(600.0, gt=0)
    # Frame Time range: 1000 fps .. 1 fps.
    min_bvh_frame_time: float = Field(0.001, gt=0)
    max_bvh_frame_time: float = Field(1.0, gt=0)
    # |OFFSET| and |position channel| in the file's units (cm, m, inches...): a skeleton
    # 100 m long or a root 10 km away is a broken file, and 1e300 overflows.
    max_bvh_offset: float = Field(1e4, gt=0)
    max_bvh_position: float = Field(1e6, gt=0)
    # Comma-separated or a JSON list: STYLIZE_CORS_ORIGINS=https://a.example,https://b.example
    cors_origins: Annotated[list[str], NoDecode] = []
    # When set, every API call must send it in the X-API-Key header: the one key of a
    # single-tenant install (more tenants: `stylize keys add`, service/keys.py). Set but
    # empty (or blank) is refused at start: it must never read as "no keys".
    api_key: str | None = None
    # /metrics answers without a key (for a scraper on a private network).
    metrics_open: bool = False
    workers: int = Field(2, ge=1, le=64)
    queue_length: int = Field(8, ge=0, le=10_000)
    job_result_ttl_seconds: float = Field(3600.0, gt=0)
    # How long an expired job's id still answers 410 "expired" rather than 404.
    job_tombstone_seconds: float = Field(7 * 86400.0, ge=0)
    # Connections: the whole request head must arrive within HEADER_TIMEOUT; a body that
    # sends nothing for BODY_TIMEOUT seconds is answered 408; past MAX_CONNECTIONS open
    # connections, new ones are closed at once (each holds a file descriptor).
    header_timeout_seconds: float = Field(10.0, gt=0)
    body_timeout_seconds: float = Field(30.0, gt=0)
    max_connections: int = Field(512, ge=1)
    # Connections the OS queues for accepting: also how many the event loop takes in one go
    # (uvicorn's 2048 let a flood of connects delay /healthz by 400 ms at a time).
    listen_backlog: int = Field(128, ge=1)
    # Load the models in the background at start (False: load before serving, as tests may want).
    load_in_background: bool = True
    # The 2D keypoint model for videos: a name in pose2d/keypoint_models.py (default: the
    # 8-bit BlazePose where this CPU computes 8-bit products exactly, else full precision).
    keypoint_model: str = Field(default_factory=_default_keypoint_model)
    # onnxruntime threads per network (None: the CPU count, at most 4).
    onnx_threads: int | None = Field(None, ge=1, le=64)
    # Where records and blobs live: a name in service/storage/__init__.py's STORES.
    store: str = "local"
    # Scale-out (docs: README "Scale-out"). None: the embedded defaults, all under data_dir.
    # The database of records, jobs and keys: sqlite:///PATH or postgresql://USER@HOST/DB
    # (None: sqlite under data_dir, store.sqlite3). Migrated to the newest schema at start.
    database_url: str | None = None
    # Where blobs live: a folder (None: data_dir/blobs) or s3://BUCKET/PREFIX; an
    # S3-compatible server (MinIO...) by its endpoint, credentials from the standard
    # AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY / AWS_DEFAULT_REGION variables.
    blob_url: str | None = None
    s3_endpoint_url: str | None = None
    # Where jobs run: None runs them in this process (the thread pool above); a broker URL
    # (redis://HOST:6379/0 or amqp://USER:PASS@HOST:5672/) queues them for `stylize worker`
    # processes, and this process only accepts, stores and answers.
    queue_url: str | None = None
    # Broker mode: a worker that stopped heartbeating this long is taken for dead and its
    # unacknowledged jobs go to another (Redis; RabbitMQ redelivers when the connection drops).
    queue_heartbeat_seconds: float = Field(30.0, gt=0)
    # The broker's queue: API processes and workers of one install share it.
    queue_name: str = Field("stylize-jobs", pattern=r"^[A-Za-z0-9_.-]{1,100}$")

    @field_validator("api_key")
    @classmethod
    def _no_empty_key(cls, value: str | None) -> str | None:
        if value is not None and not value.strip():
            raise ValueError(EMPTY_KEY)
        return value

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


def sqlite_url(data_dir: Path) -> str:
    """The embedded database: store.sqlite3 in the data dir (STYLIZE_DATABASE_URL unset)."""
    return f"sqlite:///{Path(data_dir).resolve() / 'store.sqlite3'}"
