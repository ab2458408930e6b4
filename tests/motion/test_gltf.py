"""glTF output (motion/gltf.py) loaded back three ways: pygltflib with our own node-hierarchy
FK, and three.js's GLTFLoader plus the Khronos glTF validator under node (tests/js)."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib as G
import pytest

from model import pipeline
from motion import bvh, gltf, units
from motion.kinematics import forward_kinematics
from motion.paths import samples_dir
from tests.motion import variants as V

JS = Path(__file__).resolve().parents[1] / "js"


@pytest.fixture(scope="module")
def clip():
    return bvh.load(samples_dir() / "bvh" / "xia_angry_13_000.bvh")


def height(positions):
    return np.ptp(positions[0, :, 1])


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_gltf_nodes_reproduce_the_bvh_joint_positions(clip, fmt):
    data = pipeline.output_bytes(clip, fmt)
    doc = G.GLTF2.load_from_bytes(data) if fmt == "glb" else G.GLTF2.gltf_from_json(data.decode())
    names, got = gltf.joint_positions(doc)
    assert names == list(clip.skeleton.names)
    assert len(doc.skins[0].joints) == clip.skeleton.num_joints
    assert doc.meshes[0].primitives[0].attributes.JOINTS_0 is not None
    channels = doc.animations[0].channels
    assert sum(c.target.path == "rotation" for c in channels) == clip.skeleton.num_joints
    times = doc.accessors[doc.animations[0].samplers[0].input]
    assert times.count == clip.num_frames
    assert times.max[0] == pytest.approx((clip.num_frames - 1) * clip.frame_time, rel=1e-6)
    scale = units.metres_per_unit(clip)
    assert scale == pytest.approx(0.0564444, rel=1e-4)  # CMU units
    want = forward_kinematics(clip)[0] * scale
    assert 1.2 < height(want) < 2.0  # metres: a person
    assert np.abs(got - want).max() < 1e-4 * height(want)


def test_a_z_up_content_becomes_y_up_in_gltf(clip):
    zup = V.turned(clip, V.TURNS["Z"])
    _, got = gltf.joint_positions(G.GLTF2.load_from_bytes(pipeline.output_bytes(zup, "glb")))
    want = forward_kinematics(clip)[0] * units.metres_per_unit(clip)
    assert np.abs(got - want).max() < 1e-4 * height(want)


def test_three_js_loads_the_glb_and_the_validator_finds_no_error(stylizer, clip, tmp_path):
    if shutil.which("node") is None or not (JS / "node_modules" / "three").is_dir():
        pytest.skip("needs node and `npm ci` in tests/js (scripts/test.sh runs it)")
    out, _ = pipeline.transfer(stylizer, clip, pipeline.library_style(stylizer, "proud"))
    path = tmp_path / "out.glb"
    path.write_bytes(pipeline.output_bytes(out, "glb"))
    frames = [0, out.num_frames // 2, out.num_frames - 1]
    times = [str(f * out.frame_time) for f in frames]
    done = subprocess.run(
        ["node", str(JS / "gltf_check.mjs"), str(path), *times],
        capture_output=True, text=True, timeout=120, cwd=JS,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert (report["errors"], report["warnings"]) == (0, 0), report["messages"]
    assert report["bones"] == list(out.skeleton.names)
    assert report["skinned_meshes"] == 1 and report["skin_joints"] == out.skeleton.num_joints
    assert report["tracks"] == out.skeleton.num_joints + 1  # every rotation + the root's path
    assert report["duration"] == pytest.approx((out.num_frames - 1) * out.frame_time, rel=1e-5)
    want = forward_kinematics(out)[0][frames] * units.metres_per_unit(out)
    got = np.array(report["poses"])
    assert np.abs(got - want).max() < 1e-4 * height(want)
