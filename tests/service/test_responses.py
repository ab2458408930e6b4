"""The response models (service/schemas.py) describe what the service really answers.

The routers answer their own dicts, so nothing at run time holds them to the models: here
every JSON endpoint's real answer must be exactly its model's dump, same members, same
values, same key order, no member left undocumented.
"""

import time

import pytest
from fastapi.testclient import TestClient
from pydantic import BaseModel

from motion.paths import samples_dir
from service import schemas
from service.app import create_app
from service.settings import Settings

SAMPLES = samples_dir()
XIA = (SAMPLES / "bvh" / "xia_neutral_16_000.bvh").read_bytes()
ANGRY = (SAMPLES / "bvh" / "xia_angry_13_000.bvh").read_bytes()
VIDEO = (SAMPLES / "video" / "27_Tennage_Hooligan.mp4").read_bytes()
BROKEN_BVH = b"HIERARCHY\nROOT x\n{"


def key_order(value):
    """The nested key order of a JSON value (== on dicts ignores it)."""
    if isinstance(value, dict):
        return [(k, key_order(v)) for k, v in value.items()]
    if isinstance(value, list):
        return [key_order(v) for v in value]
    return None


def assert_described(model: type[BaseModel], response, status: int = 200):
    assert response.status_code == status, response.text
    sent = response.json()
    dumped = model.model_validate(sent).model_dump(mode="json", exclude_unset=True)
    assert dumped == sent
    assert key_order(dumped) == key_order(sent)
    return sent


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), load_in_background=False)
    with TestClient(create_app(settings)) as c:
        yield c


def wait_for(client, job_id):
    deadline = time.monotonic() + 120
    while (job := client.get(f"/jobs/{job_id}").json())["state"] not in ("done", "failed"):
        assert time.monotonic() < deadline, job
        time.sleep(0.1)
    return client.get(f"/jobs/{job_id}")


def test_system_answers(client):
    assert_described(schemas.Health, client.get("/healthz"))
    assert_described(schemas.Readiness, client.get("/readyz"))
    assert_described(schemas.Version, client.get("/version"))
    assert_described(schemas.StyleList, client.get("/styles"))


def test_motion_answers(client):
    motion = assert_described(
        schemas.Motion, client.post("/motions", files={"bvh": ("walk.bvh", XIA)}), 201
    )
    listed = assert_described(schemas.MotionList, client.get("/motions"))
    assert motion in listed["motions"]


def test_style_code_answers(client):
    style = client.get("/styles").json()["styles"][0]["name"]
    library = assert_described(
        schemas.StyleCode, client.get("/style-code", params={"style": style})
    )
    assert library["style"] == style
    from_bvh = assert_described(
        schemas.StyleCode,
        client.post("/style-code", files={"style_bvh": ("proud.bvh", ANGRY)}),
        201,
    )
    assert "style" not in from_bvh  # only a library code names its style
    assert_described(schemas.StyleCode, client.get("/style-code", params={"id": from_bvh["id"]}))
    tracks = assert_described(
        schemas.Tracks, client.post("/pose2d", files={"video": ("clip.mp4", VIDEO)})
    )
    assert len(tracks["frames"]) == len(tracks["times"]) > 0
    mixed = client.post(
        "/jobs/transfer",
        files={"bvh": ("walk.bvh", XIA)},
        data={"mix": f'{{"{style}": 0.5, "{from_bvh["id"]}": 0.5}}'},
    )
    assert_described(schemas.Job, wait_for(client, mixed.json()["id"]))
    assert_described(schemas.StyleCodeList, client.get("/style-codes"))


def test_job_answers(client):
    style = client.get("/styles").json()["styles"][0]["name"]
    accepted = assert_described(
        schemas.Job,
        client.post("/jobs/transfer", files={"bvh": ("walk.bvh", XIA)}, data={"style": style}),
        202,
    )
    done = assert_described(schemas.Job, wait_for(client, accepted["id"]))
    assert done["state"] == "done" and done["result"]
    failed = client.post(
        "/jobs/transfer", files={"bvh": ("broken.bvh", BROKEN_BVH)}, data={"style": style}
    )
    job = assert_described(schemas.Job, wait_for(client, failed.json()["id"]))
    assert job["state"] == "failed" and job["error"]["field"] == "bvh"


def test_problem_answers(client):
    for response in (
        client.get("/motions/nope"),
        client.get("/style-code"),
        client.post("/motions", files={"bvh": ("a.bvh", BROKEN_BVH)}),
        client.get("/motions", params={"limit": 0}),
        client.get("/nothing"),
    ):
        assert response.status_code >= 400
        assert_described(schemas.Problem, response, response.status_code)
