"""glTF output (motion/gltf.py) loaded back four ways: pygltflib with our own node-hierarchy
FK, three.js's GLTFLoader and the Khronos glTF validator under node (tests/js), and
Blender's glTF importer (Debian's blender, tests/js/blender_check.py)."""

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
        pytest.fail("needs node and `npm ci` in tests/js (scripts/test.sh runs it)")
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


def test_blender_imports_the_glb_as_an_armature_that_moves_like_the_bvh(stylizer, clip, tmp_path):
    blender = shutil.which("blender")
    if blender is None:
        pytest.fail("needs Debian's blender and python3-numpy (scripts/test.sh installs them)")
    out, _ = pipeline.transfer(stylizer, clip, pipeline.library_style(stylizer, "proud"))
    path, report_path = tmp_path / "out.glb", tmp_path / "blender.json"
    path.write_bytes(pipeline.output_bytes(out, "glb"))
    steps = [0, 5, 10]  # Blender frames at 24 fps after the first: our frames 0, 25, 50
    done = subprocess.run(
        [blender, "--background", "--factory-startup", "--python", str(JS / "blender_check.py"),
         "--", str(path), str(report_path), *map(str, steps)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0 and report_path.exists(), done.stdout[-2000:] + done.stderr[-2000:]
    report = json.loads(report_path.read_text())
    assert report["armatures"] == 1 and report["skinned_meshes"] == 1
    assert report["bones"] == list(out.skeleton.names)
    fps = report["fps"]
    frames = [round(s / fps / out.frame_time) for s in steps]
    want = forward_kinematics(out)[0][frames] * units.metres_per_unit(out)
    # Blender is Z-up: its importer turns glTF's (x, y, z) into (x, -z, y).
    want = np.stack([want[..., 0], -want[..., 2], want[..., 1]], axis=-1)
    got = np.array([[pose[n] for n in out.skeleton.names] for pose in report["poses"]])
    # Blender keeps its keys and bone matrices in float32 and re-derives the rest pose from
    # its bone orientations: measured 1.2e-4 body heights, so 1e-3 here (pygltflib: 1e-4).
    assert np.abs(got - want).max() < 1e-3 * height(want[..., [0, 2, 1]])
