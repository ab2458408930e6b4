"""`stylize transfer` and `stylize style-code` on the sample files, with the bundled model."""

import json

import pytest

from motion import bvh
from motion.paths import samples_dir
from service.cli import main

BVH = samples_dir() / "bvh"
CONTENT = BVH / "xia_neutral_16_000.bvh"


def test_transfer_with_a_library_style_writes_a_bvh_in_the_contents_rig(tmp_path, capsys):
    out, info = tmp_path / "out.bvh", tmp_path / "info.json"
    assert (
        main(
            [
                "transfer",
                "--content",
                str(CONTENT),
                "--style-name",
                "proud",
                "-o",
                str(out),
                "--info",
                str(info),
            ]
        )
        == 0
    )
    result, content = bvh.load(out), bvh.load(CONTENT)
    assert result.skeleton.names == content.skeleton.names
    assert result.frame_time == pytest.approx(content.frame_time)
    details = json.loads(info.read_text())
    assert details["velocity_warp"] == "off" and details["foot_fix"] != "off"
    assert result.num_frames == content.num_frames  # the duration is kept by default
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "source",
    [
        ["--style", str(BVH / "xia_old_13_000.bvh")],
        ["--tracks", str(samples_dir() / "openpose" / "27"), "--fps", "23.976"],
        ["--style-name", "sad+elderly"],
    ],
)
def test_transfer_from_each_kind_of_style_input(tmp_path, source):
    out = tmp_path / "out.bvh"
    assert (
        main(
            [
                "transfer",
                "--content",
                str(CONTENT),
                *source,
                "--strength",
                "0.7",
                "--no-foot-fix",
                "--no-velocity-warp",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    result = bvh.load(out)
    assert result.num_frames == bvh.load(CONTENT).num_frames  # no warp: same length


def test_openpose_tracks_need_their_frame_rate(tmp_path, capsys):
    out = tmp_path / "code.json"
    folder = str(samples_dir() / "openpose" / "27")
    assert main(["style-code", "--tracks", folder, "-o", str(out)]) == 2
    assert "frame rate" in capsys.readouterr().err
    assert not out.exists()
    args = ["style-code", "--tracks", folder, "--fps", "23.976", "-o", str(out)]
    assert main([*args, "--style-start", "0.5"]) == 0
    doc = json.loads(out.read_text())
    first, stop = doc["source"]["frame_range"]
    assert first >= 12 and stop <= 90  # 0.5 s at 23.976 fps: frame 12 on
    assert 0 < doc["source"]["confidence"] <= 1


def test_style_code_json(tmp_path):
    out = tmp_path / "code.json"
    assert main(["style-code", "--bvh", str(BVH / "xia_angry_13_000.bvh"), "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["code"]) == 144 and doc["encoder"] == "E_S^3D" and doc["velocity"] > 0
    assert len(doc["nearest_styles"]) == 3
    distances = [n["distance"] for n in doc["nearest_styles"]]
    assert distances == sorted(distances)


def test_user_errors_are_one_line_and_exit_2(tmp_path, capsys):
    assert (
        main(
            [
                "transfer",
                "--content",
                str(CONTENT),
                "--style-name",
                "nope",
                "-o",
                str(tmp_path / "x.bvh"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("stylize: error: unknown style 'nope'") and err.count("\n") == 1
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    assert (
        main(
            [
                "transfer",
                "--content",
                str(bad),
                "--style-name",
                "sad",
                "-o",
                str(tmp_path / "y.bvh"),
            ]
        )
        == 2
    )
    assert not (tmp_path / "x.bvh").exists() and not (tmp_path / "y.bvh").exists()
    # an output suffix with no writer is refused, not given BVH text under its name
    capsys.readouterr()
    fbx = tmp_path / "walk.fbx"
    argv = ["transfer", "--content", str(CONTENT), "--style-name", "sad", "-o", str(fbx)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no output format for .fbx files; write .bvh, .glb, .gltf" in err
    assert err.count("\n") == 1 and not fbx.exists()
