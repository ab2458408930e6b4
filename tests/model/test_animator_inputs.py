"""The animator's inputs (issue 15): any up axis, other joint names, a JSON name map,
fingers and twist bones kept, feet at the content's contact heights, durations kept, in
place, trimming. Every input is a real Xia clip turned, renamed or given fingers the way
other tools write them (tests/motion/variants.py)."""

import numpy as np
import pytest

from model import pipeline
from model.options import OptionsError, TransferOptions, build
from motion import bvh, rigs, up_axis
from motion.contacts import foot_contacts
from motion.paths import samples_dir
from motion.rigs.registry import RIGS
from tests.motion import variants as V

CM = 5.6444  # centimetres per CMU unit (the Xia clips' unit)


@pytest.fixture(scope="module")
def neutral():
    return bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")


@pytest.fixture(scope="module")
def proud(stylizer):
    return pipeline.library_style(stylizer, "proud")


@pytest.fixture(scope="module")
def base(stylizer, neutral, proud):
    return pipeline.transfer(stylizer, neutral, proud)[0]


@pytest.mark.parametrize("axis", ["Z", "X"])
def test_other_up_axes_are_detected_and_written_back(stylizer, neutral, proud, base, axis):
    clip = V.turned(neutral, V.TURNS[axis])
    assert up_axis.detect(clip) == up_axis.UpAxis(axis, "motion")
    # Through a BVH file, as a user would: the output is the Y-up result turned the same way.
    out, info = pipeline.transfer(stylizer, bvh.loads(bvh.dumps(clip)), proud)
    assert info["up_axis"] == axis
    np.testing.assert_allclose(
        V.positions(out), V.positions(V.turned(base, V.TURNS[axis])), atol=1e-4
    )  # the file's 6 decimals
    # and the figure stands up along that axis: the head far above the feet.
    found = rigs.joint_map(out.skeleton)
    k = "XYZ".index(axis)
    pos = V.positions(out)
    assert np.median(pos[:, found["Head"], k] - pos[:, found["Foot_L"], k]) > 20  # ~1.2 m


def test_up_axis_given_overrides_and_unclear_axis_is_refused(stylizer, neutral, proud):
    tilted = V.turned(neutral, V.Rotation.from_euler("x", 45, degrees=True))
    with pytest.raises(up_axis.UpAxisError, match="cannot tell the up axis"):
        pipeline.transfer(stylizer, tilted, proud)
    upside_down = V.turned(neutral, V.Rotation.from_euler("x", 180, degrees=True))
    with pytest.raises(up_axis.UpAxisError, match="on its head"):
        up_axis.detect(upside_down)
    # A Z-up clip declared Y-up is taken as given (and so lies down: the user's call).
    zup = V.turned(neutral, V.TURNS["Z"])
    assert up_axis.detect(zup, up="Y") == up_axis.UpAxis("Y", "given")
    _, info = pipeline.transfer(stylizer, zup, proud, TransferOptions(up="z"))
    assert (info["up_axis"], info["up_axis_source"]) == ("Z", "given")


def test_bandai_rest_pose_lies_flat_but_the_motion_says_y():
    from tests.motion.motion_data import bandai

    clip = bandai("walk_normal_001")
    assert up_axis.detect(clip) == up_axis.UpAxis("Y", "motion")
    roles = rigs.joint_map(clip.skeleton)
    rest = up_axis._rest_positions(clip.skeleton)[None]
    assert up_axis._from_head_and_feet(rest, roles, up_axis.REST_AGREEMENT) != ("Y", 1)


@pytest.mark.parametrize(
    "table, rig",
    [
        (V.UNREAL, "unreal"),
        (V.RIGIFY, "rigify"),
        (V.MOCAPBANK, "mocapbank"),
        (V.BIOVISION, "biovision"),
    ],
)
def test_presets_recognise_other_naming_conventions(stylizer, neutral, proud, table, rig):
    clip = V.renamed(neutral, table)
    assert rigs.recognise(clip.skeleton) == rig
    out, info = pipeline.transfer(stylizer, clip, proud)
    assert out.skeleton.names == clip.skeleton.names and out.num_frames == clip.num_frames
    # The same body moves the same way: the hips path is the content's (as for CMU names).
    hips = rigs.joint_map(clip.skeleton)["Hips"]
    np.testing.assert_allclose(V.positions(out)[:, hips], V.positions(neutral)[:, hips], atol=0.3)


def test_json_name_map_is_applied_both_ways(stylizer, neutral, proud, base):
    names = {n: f"joint{i:02d}" for i, n in enumerate(neutral.skeleton.names)}
    clip = V.renamed(neutral, names)
    with pytest.raises(rigs.RigError, match="name map"):
        pipeline.transfer(stylizer, clip, proud)
    cmu = next(spec for spec in RIGS if spec.name == "cmu").name_map
    name_map = {canon: names[joint] for canon, joint in cmu.items()}
    # Given either way round, as a JSON string (the form field and --name-map's file).
    import json

    options = build(name_map=json.dumps({v: k for k, v in name_map.items()}))
    out, _ = pipeline.transfer(stylizer, clip, proud, options)
    assert out.skeleton.names == clip.skeleton.names
    np.testing.assert_allclose(V.positions(out), V.positions(base), atol=1e-9)


def test_fingers_keep_the_contents_rotations(stylizer, neutral, proud):
    clip = V.with_fingers(neutral)
    assert rigs.recognise(clip.skeleton) == "mixamo"
    fingers = list(range(neutral.skeleton.num_joints, clip.skeleton.num_joints))  # the added
    assert len(fingers) == 12 and set(fingers) <= set(pipeline.own_joints(clip.skeleton))
    assert np.abs(clip.rotations[:, fingers, 1:]).max() > 0.2  # posed, not at rest
    for options in (TransferOptions(), TransferOptions(velocity_warp=True)):
        out, _ = pipeline.transfer(stylizer, clip, proud, options)
        written = bvh.loads(bvh.dumps(out))  # the file lists joints depth first: by name
        got = written.rotations[
            :, [written.skeleton.index(clip.skeleton.names[j]) for j in fingers]
        ]
        if out.num_frames == clip.num_frames:
            np.testing.assert_allclose(got, clip.rotations[:, fingers], atol=1e-6)
        else:  # retimed: the same curl, sampled at the output's frames
            assert abs(out.num_frames - clip.num_frames) > 5
            np.testing.assert_allclose(got[[0, -1]], clip.rotations[[0, -1]][:, fingers], atol=1e-6)


def contact_heights(motion, contacts, joints):
    """Per foot joint and contact stretch: the median height over the stretch."""
    pos = V.positions(motion)[:, joints, 1]
    out = []
    for k in range(4):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], contacts[:, k].astype(int), [0]])))
        out += [np.median(pos[a:b, k]) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    return np.array(out)


@pytest.mark.parametrize("clip", ["xia_neutral_16_000", "xia_angry_13_000", "xia_old_13_000"])
def test_feet_keep_their_contact_height(stylizer, clip):
    content = bvh.load(samples_dir() / "bvh" / f"{clip}.bvh")
    found = rigs.joint_map(content.skeleton)
    joints = [found[n] for n in rigs.FOOT_JOINTS]
    contacts = foot_contacts(content)
    want = contact_heights(content, contacts, joints)
    for style in ("proud", "sad", "elderly"):
        out, _ = pipeline.transfer(stylizer, content, pipeline.library_style(stylizer, style))
        got = contact_heights(out, contacts, joints)
        assert np.abs(got - want).max() * CM < 0.5, (style, np.round((got - want) * CM, 2))


def test_duration_kept_by_default_in_place_and_trimming(stylizer, neutral, proud):
    out, info = pipeline.transfer(stylizer, neutral, proud)
    assert out.num_frames == neutral.num_frames and info["warp_factor"] == 1.0
    warped, info = pipeline.transfer(stylizer, neutral, proud, TransferOptions(velocity_warp=True))
    assert info["warp_factor"] != 1.0 and warped.num_frames != neutral.num_frames
    still, _ = pipeline.transfer(stylizer, neutral, proud, TransferOptions(in_place=True))
    hips = V.positions(still)[:, 0]
    assert np.abs(hips[:, [0, 2]] - hips[:1, [0, 2]]).max() < 1e-9
    travel = V.positions(neutral)[:, 0]
    assert np.abs(travel[:, [0, 2]] - travel[:1, [0, 2]]).max() > 5  # it did travel
    np.testing.assert_allclose(hips[:, 1], V.positions(out)[:, 0, 1], atol=1e-9)
    part, info = pipeline.transfer(stylizer, neutral, proud, TransferOptions(start=0.25, end=1.0))
    assert info["frame_range"] == [30, 121] and part.num_frames == 91


@pytest.mark.parametrize(
    "values, field",
    [
        ({"strength": 2.5}, "strength"),
        ({"keep_posture": 1.01}, "keep_posture"),
        ({"start": -1}, "start"),
        ({"start": 2.0, "end": 1.0}, "end"),
        ({"up": "w"}, "up"),
        ({"name_map": "{not json"}, "name_map"),
        ({"name_map": '{"Wrist": "hand"}'}, "name_map"),
    ],
)
def test_options_are_checked_in_one_place(values, field):
    with pytest.raises(OptionsError) as caught:
        build(**values)
    assert caught.value.field == field


def test_trimming_past_the_end_is_refused(stylizer, neutral, proud):
    with pytest.raises(pipeline.InputError) as caught:
        pipeline.transfer(stylizer, neutral, proud, TransferOptions(start=60.0))
    assert caught.value.field == "start"
