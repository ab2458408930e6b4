"""Bad input gives one typed error (VideoError, an InputError) with a message a user can act on."""

import cv2
import numpy as np
import pytest

from motion.errors import InputError
from motion.paths import samples_dir
from pose2d import VideoError, read_coco, read_openpose, track_video
from service.cli import main

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"


def write_video(path, frames, fps=25.0):
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def test_video_error_is_an_input_error():
    assert issubclass(VideoError, InputError)


def test_not_a_video(tmp_path):
    path = tmp_path / "notes.mp4"
    path.write_text("this is not a video\n" * 100)
    with pytest.raises(VideoError, match="not a video"):
        track_video(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.mp4"
    path.write_bytes(b"")
    with pytest.raises(VideoError):
        track_video(path)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(VideoError, match="no such file"):
        track_video(tmp_path / "absent.mp4")
    with pytest.raises(VideoError, match="folder"):
        track_video(tmp_path)


def test_truncated_file(tmp_path):
    path = tmp_path / "cut.mp4"
    path.write_bytes(SAMPLE.read_bytes()[:150_000])  # the index (moov) is at the end
    with pytest.raises(VideoError, match="truncated"):
        track_video(path)


def test_over_the_duration_limit():
    with pytest.raises(VideoError, match="limit of 2 s"):
        track_video(SAMPLE, max_seconds=2)


def test_over_the_resolution_limit():
    with pytest.raises(VideoError, match="720x720 is over the limit of 640"):
        track_video(SAMPLE, max_side=640)


@pytest.mark.parametrize("variant", [None, "full"])  # None: the default (full_int8 with VNNI)
@pytest.mark.parametrize("room", ["noisy", "brightening"])
def test_no_person_in_any_frame(tmp_path, room, variant):
    # Nobody in an empty room: a noisy grey one, and a plain grey one that brightens slowly
    # (where an earlier 8-bit build saw a person in 2 of 24 frames; pose2d/quantize_blazepose.py).
    rng = np.random.default_rng(0)
    if room == "noisy":
        frames = [
            np.full((240, 320, 3), 128, np.uint8)
            + rng.integers(0, 20, (240, 320, 3), dtype=np.uint8)
            for _ in range(12)
        ]
    else:
        frames = [np.full((120, 160, 3), 90 + i, np.uint8) for i in range(24)]
    options = {"variant": variant} if variant else {}
    with pytest.raises(VideoError, match="no person"):
        track_video(write_video(tmp_path / "empty_room.mp4", frames), **options)


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    path = tmp_path / "notes.avi"
    path.write_text("nope")
    assert main(["pose2d", str(path), "-o", str(tmp_path / "t.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stylize: error: not a video")


def test_bad_keypoint_files(tmp_path):
    folder = tmp_path / "op"
    folder.mkdir()
    with pytest.raises(VideoError, match="no OpenPose JSON"):
        read_openpose(folder)
    (folder / "000.json").write_text('{"people": [{"pose_keypoints_2d": [1, 2]}]}')
    with pytest.raises(VideoError, match="expected 75"):
        read_openpose(folder)
    (tmp_path / "bad.zip").write_text("not a zip")
    with pytest.raises(VideoError, match="not a zip"):
        read_openpose(tmp_path / "bad.zip")
    (tmp_path / "coco.json").write_text('{"annotations": "x"}')
    with pytest.raises(VideoError, match="COCO"):
        read_coco(tmp_path / "coco.json")
