"""POST /transfer and /motions for the animator's files (issue 15): Z-up and renamed rigs
with a name_map, glTF answers, durations kept, trimming, and the options' 422s."""

import json

import numpy as np
import pygltflib as G
import pytest
from fastapi.testclient import TestClient

from motion import bvh, gltf, rigs
from motion.kinematics import forward_kinematics
from motion.rigs.registry import RIGS
from service.app import create_app
from tests.motion import variants as V
from tests.service.test_api import XIA, assert_problem, make_settings


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(make_settings(tmp_path_factory.mktemp("data")))) as c:
        yield c


@pytest.fixture(scope="module")
def xia():
    return bvh.load(XIA)


def post(client, content: bytes, **fields):
    data = {"style": "proud", **{k: str(v) for k, v in fields.items()}}
    return client.post("/transfer", files={"bvh": ("in.bvh", content)}, data=data)


def test_z_up_comes_back_z_up_with_the_duration_kept(client, xia):
    plain = post(client, XIA.read_bytes())
    assert plain.status_code == 200, plain.text
    zup = post(client, bvh.dumps(V.turned(xia, V.TURNS["Z"])).encode())
    assert zup.status_code == 200, zup.text
    assert zup.headers["x-up-axis"] == "Z" and plain.headers["x-up-axis"] == "Y"
    assert zup.headers["x-frames"] == str(xia.num_frames) == plain.headers["x-frames"]
    got = V.positions(bvh.loads(zup.content))
    want = V.positions(V.turned(bvh.loads(plain.content), V.TURNS["Z"]))
    assert np.abs(got - want).max() < 1e-3  # both through 6-decimal files


def test_unclear_up_axis_is_a_422_naming_bvh(client, xia):
    tilted = V.turned(xia, V.Rotation.from_euler("x", 45, degrees=True))
    r = post(client, bvh.dumps(tilted).encode())
    assert_problem(r, 422, "bvh")
    assert "up axis" in r.json()["detail"] and r.json()["type"].endswith("unclear-up-axis")
    assert post(client, bvh.dumps(tilted).encode(), up="y").status_code == 200  # given: used


def test_name_map_form_field_and_a_stored_motion_keeps_its_map(client, xia):
    names = {n: f"joint{i:02d}" for i, n in enumerate(xia.skeleton.names)}
    content = bvh.dumps(V.renamed(xia, names)).encode()
    refused = post(client, content)
    assert_problem(refused, 422, "bvh")
    assert "name map" in refused.json()["detail"]
    cmu = next(spec for spec in RIGS if spec.name == "cmu").name_map
    name_map = json.dumps({c: names[j] for c, j in cmu.items()})
    mapped = post(client, content, name_map=name_map)
    assert mapped.status_code == 200, mapped.text
    out = bvh.loads(mapped.content)
    assert out.skeleton.names == tuple(names.values())
    plain = bvh.loads(post(client, XIA.read_bytes()).content)
    assert np.abs(V.positions(out) - V.positions(plain)).max() < 1e-3
    stored = client.post(
        "/motions", files={"bvh": ("renamed.bvh", content)}, data={"name_map": name_map}
    )
    assert stored.status_code == 201, stored.text
    doc = stored.json()
    assert doc["rig"] == "custom" and doc["name_map"]["Hips"] == names["Hips"]
    again = client.post("/transfer", data={"motion_id": doc["id"], "style": "proud"})
    assert again.status_code == 200, again.text
    assert again.content == mapped.content


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_gltf_answers(client, xia, fmt):
    r = post(client, XIA.read_bytes(), format=fmt)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(
        {"glb": "model/gltf-binary", "gltf": "model/gltf+json"}[fmt]
    )
    assert r.headers["content-disposition"].endswith(f'stylized.{fmt}"')
    doc = G.GLTF2.load_from_bytes(r.content) if fmt == "glb" else G.GLTF2.gltf_from_json(r.text)
    names, got = gltf.joint_positions(doc)
    assert names == list(xia.skeleton.names) and got.shape[0] == xia.num_frames
    out = bvh.loads(post(client, XIA.read_bytes()).content)
    want = forward_kinematics(out)[0] * 0.0254 / 0.45
    assert np.abs(got - want).max() < 1e-4 * np.ptp(want[0, :, 1]) + 1e-5  # BVH's 6 decimals


def test_trimming_in_place_and_warp_opt_in(client, xia):
    r = post(client, XIA.read_bytes(), start=0.25, end=1.0, in_place="true")
    assert r.status_code == 200, r.text
    assert r.headers["x-frame-range"] == "30-121" and r.headers["x-frames"] == "91"
    hips = V.positions(bvh.loads(r.content))[:, rigs.joint_map(xia.skeleton)["Hips"]]
    assert np.abs(hips[:, [0, 2]] - hips[:1, [0, 2]]).max() < 1e-4
    warped = post(client, XIA.read_bytes(), velocity_warp="true")
    assert warped.status_code == 200 and warped.headers["x-frames"] != str(xia.num_frames)


def test_keep_posture_keeps_the_takes_lean(client, xia):
    """keep_posture=1 keeps the Xia walk's own forward lean, which the style's typical
    posture takes away; the default is the same as giving 0.5."""
    from motion import metrics

    lean = lambda r: metrics.figures(bvh.loads(r.content)).lean_deg  # noqa: E731
    default = post(client, XIA.read_bytes(), style="proud")
    half = post(client, XIA.read_bytes(), style="proud", keep_posture=0.5)
    kept = post(client, XIA.read_bytes(), style="proud", keep_posture=1)
    typical = post(client, XIA.read_bytes(), style="proud", keep_posture=0)
    assert all(r.status_code == 200 for r in (default, half, kept, typical))
    assert default.content == half.content
    content = metrics.figures(xia).lean_deg
    assert abs(lean(kept) - content) < abs(lean(default) - content) < abs(lean(typical) - content)


@pytest.mark.parametrize(
    "fields, field",
    [
        ({"strength": 2.5}, "strength"),
        ({"keep_posture": -0.1}, "keep_posture"),
        ({"keep_posture": "much"}, "keep_posture"),
        ({"start": 2.0, "end": 1.0}, "end"),
        ({"start": 60}, "start"),
        ({"up": "w"}, "up"),
        ({"format": "fbx"}, "format"),
        ({"name_map": "{nope"}, "name_map"),
        ({"name_map": '{"Wrist": "LeftHand"}'}, "name_map"),
    ],
)
def test_bad_options_are_422_naming_the_field(client, fields, field):
    assert_problem(post(client, XIA.read_bytes(), **fields), 422, field)


def test_a_stored_job_keeps_every_option(tmp_path):
    """A job's spec (stored in SQLite, run again after a restart) carries issue 15's options
    and output format as well as issue 14's owner."""
    import json

    from model.options import build
    from service.engine import StyleSource
    from service.transfer_job import Prepared

    options = build(
        strength=0.5,
        keep_posture=0.8,
        in_place=True,
        start=0.5,
        end=2.0,
        up="z",
        name_map='{"Hips": "pelvis"}',
    )
    source = StyleSource(style="x", style_start=1.0, style_end=2.0, owner="tenant")
    spec, files = Prepared(b"BVH", None, source, options, "glb").job_spec()
    assert files["content.bvh"] == b"BVH"
    (tmp_path / "content.bvh").write_bytes(b"BVH")
    again = Prepared.from_job(json.loads(json.dumps(spec)), tmp_path)
    assert again.options == options and again.format == "glb"
    assert (again.style.style_start, again.style.style_end) == (1.0, 2.0)
    assert again.style.owner == "tenant" and again.content == b"BVH"
