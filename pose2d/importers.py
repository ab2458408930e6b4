"""Keypoints computed elsewhere -> Tracks: OpenPose BODY_25 JSON (folder or zip), COCO-17 JSON."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np

from pose2d.errors import VideoError
from pose2d.joints import COCO_17, OPENPOSE_BODY_25
from pose2d.tracks import Tracks


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _as_points(flat, count: int, source: str) -> np.ndarray:
    """(count, 3) float32; a (0, 0, 0) joint becomes NaN x, y with confidence 0."""
    points = np.asarray(flat, np.float32)
    if points.size != count * 3:
        raise VideoError(f"{source}: expected {count * 3} keypoint values, got {points.size}")
    points = points.reshape(count, 3).copy()
    absent = (points == 0).all(axis=1)
    points[absent, :2] = np.nan
    points[:, 2] = np.clip(points[:, 2], 0.0, 1.0)
    return points


def _follow_one(people: list[list[np.ndarray]]) -> list[np.ndarray | None]:
    """One person per frame: the largest at the start, then whoever is nearest the last choice."""
    chosen: list[np.ndarray | None] = []
    last_centre: np.ndarray | None = None
    for candidates in people:
        if not candidates:
            chosen.append(None)
            continue
        centres = [np.nanmean(p[:, :2], axis=0) for p in candidates]
        if last_centre is None:
            extents = [
                np.nanprod(np.nanmax(p[:, :2], 0) - np.nanmin(p[:, :2], 0)) for p in candidates
            ]
            pick = int(np.nanargmax(extents))
        else:
            pick = int(np.nanargmin([np.hypot(*(c - last_centre)) for c in centres]))
        chosen.append(candidates[pick])
        last_centre = centres[pick]
    return chosen


def _tracks(
    rows: list[np.ndarray | None],
    joints: tuple[str, ...],
    fps: float,
    model: str,
    width: int | None,
    height: int | None,
) -> Tracks:
    if not any(row is not None for row in rows):
        raise VideoError("no person in any frame of the keypoint files")
    missing = np.full((len(joints), 3), np.nan, np.float32)
    keypoints = np.stack([missing if row is None else row for row in rows])
    # Without a stated frame size, the keypoints' extent is the best estimate there is.
    width = width or int(np.ceil(np.nanmax(keypoints[:, :, 0])))
    height = height or int(np.ceil(np.nanmax(keypoints[:, :, 1])))
    found = np.array([row is not None for row in rows])
    return Tracks(
        fps=fps,
        width=width,
        height=height,
        model=model,
        joints=joints,
        keypoints=keypoints,
        person_found=found,
        interpolated=np.zeros(len(rows), bool),
        times=np.arange(len(rows)) / fps,
    )


def _openpose_documents(path: Path) -> list[tuple[str, bytes]]:
    if path.is_dir():
        files = sorted(path.glob("*.json"), key=lambda p: _natural_key(p.name))
        return [(p.name, p.read_bytes()) for p in files]
    try:
        with zipfile.ZipFile(path) as archive:
            names = sorted((n for n in archive.namelist() if n.endswith(".json")), key=_natural_key)
            return [(name, archive.read(name)) for name in names]
    except zipfile.BadZipFile as exc:
        raise VideoError(f"not a zip of OpenPose JSON files: {path.name}") from exc


def read_openpose(
    path: str | Path, fps: float = 30.0, width: int | None = None, height: int | None = None
) -> Tracks:
    """OpenPose BODY_25 output (one JSON per frame, in a folder or a zip) as Tracks.

    Files are ordered by name (numbers compared as numbers). With several people in a frame
    the largest at the start is followed. Frame size defaults to the keypoints' extent.
    """
    path = Path(path)
    if not path.exists():
        raise VideoError(f"no such file or folder: {path}")
    documents = _openpose_documents(path)
    if not documents:
        raise VideoError(f"no OpenPose JSON files in {path.name}")
    people = []
    for name, raw in documents:
        try:
            document = json.loads(raw)
            people.append(
                [_as_points(person["pose_keypoints_2d"], 25, name) for person in document["people"]]
            )
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise VideoError(f"{name}: not an OpenPose JSON file ({exc})") from exc
    return _tracks(_follow_one(people), OPENPOSE_BODY_25, fps, "openpose_body25", width, height)


def read_coco(
    path: str | Path, fps: float = 30.0, width: int | None = None, height: int | None = None
) -> Tracks:
    """COCO-17 person keypoints as Tracks, one frame per image, images ordered by id.

    Accepts a results list ``[{"image_id", "keypoints": [51 numbers], ...}]`` or a dataset
    document with ``"annotations"`` (and ``"images"``, which also give the frame size).
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise VideoError(f"{path.name}: not a readable JSON file ({exc})") from exc
    return coco_to_tracks(document, fps, width, height, path.name)


def coco_to_tracks(
    document,
    fps: float = 30.0,
    width: int | None = None,
    height: int | None = None,
    source: str = "COCO JSON",
) -> Tracks:
    annotations = document.get("annotations") if isinstance(document, dict) else document
    if not isinstance(annotations, list):
        raise VideoError(f"{source}: expected a list of COCO keypoint annotations")
    images = document.get("images", []) if isinstance(document, dict) else []
    try:
        image_ids = sorted({a["image_id"] for a in annotations} | {i["id"] for i in images})
        by_image: dict = {image_id: [] for image_id in image_ids}
        for annotation in annotations:
            by_image[annotation["image_id"]].append(_as_points(annotation["keypoints"], 17, source))
    except (KeyError, TypeError) as exc:
        raise VideoError(f"{source}: not COCO keypoint annotations ({exc})") from exc
    if images and width is None:
        width, height = int(images[0]["width"]), int(images[0]["height"])
    rows = _follow_one([by_image[image_id] for image_id in image_ids])
    return _tracks(rows, COCO_17, fps, "coco17", width, height)


def read_keypoints(path: str | Path, fps: float | None = 30.0) -> Tracks:
    """Any supported keypoint input: tracks JSON, OpenPose folder/zip, or COCO-17 JSON.

    fps: the frame rate of OpenPose and COCO files, which do not carry one (None: raise
    VideoError for them). A tracks JSON carries its own frame times; fps is ignored there."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower() == ".zip":
        return read_openpose(path, _required_fps(fps, "OpenPose"))
    try:
        document = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise VideoError(f"{path.name}: not a readable JSON file ({exc})") from exc
    if isinstance(document, dict) and "frames" in document and "joints" in document:
        return Tracks.from_dict(document)
    return coco_to_tracks(document, _required_fps(fps, "COCO"), source=path.name)


def _required_fps(fps: float | None, kind: str) -> float:
    if fps is None:
        raise VideoError(
            f"{kind} keypoints do not say their frame rate: give the video's (--fps on the "
            "command line, keypoints_fps in the API)"
        )
    return float(fps)
