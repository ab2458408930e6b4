"""pose2d: 2D joint tracks from videos (bundled BlazePose ONNX) or from OpenPose / COCO JSON.

Public API:
    track_video(path, **options) -> Tracks      video -> keypoints per source frame
    read_openpose(path) -> Tracks               OpenPose BODY_25 JSON folder or zip
    read_coco(path, fps=30.0) -> Tracks         COCO-17 keypoint JSON
    Tracks.to_json() / Tracks.from_json(text)   the documented tracks JSON
    style_input(tracks, fps=30.0)               (T, len(STYLE_JOINTS), 2) + confidences
    VideoError                                  the typed error for bad input
"""

from pose2d.errors import VideoError
from pose2d.importers import read_coco, read_keypoints, read_openpose
from pose2d.joints import STYLE_JOINTS, style_input
from pose2d.selection import FrameDifferences, Selection, select_frames, shot_cuts
from pose2d.tracking import track_video
from pose2d.tracks import Tracks

__all__ = [
    "STYLE_JOINTS",
    "FrameDifferences",
    "Selection",
    "Tracks",
    "VideoError",
    "read_coco",
    "read_keypoints",
    "read_openpose",
    "select_frames",
    "shot_cuts",
    "style_input",
    "track_video",
]
