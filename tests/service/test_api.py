"""The service through FastAPI's TestClient, on the real models and the real sample inputs.

Every endpoint, and every kind of bad input answered as a 4xx problem document. The
sample video is tracked only a few times (it is the slow part): once by POST /transfer,
once by POST /style-code, once by POST /pose2d.
"""

import io
import json
import re
import threading
import time
import zipfile

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from motion import bvh
from motion.paths import samples_dir
from service.app import create_app
from service.settings import Settings

SAMPLES = samples_dir()
XIA = SAMPLES / "bvh" / "xia_neutral_16_000.bvh"
XIA_ANGRY = SAMPLES / "bvh" / "xia_angry_13_000.bvh"
VIDEO = SAMPLES / "video" / "27_Tennage_Hooligan.mp4"
PROBLEM = "application/problem+json"


def make_settings(tmp_path, **overrides) -> Settings:
    # model_dir comes from STYLIZE_MODEL_DIR when set, else the bundled model.
    return Settings(data_dir=tmp_path, load_in_background=False, **overrides)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(make_settings(tmp_path_factory.mktemp("data")))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def xia_bytes():
    return XIA.read_bytes()


@pytest.fixture(scope="module")
def video_bytes():
    return VIDEO.read_bytes()


@pytest.fixture(scope="module")
def library_style(client):
    return client.get("/styles").json()["styles"][0]["name"]


def assert_problem(response, status, field=None):
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith(PROBLEM)
    doc = response.json()
    assert doc["status"] == status and doc["title"] and doc["type"]
    assert len(doc["detail"]) > 10 and "Traceback" not in doc["detail"]
    if field is not None:
        assert doc.get("field") == field, doc
    return doc


def assert_bvh_like(text, content_bytes):
    """The answer parses, in the content's own rig and frame time."""
    out = bvh.loads(text)
    content = bvh.loads(content_bytes)
    assert out.skeleton.names == content.skeleton.names
    assert out.skeleton.channels == content.skeleton.channels
    assert out.frame_time == pytest.approx(content.frame_time, abs=1e-6)
    assert out.num_frames > 0 and np.isfinite(out.rotations).all()
    return out


def stage_names(server_timing):
    return [part.split(";")[0].strip() for part in server_timing.split(",")]


# --------------------------------------------------------------------- system endpoints


def test_health_ready_version_styles_metrics(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    ready = client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["status"] == "ready"
    version = client.get("/version").json()
    assert version["ready"] and version["model"]["styles"] >= 1 and version["service"]
    styles = client.get("/styles").json()["styles"]
    assert styles and all(isinstance(s["name"], str) for s in styles)
    metrics = client.get("/metrics")
    assert metrics.status_code == 200
    assert 'stylize_http_requests_total{method="GET",route="/healthz",status="200"}' in (
        metrics.text
    )


def test_docs_page_and_unknown_paths(client):
    docs = client.get("/docs")
    assert docs.status_code == 200 and "swagger" in docs.text.lower()
    # Everything the docs page loads comes from the service itself (no CDN).
    assert "http://" not in docs.text and "https://" not in docs.text
    for asset in re.findall(r'(?:src|href)="(static/swagger-ui/[^"]+)"', docs.text):
        assert client.get("/" + asset).status_code == 200, asset
    assert "static/swagger-ui/swagger-ui-bundle.js" in docs.text
    assert client.get("/openapi.json").json()["openapi"].startswith("3.")
    assert_problem(client.get("/no-such-thing"), 404)
    assert_problem(client.delete("/healthz"), 405)


# --------------------------------------------------------------------- transfer


def test_transfer_with_library_style(client, xia_bytes, library_style):
    r = client.post(
        "/transfer", files={"bvh": ("walk.bvh", xia_bytes)}, data={"style": library_style}
    )
    assert r.status_code == 200, r.text
    assert r.headers["content-disposition"].startswith("attachment")
    assert r.headers["x-style"] == library_style and "x-style-code-id" not in r.headers
    assert r.headers["x-content-rig"]
    assert {"parse", "transfer", "write", "total"} <= set(stage_names(r.headers["server-timing"]))
    assert_bvh_like(r.text, xia_bytes)


def test_transfer_with_video_then_reuse_its_code_and_a_stored_motion(
    client, xia_bytes, video_bytes
):
    r = client.post(
        "/transfer",
        files={"bvh": ("walk.bvh", xia_bytes), "video": ("clip.mp4", video_bytes)},
        data={"strength": "0.8", "foot_fix": "false"},
    )
    assert r.status_code == 200, r.text
    assert "pose2d" in stage_names(r.headers["server-timing"])
    first = assert_bvh_like(r.text, xia_bytes)
    code_id = r.headers["x-style-code-id"]
    code = client.get("/style-code", params={"id": code_id}).json()
    assert code["source"] == "video" and len(code["code"]) == 144
    assert code["facts"]["frames"] == 90
    # The opening shot (frames 0-2, cut from the tracker's own decode) is left out.
    assert code["facts"]["frame_range"] == [3, 90] and r.headers["x-style-frame-range"] == "3-90"

    motion_id = client.post("/motions", files={"bvh": ("walk.bvh", xia_bytes)}).json()["id"]
    again = client.post(
        "/transfer",
        data={
            "motion_id": motion_id,
            "style_code_id": code_id,
            "strength": "0.8",
            "foot_fix": "false",
        },
    )
    assert again.status_code == 200, again.text
    assert "pose2d" not in stage_names(again.headers["server-timing"])
    second = assert_bvh_like(again.text, xia_bytes)
    # Same content, same code, same options: the same animation.
    assert second.num_frames == first.num_frames
    np.testing.assert_allclose(second.rotations, first.rotations, atol=1e-6)


def test_transfer_with_style_bvh_and_with_a_mix(client, xia_bytes, library_style):
    angry = XIA_ANGRY.read_bytes()
    r = client.post(
        "/transfer", files={"bvh": ("walk.bvh", xia_bytes), "style_bvh": ("angry.bvh", angry)}
    )
    assert r.status_code == 200, r.text
    assert r.headers["x-style-source"] == "bvh"
    assert_bvh_like(r.text, xia_bytes)
    bvh_code = r.headers["x-style-code-id"]

    mix = json.dumps({library_style: 0.5, bvh_code: 0.5})
    r = client.post("/transfer", files={"bvh": ("walk.bvh", xia_bytes)}, data={"mix": mix})
    assert r.status_code == 200, r.text
    assert r.headers["x-style-source"] == "mix"
    assert_bvh_like(r.text, xia_bytes)
    # A mix with the uploaded style as "input".
    r = client.post(
        "/transfer",
        files={"bvh": ("walk.bvh", xia_bytes), "style_bvh": ("angry.bvh", angry)},
        data={
            "mix": json.dumps({"input": 1, library_style: 1}),
            "strength": 0.5,
            "velocity_warp": "false",
        },
    )
    assert r.status_code == 200, r.text
    assert_bvh_like(r.text, xia_bytes)


def bvh_with(xia: bytes, frame_edit) -> bytes:
    head, _, frames = xia.decode().partition("Frame Time:")
    time_line, _, rows = frames.partition("\n")
    rows = rows.splitlines()
    rows = frame_edit(rows)
    return (head + "Frame Time:" + time_line + "\n" + "\n".join(rows) + "\n").encode()


TINY_RIG = b"""HIERARCHY
ROOT Base
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0 10
"""


@pytest.fixture(scope="module")
def black_video(tmp_path_factory):
    """A real, decodable mp4 with nobody in it."""
    path = tmp_path_factory.mktemp("video") / "black.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25, (128, 128))
    for _ in range(25):
        writer.write(np.zeros((128, 128, 3), np.uint8))
    writer.release()
    return path.read_bytes()


def bad_requests(xia: bytes, video: bytes, black: bytes, style: str):
    """(name, request kwargs, status, field) for every kind of bad input to /transfer."""
    bvh_file = {"bvh": ("walk.bvh", xia)}
    lib = {"style": style}
    nan_bvh = bvh_with(xia, lambda rows: [rows[0].replace(rows[0].split()[3], "nan", 1), *rows[1:]])
    short_row = bvh_with(xia, lambda rows: [" ".join(rows[0].split()[:-1]), *rows[1:]])
    few_rows = bvh_with(xia, lambda rows: rows[:-3])
    words = bvh_with(xia, lambda rows: [rows[0].replace(rows[0].split()[5], "abc", 1), *rows[1:]])
    three_frames = bvh_with(xia, lambda rows: rows[:3]).replace(b"Frames: 150", b"Frames: 3")
    return [
        ("json body", {"json": {"bvh": "x", "style": style}}, 415, None),
        (
            "plain text body",
            {"content": b"bvh=1", "headers": {"Content-Type": "text/plain"}},
            415,
            None,
        ),
        ("urlencoded, no content", {"data": {"style": style}}, 400, "bvh"),
        (
            "malformed multipart",
            {"content": b"garbage", "headers": {"Content-Type": "multipart/form-data; boundary=x"}},
            400,
            None,
        ),
        (
            "multipart without boundary",
            {"content": b"x", "headers": {"Content-Type": "multipart/form-data"}},
            400,
            None,
        ),
        (
            "strength not finite",
            {"files": bvh_file, "data": {**lib, "strength": "nan"}},
            422,
            "strength",
        ),
        ("no content", {"files": {"video": ("v.mp4", video)}}, 400, "bvh"),
        ("bvh and motion_id", {"files": bvh_file, "data": {**lib, "motion_id": "abc"}}, 400, "bvh"),
        ("no style", {"files": bvh_file}, 400, "video"),
        ("two styles", {"files": bvh_file, "data": {**lib, "style_code_id": "abc"}}, 400, "style"),
        ("unknown style", {"files": bvh_file, "data": {"style": "no-such-style"}}, 404, "style"),
        ("unknown motion", {"data": {**lib, "motion_id": "f" * 32}}, 404, "motion_id"),
        (
            "unknown code",
            {"files": bvh_file, "data": {"style_code_id": "0" * 32}},
            404,
            "style_code_id",
        ),
        (
            "strength too big",
            {"files": bvh_file, "data": {**lib, "strength": "3"}},
            422,
            "strength",
        ),
        (
            "strength not a number",
            {"files": bvh_file, "data": {**lib, "strength": "lots"}},
            422,
            "strength",
        ),
        (
            "foot_fix not a bool",
            {"files": bvh_file, "data": {**lib, "foot_fix": "maybe"}},
            422,
            "foot_fix",
        ),
        ("mix not json", {"files": bvh_file, "data": {"mix": "angry=1"}}, 422, "mix"),
        ("mix negative", {"files": bvh_file, "data": {"mix": json.dumps({style: -1})}}, 422, "mix"),
        ("mix all zero", {"files": bvh_file, "data": {"mix": json.dumps({style: 0})}}, 422, "mix"),
        ("mix unknown key", {"files": bvh_file, "data": {"mix": '{"nobody": 1}'}}, 404, "mix"),
        (
            "mix input without upload",
            {"files": bvh_file, "data": {"mix": '{"input": 1}'}},
            400,
            "mix",
        ),
        (
            "mix with style",
            {"files": bvh_file, "data": {**lib, "mix": json.dumps({style: 1})}},
            400,
            "style",
        ),
        ("unknown field", {"files": bvh_file, "data": {**lib, "strenght": "1"}}, 400, "strenght"),
        (
            "repeated field",
            {"files": [("bvh", ("a.bvh", xia)), ("bvh", ("b.bvh", xia))], "data": lib},
            400,
            "bvh",
        ),
        ("bvh given as text", {"data": {**lib, "bvh": "HIERARCHY"}}, 422, "bvh"),
        (
            "video in the bvh field",
            {"files": {"bvh": ("walk.bvh", video)}, "data": lib},
            415,
            "bvh",
        ),
        ("bvh in the video field", {"files": {**bvh_file, "video": ("v.mp4", xia)}}, 415, "video"),
        (
            "random bytes as video",
            {"files": {**bvh_file, "video": ("v.mp4", b"\x00" * 5000)}},
            415,
            "video",
        ),
        ("empty bvh", {"files": {"bvh": ("walk.bvh", b"")}, "data": lib}, 415, "bvh"),
        (
            "truncated video",
            {"files": {**bvh_file, "video": ("v.mp4", video[:20000])}},
            422,
            "video",
        ),
        ("nobody in the video", {"files": {**bvh_file, "video": ("v.mp4", black)}}, 422, "video"),
        ("NaN in the BVH", {"files": {"bvh": ("w.bvh", nan_bvh)}, "data": lib}, 422, "bvh"),
        ("a short frame row", {"files": {"bvh": ("w.bvh", short_row)}, "data": lib}, 422, "bvh"),
        (
            "fewer frames than declared",
            {"files": {"bvh": ("w.bvh", few_rows)}, "data": lib},
            422,
            "bvh",
        ),
        ("words in the numbers", {"files": {"bvh": ("w.bvh", words)}, "data": lib}, 422, "bvh"),
        ("truncated BVH", {"files": {"bvh": ("w.bvh", xia[:3000])}, "data": lib}, 422, "bvh"),
        (
            "a rig that cannot be mapped",
            {"files": {"bvh": ("w.bvh", TINY_RIG)}, "data": lib},
            422,
            "bvh",
        ),
        (
            "bad style_bvh",
            {"files": {**bvh_file, "style_bvh": ("s.bvh", xia[:3000])}},
            422,
            "style_bvh",
        ),
        (
            "unmappable style_bvh",
            {"files": {**bvh_file, "style_bvh": ("s.bvh", TINY_RIG)}},
            422,
            "style_bvh",
        ),
        (
            "content too short to stylize",
            {"files": {"bvh": ("w.bvh", three_frames)}, "data": lib},
            422,
            "bvh",
        ),
    ]


BAD_CASES = [case[0] for case in bad_requests(XIA.read_bytes(), b"", b"", "s")]


@pytest.mark.parametrize("name", BAD_CASES)
def test_transfer_bad_input_is_a_clear_4xx(
    client, xia_bytes, video_bytes, black_video, library_style, name
):
    cases = {c[0]: c[1:] for c in bad_requests(xia_bytes, video_bytes, black_video, library_style)}
    kwargs, status, field = cases[name]
    assert_problem(client.post("/transfer", **kwargs), status, field)


def test_no_upload_is_left_in_tmp(client):
    state = client.app.state.stylize
    assert list(state.settings.tmp_dir.iterdir()) == []


# --------------------------------------------------------------------- style codes


def test_style_codes_endpoints(client, video_bytes, library_style):
    r = client.post("/style-code", files={"video": ("clip.mp4", video_bytes)})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["source"] == "video" and len(doc["code"]) == 144 and doc["created"]
    assert [n["style"] for n in doc["nearest_styles"]]
    assert all(np.isfinite(n["distance"]) for n in doc["nearest_styles"])
    assert client.get(r.headers["location"]).json()["id"] == doc["id"]

    from_bvh = client.post("/style-code", files={"style_bvh": ("a.bvh", XIA_ANGRY.read_bytes())})
    assert from_bvh.status_code == 201 and from_bvh.json()["source"] == "bvh"

    lib = client.get("/style-code", params={"style": library_style}).json()
    assert lib["source"] == "library" and lib["style"] == library_style
    assert lib["nearest_styles"][0]["style"] == library_style

    listed = client.get("/style-codes").json()
    ids = [c["id"] for c in listed["style_codes"]]
    assert doc["id"] in ids and from_bvh.json()["id"] in ids and listed["total"] >= 2

    assert client.delete("/style-code", params={"id": from_bvh.json()["id"]}).status_code == 204
    assert_problem(client.get("/style-code", params={"id": from_bvh.json()["id"]}), 404, "id")
    assert_problem(client.delete("/style-code", params={"id": from_bvh.json()["id"]}), 404)


def test_style_code_errors(client, xia_bytes, video_bytes):
    assert_problem(client.get("/style-code"), 400)
    assert_problem(client.get("/style-code", params={"id": "a", "style": "b"}), 400)
    assert_problem(client.get("/style-code", params={"style": "no-such"}), 404, "style")
    assert_problem(client.get("/style-code", params={"id": "0" * 32}), 404, "id")
    assert_problem(client.delete("/style-code"), 422, "id")
    assert_problem(client.post("/style-code", json={}), 415)
    assert_problem(client.post("/style-code", files={"other": ("x", b"y")}), 400, "other")
    assert_problem(
        client.post(
            "/style-code",
            files={"style_bvh": ("a.bvh", xia_bytes), "video": ("v.mp4", video_bytes)},
        ),
        400,
    )
    assert_problem(client.post("/style-code", files={"video": ("v.mp4", xia_bytes)}), 415, "video")
    assert_problem(
        client.post("/style-code", files={"style_bvh": ("a.bvh", b"HIERARCHY {")}), 422, "style_bvh"
    )
    assert_problem(client.get("/style-codes", params={"limit": 0}), 422, "limit")


# --------------------------------------------------------------------- motions


def test_motions_endpoints(client, xia_bytes):
    r = client.post("/motions", files={"bvh": ("../../etc/walk.bvh", xia_bytes)})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["name"] == "walk.bvh"  # display only: never a path
    assert (doc["joints"], doc["frames"]) == (31, 150)
    assert doc["fps"] == pytest.approx(120, rel=1e-3) and doc["rig"]
    assert doc["duration"] == pytest.approx(1.25, rel=1e-3)
    # The same bytes again: a record of its own, with its own name; deleting one leaves the
    # other whole (the blob underneath is shared and reference-counted).
    again = client.post("/motions", files={"bvh": ("other.bvh", xia_bytes)}).json()
    assert again["id"] != doc["id"] and again["name"] == "other.bvh"
    assert client.get(f"/motions/{doc['id']}").content == xia_bytes
    listed = {m["id"]: m["name"] for m in client.get("/motions").json()["motions"]}
    assert listed[doc["id"]] == "walk.bvh" and listed[again["id"]] == "other.bvh"
    assert client.delete(f"/motions/{doc['id']}").status_code == 204
    assert_problem(client.get(f"/motions/{doc['id']}"), 404)
    assert_problem(client.delete(f"/motions/{doc['id']}"), 404)
    assert client.get(f"/motions/{again['id']}").content == xia_bytes
    assert client.delete(f"/motions/{again['id']}").status_code == 204


def test_motion_upload_errors(client, xia_bytes, video_bytes):
    assert_problem(client.post("/motions", files={"bvh": ("v.mp4", video_bytes)}), 415, "bvh")
    assert_problem(client.post("/motions", files={"bvh": ("t.bvh", TINY_RIG)}), 422, "bvh")
    assert_problem(client.post("/motions", files={"bvh": ("t.bvh", xia_bytes[:5000])}), 422, "bvh")
    assert_problem(client.post("/motions", json={"bvh": "x"}), 415)
    assert_problem(client.post("/motions", data={"x": "1"}), 400, "x")
    assert_problem(client.post("/motions", files={"video": ("v", b"1")}), 400, "video")
    assert_problem(client.get("/motions", params={"offset": -1}), 422, "offset")


# --------------------------------------------------------------------- pose2d, jobs


def test_pose2d_answers_the_tracks_json(client, video_bytes, xia_bytes):
    r = client.post("/pose2d", files={"video": ("clip.mp4", video_bytes)})
    assert r.status_code == 200, r.text
    tracks = r.json()
    assert (tracks["width"], tracks["height"]) == (720, 720) and len(tracks["frames"]) == 90
    assert "left_ankle" in tracks["joints"] and any(tracks["person_found"])
    # The same tracks, checked by the user, come back as the style input.
    code = client.post("/style-code", files={"keypoints": ("tracks.json", r.content)})
    assert code.status_code == 201 and code.json()["source"] == "keypoints"
    assert_problem(client.post("/pose2d", files={"video": ("a.bvh", xia_bytes)}), 415, "video")


@pytest.fixture(scope="module")
def openpose_zip():
    """The OpenPose keypoints the paper's authors computed for the sample clip, zipped."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted((SAMPLES / "openpose" / "27").glob("*.json")):
            archive.writestr(f"27/{path.name}", path.read_bytes())
    return buffer.getvalue()


def test_too_little_usable_motion_is_a_422(client):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for path in sorted((SAMPLES / "openpose" / "27").glob("*.json"))[:10]:
            archive.writestr(f"27/{path.name}", path.read_bytes())
    r = client.post(
        "/style-code",
        files={"keypoints": ("short.zip", buffer.getvalue())},
        data={"keypoints_fps": "23.976"},
    )
    body = assert_problem(r, 422, "keypoints")
    assert "too little usable motion" in body["detail"]


def test_keypoints_instead_of_a_video(client, xia_bytes, openpose_zip):
    r = client.post(
        "/transfer",
        files={"bvh": ("walk.bvh", xia_bytes), "keypoints": ("27.zip", openpose_zip)},
        data={"keypoints_fps": "23.976"},
    )
    assert r.status_code == 200, r.text
    assert r.headers["x-style-source"] == "keypoints"
    assert "pose2d" not in stage_names(r.headers["server-timing"])
    assert_bvh_like(r.text, xia_bytes)
    code = client.post("/style-code", files={"keypoints": ("27.zip", openpose_zip)})
    assert code.status_code == 201 and code.json()["source"] == "keypoints"
    facts = code.json()["facts"]
    assert facts["frames"] == 90
    first, stop = facts["frame_range"]  # the frames the code was read from
    assert 0 <= first < stop <= 90 and stop - first >= 60
    assert 0.3 < facts["confidence"] <= 1.0
    assert r.headers["x-style-frame-range"] == f"{first}-{stop}"


def test_keypoints_errors(client, xia_bytes, openpose_zip, monkeypatch):
    bvh_file = {"bvh": ("walk.bvh", xia_bytes)}
    assert_problem(
        client.post("/transfer", files={**bvh_file, "keypoints": ("k", xia_bytes)}),
        415,
        "keypoints",
    )
    assert_problem(
        client.post("/transfer", files={**bvh_file, "keypoints": ("k", b'{"a": 1}')}),
        422,
        "keypoints",
    )
    not_openpose = io.BytesIO()
    with zipfile.ZipFile(not_openpose, "w") as archive:
        archive.writestr("notes.txt", "hello")
    assert_problem(
        client.post("/style-code", files={"keypoints": ("k.zip", not_openpose.getvalue())}),
        422,
        "keypoints",
    )
    assert_problem(
        client.post("/style-code", files={"keypoints": ("k.zip", b"PK\x03\x04junk")}),
        422,
        "keypoints",
    )
    assert_problem(
        client.post(
            "/transfer",
            files={**bvh_file, "keypoints": ("k.zip", openpose_zip)},
            data={"keypoints_fps": "0"},
        ),
        422,
        "keypoints_fps",
    )
    monkeypatch.setattr("service.uploads.MAX_UNZIPPED_BYTES", 1000)  # a zip bomb, in small
    assert_problem(
        client.post("/style-code", files={"keypoints": ("k.zip", openpose_zip)}), 413, "keypoints"
    )
    assert list(client.app.state.stylize.settings.tmp_dir.iterdir()) == []


def wait_for_job(client, job_id, timeout=60.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        job = client.get(f"/jobs/{job_id}").json()
        assert 0.0 <= job["progress"] <= 1.0
        if job["state"] in ("done", "failed"):
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


def test_jobs_run_and_report(client, xia_bytes, library_style):
    r = client.post(
        "/jobs/transfer", files={"bvh": ("walk.bvh", xia_bytes)}, data={"style": library_style}
    )
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["state"] in ("queued", "running", "done") and r.headers["location"].endswith(
        job["id"]
    )
    done = wait_for_job(client, job["id"])
    assert done["state"] == "done" and done["progress"] == 1.0 and done["error"] is None
    result = client.get(done["result"])
    assert result.status_code == 200 and "server-timing" in result.headers
    assert_bvh_like(result.text, xia_bytes)


def test_job_progress_moves_through_pose_estimation(client, xia_bytes, video_bytes):
    r = client.post(
        "/jobs/transfer", files={"bvh": ("walk.bvh", xia_bytes), "video": ("clip.mp4", video_bytes)}
    )
    assert r.status_code == 202, r.text
    seen = []
    deadline = time.time() + 120
    while time.time() < deadline:
        job = client.get(f"/jobs/{r.json()['id']}").json()
        seen.append((job["stage"], job["progress"]))
        if job["state"] in ("done", "failed"):
            break
        time.sleep(0.05)
    assert job["state"] == "done", job
    progress = [p for _, p in seen]
    assert progress == sorted(progress) and progress[-1] == 1.0
    assert any(stage == "pose2d" and 0.05 < p < 0.6 for stage, p in seen), seen


def test_job_results_expire(tmp_path):
    from service.jobs import JobManager, WorkerPool
    from service.storage import open_store

    store, pool = open_store(tmp_path), WorkerPool(1, 1)
    try:
        jobs = JobManager(pool, store, ttl_seconds=0.2, data_dir=tmp_path, tombstone_seconds=0.2)
        jobs.runner = lambda spec, folder, progress, checkpoint: (b"HIERARCHY", {})
        job = jobs.submit({}, {})
        deadline = time.time() + 10
        while jobs.get(job.id).state != "done" and time.time() < deadline:
            time.sleep(0.01)
        assert store.get("result", job.id) is not None
        expires = jobs.get(job.id).expires
        while time.time() <= expires:
            time.sleep(0.01)
        # Within the tombstone time the result goes but the job is remembered as expired;
        # past it, the job is forgotten. (Explicit clocks: a loaded machine can't skew it.)
        jobs.purge(now=expires + 0.1)
        assert jobs.get(job.id).state == "expired" and store.get("result", job.id) is None
        jobs.purge(now=expires + 0.3)
        assert jobs.get(job.id) is None
    finally:
        pool.shutdown()
        jobs.close()
        store.close()


def test_failed_job_reports_a_problem(client, xia_bytes, library_style):
    broken = bvh_with(xia_bytes, lambda rows: rows[:-3])  # passes the sniff, fails the parse
    r = client.post(
        "/jobs/transfer", files={"bvh": ("walk.bvh", broken)}, data={"style": library_style}
    )
    assert r.status_code == 202
    job = wait_for_job(client, r.json()["id"])
    assert job["state"] == "failed" and job["error"]["status"] == 422
    assert job["error"]["field"] == "bvh" and job["result"] is None
    assert_problem(client.get(f"/jobs/{job['id']}/result"), 409)
    assert_problem(client.get("/jobs/jnosuchjob"), 404)
    assert_problem(client.get("/jobs/jnosuchjob/result"), 404)
    # Up-front checks still answer at once, not as a failed job.
    assert_problem(client.post("/jobs/transfer", files={"bvh": ("w.bvh", xia_bytes)}), 400)


# --------------------------------------------------------------------- limits and settings


@pytest.fixture(scope="module")
def strict(tmp_path_factory):
    """One app with every limit low, an API key, CORS, and a single worker with no queue."""
    settings = make_settings(
        tmp_path_factory.mktemp("strict"),
        max_upload_bytes=600_000,
        max_video_seconds=2.0,
        max_bvh_frames=100,
        api_key="s3cret",
        cors_origins=["https://app.example"],
        workers=1,
        queue_length=0,
    )
    with TestClient(create_app(settings), headers={"X-API-Key": "s3cret"}) as c:
        yield c


def test_api_key(strict, xia_bytes):
    anonymous = TestClient(strict.app)  # same app, no key header
    assert anonymous.get("/healthz").status_code == 200
    assert anonymous.get("/readyz").status_code == 200
    assert_problem(anonymous.get("/motions"), 401)
    assert_problem(anonymous.get("/styles"), 401)
    assert_problem(anonymous.get("/motions", headers={"X-API-Key": "wrong"}), 401)
    assert strict.get("/motions").status_code == 200


def test_cors(strict):
    preflight = strict.options(
        "/transfer",
        headers={
            "Origin": "https://app.example",
            "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "X-API-Key",
        },
    )
    assert preflight.headers["access-control-allow-origin"] == "https://app.example"
    r = strict.get("/healthz", headers={"Origin": "https://app.example"})
    assert "x-style-code-id" in r.headers["access-control-expose-headers"].lower()
    other = strict.get("/healthz", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in other.headers


def test_limits(strict, xia_bytes, video_bytes):
    # Upload size: declared too big, and streamed (chunked, no length) past the limit.
    big = b"HIERARCHY" + b" " * 700_000
    assert_problem(strict.post("/motions", files={"bvh": ("big.bvh", big)}), 413)

    def chunks():
        yield b'--x\r\nContent-Disposition: form-data; name="bvh"; filename="a.bvh"\r\n\r\n'
        for _ in range(100):
            yield b"HIERARCHY " * 1000  # 1 MB in all, over the limit after 60 chunks

    r = strict.post(
        "/motions", content=chunks(), headers={"Content-Type": "multipart/form-data; boundary=x"}
    )
    assert_problem(r, 413)
    # Video length and BVH frame count.
    too_long = assert_problem(
        strict.post("/style-code", files={"video": ("v.mp4", video_bytes)}), 422, "video"
    )
    assert "limit" in too_long["detail"]
    assert_problem(strict.post("/motions", files={"bvh": ("w.bvh", xia_bytes)}), 422, "bvh")


def test_full_queue_answers_503_and_health_stays_fast(strict, library_style):
    state = strict.app.state.stylize
    release = threading.Event()
    blocker = state.pool.submit(release.wait)  # the only worker is now busy
    try:
        small = TINY_RIG
        r = strict.post("/style-code", files={"style_bvh": ("s.bvh", small)})
        doc = assert_problem(r, 503)
        assert int(r.headers["retry-after"]) >= 1 and "busy" in doc["detail"]
        job = strict.post(
            "/jobs/transfer",
            files={"bvh": ("w.bvh", XIA.read_bytes())},
            data={"style": library_style},
        )
        assert_problem(job, 503)
        assert "retry-after" in job.headers
        start = time.perf_counter()
        assert strict.get("/healthz").status_code == 200
        assert time.perf_counter() - start < 0.5
    finally:
        release.set()
        blocker.result(timeout=10)


def test_stored_data_survives_a_restart(tmp_path, xia_bytes):
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as c:
        motion = c.post("/motions", files={"bvh": ("w.bvh", xia_bytes)}).json()
        code = c.post("/style-code", files={"style_bvh": ("a.bvh", XIA_ANGRY.read_bytes())})
        code = code.json()
        style = c.get("/styles").json()["styles"][0]["name"]
        job = c.post("/jobs/transfer", data={"motion_id": motion["id"], "style": style}).json()
        assert wait_for_job(c, job["id"])["state"] == "done"
    with TestClient(create_app(settings)) as c:
        assert c.get(f"/motions/{motion['id']}").content == xia_bytes
        assert c.get("/style-code", params={"id": code["id"]}).json()["code"] == code["code"]
        assert c.get(f"/jobs/{job['id']}").json()["state"] == "done"
        assert c.get(f"/jobs/{job['id']}/result").status_code == 200


def test_client_file_names_are_for_display_only():
    from service.uploads import display_name

    assert display_name("../../etc/passwd") == "passwd"
    assert display_name("C:\\Users\\me\\walk.bvh") == "walk.bvh"
    assert display_name("a\x00b\x07c.bvh") == "abc.bvh"
    assert display_name("..") == ".." and display_name("") is None and display_name("/") is None


def test_the_web_page_is_served_at_the_root(client):
    from service.app import STATIC_DIR

    r = client.get("/")
    if (STATIC_DIR / "index.html").is_file():
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        assert r.text == (STATIC_DIR / "index.html").read_text()
        # everything the page asks for exists, its icon included (a browser asks for one)
        linked = re.findall(r'(?:src|href)="(static/[^"]+)"', r.text)
        assert "static/favicon.svg" in linked
        for asset in linked:
            assert client.get("/" + asset).status_code == 200, asset
    else:
        assert r.json()["docs"] == "/docs"


def test_models_that_fail_to_load_leave_health_up_and_say_why(tmp_path, xia_bytes):
    settings = make_settings(tmp_path / "data", model_dir=tmp_path / "no-model-here")
    with TestClient(create_app(settings)) as c:
        assert c.get("/healthz").status_code == 200
        doc = assert_problem(c.get("/readyz"), 503)
        assert "no-model-here" in doc["detail"]
        assert_problem(
            c.post("/transfer", files={"bvh": ("w.bvh", xia_bytes)}, data={"style": "x"}), 503
        )
        assert c.get("/version").json()["ready"] is False
        # Storing motions needs no model.
        assert c.post("/motions", files={"bvh": ("w.bvh", xia_bytes)}).status_code == 201


def test_only_the_page_is_served_from_static(client):
    assert client.get("/static/main.js").status_code == 200
    assert_problem(client.get("/static/API_NEEDS.md"), 404)
