"""`end` past the content's end: the content is used up to its end, and the user is told
so, naming the content's length: a warning on stderr (CLI) and the X-Trim-Warning header
(POST /transfer, job results). Within the clip, nothing is said."""

import pytest
from fastapi.testclient import TestClient

from motion import bvh
from service.app import create_app
from service.cli import main
from tests.service.test_api import XIA, make_settings


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(make_settings(tmp_path_factory.mktemp("data")))) as c:
        yield c


def _length() -> str:
    return f"{bvh.load(XIA).duration:.3f} s"


def test_cli_warns_when_end_is_past_the_content(tmp_path, capsys):
    out = tmp_path / "out.bvh"
    argv = ["transfer", "--content", str(XIA), "--style-name", "proud", "-o", str(out)]
    assert main([*argv, "--end", "10"]) == 0
    err = capsys.readouterr().err
    assert "warning: --end 10 s is past the content's end" in err
    assert _length() in err
    assert bvh.load(out).num_frames == bvh.load(XIA).num_frames


def test_cli_says_nothing_when_end_is_within(tmp_path, capsys):
    out = tmp_path / "out.bvh"
    argv = ["transfer", "--content", str(XIA), "--style-name", "proud", "-o", str(out)]
    assert main([*argv, "--end", "1.0"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_api_names_the_content_length_in_a_header(client):
    def post(**fields):
        data = {"style": "proud", **{k: str(v) for k, v in fields.items()}}
        return client.post("/transfer", files={"bvh": ("in.bvh", XIA.read_bytes())}, data=data)

    past = post(end=10)
    assert past.status_code == 200, past.text
    warning = past.headers["x-trim-warning"]
    assert warning.startswith("end 10 s is past the content's end") and _length() in warning
    assert past.headers["x-frame-range"] == f"0-{bvh.load(XIA).num_frames}"
    within = post(end=1.0)
    assert within.status_code == 200 and "x-trim-warning" not in within.headers
