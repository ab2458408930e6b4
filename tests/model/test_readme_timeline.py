"""The README's style timeline example runs as written on a short walk (2.733 s, the walk
the README's example was refused on), and a timeline that does not fit its clip is refused
naming the clip's length and the latest start it allows, not a negative length."""

import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from model import pipeline
from model.runtime.errors import ModelInputError
from model.runtime.timeline import Segment, Timeline
from motion import bvh
from motion.paths import REPO_ROOT
from service.app import create_app
from service.cli import main
from tests.service.test_api import make_settings

README = (REPO_ROOT / "README.md").read_text()
SERVICE_README = (REPO_ROOT / "service" / "README.md").read_text()
SHORT = 82  # frames of the 30 fps walk: 2.733 s


@pytest.fixture(scope="module")
def short_walk(held_out_walk):
    walk = pipeline.trim(held_out_walk, 0, SHORT)
    assert walk.duration == pytest.approx(2.733, abs=1e-3)
    return walk


def _readme_timeline() -> str:
    """The ```json block of the README's "Style timelines" item."""
    item = README[README.index("**Style timelines**") :]
    return re.search(r"```json\n(.*?)```", item, re.S).group(1).strip()


def _readme_command() -> list[str]:
    line = next(x for x in README.splitlines() if "--timeline timeline.json" in x)
    return shlex.split(line.split("#")[0])


def test_the_readme_timeline_command_runs_as_written(short_walk, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("timeline.json").write_text(_readme_timeline())
    Path("walk.bvh").write_text(bvh.dumps(short_walk))
    argv = _readme_command()
    assert argv[0] == "stylize"
    assert main(argv[1:]) == 0
    assert bvh.load(Path("changing.bvh")).num_frames == SHORT


def test_the_service_readme_timeline_runs_as_written(short_walk, tmp_path):
    field = re.search(r"-F '(timeline=\[.*?\])'", SERVICE_README).group(1)
    name, value = field.split("=", 1)
    with TestClient(create_app(make_settings(tmp_path))) as client:
        r = client.post(
            "/transfer",
            files={"bvh": ("walk.bvh", bvh.dumps(short_walk).encode())},
            data={name: value},
        )
    assert r.status_code == 200, r.text


def test_a_segment_past_the_clip_names_its_length_and_the_latest_start():
    code = np.zeros(144, np.float32)
    old_example = Timeline((Segment(0.0, code), Segment(4.0, code, 1.0)))
    with pytest.raises(ModelInputError) as refused:
        old_example.check(SHORT / 30, 32 / 30)
    message = str(refused.value)
    assert "segment 1 starts at 4 s, past the clip's end: the clip is 2.733 s long" in message
    assert "the last may start at 1.667 s at most" in message
    assert "-1.267" not in message
    assert refused.value.field == "timeline"
