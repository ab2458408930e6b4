"""Strength above 1, up to 2 (model/runtime/transfer.py, docs/strength.md): nothing at or
below 1 changed, the options refuse what is out of range, and exaggerated outputs of real
inputs through the bundled model keep a body (bone lengths, root height, the floor, knees
that do not bend backwards, no new rotation jumps) while the style's effect grows."""

import numpy as np
import pytest

from model import api
from model.options import OptionsError, build
from model.runtime.errors import ModelInputError
from motion import metrics
from motion import rotations as R
from motion.kinematics import body_height, forward_kinematics
from tests.model import strength_reference as ref
from tests.motion.motion_data import bandai, xia

STYLES = ("sad", "proud", "elderly", "childish")
XIA_CLIPS = ("xia_neutral_16_000", "xia_angry_13_000", "xia_old_13_000")
EXAGGERATED = (1.5, 2.0)
LEGS = (
    (("LeftUpLeg", "UpperLeg_L"), ("LeftLeg", "LowerLeg_L"), ("LeftFoot", "Foot_L")),
    (("RightUpLeg", "UpperLeg_R"), ("RightLeg", "LowerLeg_R"), ("RightFoot", "Foot_R")),
)
# A knee is a hinge that straightens to about 0 and, in some people, a few degrees past it;
# the Xia samples themselves reach -4.7 to -7.7 degrees on a frame or two (marker noise at a
# straight knee), every output measured stays above -0.1 (docs/strength.md).
KNEE_HYPEREXTENSION_DEG = 5.0


def _joint(names: list[str], options) -> int:
    return next(names.index(n) for n in options if n in names)


def knee_flexion_deg(positions: np.ndarray, names) -> np.ndarray:
    """(T, 2) signed knee flexion of the left and right leg: the angle between thigh and
    shin, positive when the shin folds backwards about the hips' lateral axis (left hip
    minus right hip), negative for a knee bent the wrong way."""
    names = list(names)
    lateral = positions[:, _joint(names, LEGS[0][0])] - positions[:, _joint(names, LEGS[1][0])]
    out = []
    for leg in LEGS:
        hip, knee, ankle = (positions[:, _joint(names, n)] for n in leg)
        thigh, shin = knee - hip, ankle - knee
        cross = np.cross(thigh, shin)
        angle = np.degrees(np.arctan2(np.linalg.norm(cross, axis=-1), (thigh * shin).sum(-1)))
        out.append(np.sign((cross * lateral).sum(-1)) * angle)
    return np.stack(out, axis=1)


def _contents():
    return {
        **{n: xia(f"{n}.bvh") for n in XIA_CLIPS},
        "bandai_walk_normal_001": bandai("walk_normal_001"),
        "bandai_run_normal_001": bandai("run_normal_001"),
    }


@pytest.fixture(scope="module")
def contents():
    return _contents()


# --- nothing at or below 1 changed ---------------------------------------------------------


def test_strengths_up_to_one_give_the_outputs_of_the_code_before_exaggeration(stylizer):
    with np.load(ref.REFERENCE) as z:
        stored = {k: z[k] for k in z.files}
    if str(stored.pop("model_sha")) != ref.model_sha(stylizer):
        pytest.fail(  # a new bundled model needs a new reference, made on purpose
            "strength_reference.npz was made with another bundled model; "
            "rewrite it: .venv/bin/python -m tests.model.strength_reference"
        )
    now = ref.outputs(stylizer)
    assert sorted(now) == sorted(stored)
    for key, want in stored.items():
        np.testing.assert_allclose(now[key], want, atol=1e-5, err_msg=key)


def test_the_residual_weights_hold_above_one():
    from model.runtime.transfer import posture_share, residual_weight

    for s in (1.0, 1.5, 2.0):
        assert residual_weight(s, 0.5) == 0.5
        assert posture_share(s, 0.2, 0.5) == pytest.approx(0.2)
        assert posture_share(s, 1.0, 0.5) == 1.0
    assert residual_weight(0.5, 0.5) == 0.75  # below 1 as before
    assert residual_weight(2.0, 0.0) == 0.0  # off stays off


# --- the options' range -----------------------------------------------------------------


@pytest.mark.parametrize("value", [1.5, 2.0, "2"])
def test_strength_up_to_two_is_accepted(value):
    assert build(strength=value).strength == float(value)


@pytest.mark.parametrize(
    "value, message",
    [
        (2.0001, "less than or equal to 2"),
        (-0.1, "greater than or equal to 0"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
        ("nan", "finite"),
    ],
)
def test_strength_out_of_range_is_refused_naming_the_field(value, message):
    with pytest.raises(OptionsError) as caught:
        build(strength=value)
    assert caught.value.field == "strength"
    assert str(caught.value).startswith("strength: ") and message in str(caught.value)


def test_the_stylizer_refuses_strength_past_two(stylizer, contents):
    code = stylizer.library_code("sad")
    for bad in (2.5, -0.5, float("nan")):
        with pytest.raises(ModelInputError, match="between 0 and 2") as caught:
            stylizer.transfer(contents["xia_neutral_16_000"], code, strength=bad)
        assert caught.value.field == "strength"


# --- exaggerated outputs keep a body ------------------------------------------------------


@pytest.fixture(scope="module")
def outputs(stylizer, contents):
    """{(clip, style, strength): output} of the default transfer (foot cleanup on)."""
    return {
        (name, style, s): api.stylize(motion, style, stylizer=stylizer, strength=s)[0]
        for name, motion in contents.items()
        for style in STYLES
        for s in (1.0, *EXAGGERATED)
    }


@pytest.mark.parametrize("strength", EXAGGERATED)
@pytest.mark.parametrize("clip", sorted(_contents()))
def test_exaggerated_outputs_keep_a_body(contents, outputs, clip, strength):
    content = contents[clip]
    skeleton = content.skeleton
    height = body_height(skeleton)
    names = list(skeleton.names)
    hips = names.index("Hips")
    c_pos, _ = forward_kinematics(content)
    # the bones: joints at a constant distance from their parent in the content (the rig's
    # offsets, or Bandai's position channels, which hold them too; not a root path's joint)
    local = np.linalg.norm(content.local_translations(), axis=-1)
    bones = [j for j in range(1, skeleton.num_joints) if np.ptp(local[:, j]) < 1e-9 * height]
    assert len(bones) >= skeleton.num_joints - 2
    lengths, parents = local[0, bones], skeleton.parents[bones]
    for style in STYLES:
        out = outputs[(clip, style, strength)]
        at_one = outputs[(clip, style, 1.0)]
        where = f"{clip} {style} at {strength:g}"
        assert out.skeleton.names == skeleton.names, where
        np.testing.assert_array_equal(out.skeleton.parents, skeleton.parents)
        np.testing.assert_allclose(out.skeleton.offsets, skeleton.offsets, err_msg=where)
        assert np.isfinite(out.rotations).all() and np.isfinite(out.root_translation).all()
        pos, _ = forward_kinematics(out)
        assert np.isfinite(pos).all(), where
        # bone lengths: FK of the output against the rig
        got = np.linalg.norm(pos[:, bones] - pos[:, parents], axis=-1)
        assert np.abs(got - lengths).max() < 1e-6 * height, where
        # the root's height follows the content's (at most 5 % of the body height apart)
        assert np.abs(pos[:, hips, 1] - c_pos[:, hips, 1]).max() < 0.05 * height, where
        # the floor: no lower than the same transfer at strength 1, within 2 % H
        one_pos, _ = forward_kinematics(at_one)
        assert pos[..., 1].min() > one_pos[..., 1].min() - 0.02 * height, where
        # knees bend forward only (a few degrees past straight at most)
        assert knee_flexion_deg(pos, names).min() > -KNEE_HYPEREXTENSION_DEG, where
        # no new jumps: the largest turn of a joint between two frames stays near strength 1's
        jump = np.degrees(R.angle_between(out.rotations[1:], out.rotations[:-1])).max()
        jump_one = np.degrees(R.angle_between(at_one.rotations[1:], at_one.rotations[:-1])).max()
        assert jump < 1.5 * jump_one + 5.0, where


def test_the_style_effect_grows_with_strength(stylizer, contents, outputs):
    """On a Bandai normal walk `sad` adds more trunk lean at 2 than at 1 (measured in
    docs/strength.md), and every output is further from its content at 2 than at 1 (at 1.5
    not nearer than at 1 beyond 0.002 H: on xia_neutral_16_000 1 and 1.5 are 0.1028 and
    0.1029 H away)."""
    walk = contents["bandai_walk_normal_001"]
    lean = metrics.figures(walk).lean_deg
    added = {s: metrics.figures(outputs[("bandai_walk_normal_001", "sad", s)]).lean_deg - lean
             for s in (1.0, *EXAGGERATED)}  # fmt: skip
    assert added[1.0] > 5.0  # sad leans forward at all
    assert added[1.0] < added[1.5] < added[2.0]
    assert added[2.0] - added[1.0] > 1.0
    for name, content in contents.items():
        for style in STYLES:
            far = [metrics.mpjpe(content, outputs[(name, style, s)]) for s in (1.0, *EXAGGERATED)]
            assert far[0] < far[2] and far[1] > far[0] - 0.002, (name, style, far)


# --- the CLI and the HTTP API -------------------------------------------------------------


@pytest.mark.parametrize("value", ["2.5", "-1", "nan"])
def test_the_cli_refuses_strength_out_of_range_in_one_line(tmp_path, capsys, value):
    from motion.paths import samples_dir
    from service.cli import main

    out = tmp_path / "o.bvh"
    content = str(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    code = main(["transfer", "--content", content, "--style-name", "sad",
                 "--strength", value, "-o", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "strength" in err, err


def test_the_cli_exaggerates(tmp_path, capsys):
    from motion import bvh
    from motion.paths import samples_dir
    from service.cli import main

    out = tmp_path / "o.bvh"
    content = str(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    assert main(["transfer", "--content", content, "--style-name", "sad", "--strength", "2",
                 "-o", str(out)]) == 0  # fmt: skip
    assert bvh.load(out).num_frames == 150


def test_the_api_takes_strength_up_to_two_and_names_the_field_past_it(tmp_path):
    from fastapi.testclient import TestClient

    from service.app import create_app
    from tests.service.test_api import XIA, assert_problem, make_settings

    with TestClient(create_app(make_settings(tmp_path))) as client:

        def post(path, strength):
            data = {"style": "sad", "strength": strength}
            return client.post(path, files={"bvh": ("in.bvh", XIA.read_bytes())}, data=data)

        assert post("/transfer", "2").status_code == 200
        for bad in ("2.5", "-0.5", "nan", "inf"):
            doc = assert_problem(post("/transfer", bad), 422, "strength")
            assert "strength" in doc["detail"]
        assert_problem(post("/jobs/transfer", "3"), 422, "strength")
