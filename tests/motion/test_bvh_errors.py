"""Malformed BVH input: each case raises BVHError naming the right line; lenient syntax parses."""

import numpy as np
import pytest

from motion import bvh
from motion.errors import BVHError
from tests.motion.test_bvh import TWO_JOINTS

LINES = TWO_JOINTS.splitlines()
# 1-based line numbers in TWO_JOINTS
MOTION_LINE = LINES.index("MOTION") + 1
FRAMES_LINE = MOTION_LINE + 1
FIRST_FRAME = MOTION_LINE + 3


def replace_line(number: int, new: str, text: str = TWO_JOINTS) -> str:
    lines = text.split("\n")
    lines[number - 1] = new
    return "\n".join(lines)


def error_of(text, **limits) -> BVHError:
    with pytest.raises(BVHError) as info:
        bvh.loads(text, **limits)
    return info.value


def line_of(text: str, needle: str) -> int:
    return text.split("\n").index(needle) + 1


@pytest.mark.parametrize(
    "text, line, words",
    [
        # unbalanced braces: a missing '}' is noticed where the hierarchy must have ended
        (TWO_JOINTS.replace("\t}\n}\n", "\t}\n", 1), MOTION_LINE - 1, "unbalanced braces"),
        (TWO_JOINTS.replace("\t}\n}\n", "\t}\n}\n}\n", 1), MOTION_LINE, "unbalanced braces"),
        (TWO_JOINTS.replace("\tJOINT Spine\n\t{", "\tJOINT Spine\n\t{\n\t{"), 8, "unbalanced"),
        # channel count vs values per frame
        (replace_line(FIRST_FRAME + 1, "0 0 0 90 0 0 0 0"), FIRST_FRAME + 1, "expected 9 values"),
        (replace_line(FIRST_FRAME, "1 2 3 0 0 0 0 0 0 0"), FIRST_FRAME, "found 10"),
        # non-numeric, NaN, inf
        (replace_line(FIRST_FRAME, "1 2 3 0 x 0 0 0 0"), FIRST_FRAME, "non-numeric value 'x'"),
        (replace_line(FIRST_FRAME, "1 2 3 0 nan 0 0 0 0"), FIRST_FRAME, "NaN or inf"),
        (replace_line(FIRST_FRAME, "1 2 3 0 0 -inf 0 0 0"), FIRST_FRAME, "NaN or inf"),
        (replace_line(FIRST_FRAME, "1 2 3 0 0 1e999 0 0 0"), FIRST_FRAME, "NaN or inf"),
        (TWO_JOINTS.replace("OFFSET 0 10 0", "OFFSET 0 nan 0"), 8, "NaN or inf"),
        (TWO_JOINTS.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), 8, "non-numeric"),
        # zero frames, Frames: count mismatch either way
        (replace_line(FRAMES_LINE, "Frames: 0"), FRAMES_LINE, "zero frames"),
        (replace_line(FRAMES_LINE, "Frames: 3"), FRAMES_LINE, "says 3 but the file has 2"),
        (replace_line(FRAMES_LINE, "Frames: 1"), FIRST_FRAME + 1, "says 1 but more"),
        (replace_line(FRAMES_LINE, "Frames: many"), FRAMES_LINE, "not a whole number"),
        # structure
        (TWO_JOINTS.replace("MOTION\n", ""), FRAMES_LINE - 1, "unexpected 'Frames:'"),
        (TWO_JOINTS.split("MOTION")[0], MOTION_LINE, "no MOTION"),
        (TWO_JOINTS.replace("HIERARCHY", "HIERARCHIE"), 1, "expected HIERARCHY"),
        (TWO_JOINTS.replace("CHANNELS 3", "CHANNELS 4"), 9, "expected a channel name"),
        (
            TWO_JOINTS.replace(
                "Zrotation Xrotation Yrotation\n\t\tEnd", "Zrotation Xrotation Zrotation\n\t\tEnd"
            ),
            9,
            "listed twice",
        ),
        (TWO_JOINTS.replace("Frame Time: 0.0333333", "Frame Time: 0"), FRAMES_LINE + 1, "positive"),
        (
            TWO_JOINTS.replace("Frame Time: 0.0333333", "Frametime 0.03"),
            FRAMES_LINE + 1,
            "Frame Time",
        ),
        (TWO_JOINTS.replace("JOINT Spine", "JOINT Hips"), 6, "duplicate joint name"),
        (TWO_JOINTS.replace("\t\tOFFSET 0 10 0\n", ""), 13, "has no OFFSET"),
        ("", 1, "expected HIERARCHY"),
    ],
)
def test_malformed_input_names_the_line(text, line, words):
    err = error_of(text)
    assert err.line == line, str(err)
    assert words in str(err)
    assert str(err).startswith(f"line {line}: ")
    assert "\n" not in str(err)


def test_joint_limit():
    err = error_of(TWO_JOINTS, max_joints=1)
    assert err.line == line_of(TWO_JOINTS, "\tJOINT Spine") and "more than 1 joints" in str(err)
    bvh.loads(TWO_JOINTS, max_joints=2)


def test_frame_limit():
    err = error_of(TWO_JOINTS, max_frames=1)
    assert err.line == FRAMES_LINE and "limit of 1" in str(err)
    bvh.loads(TWO_JOINTS, max_frames=2)


def test_non_utf8_bytes():
    data = TWO_JOINTS.replace("Spine", "Sp\xefne").encode("latin-1")
    err = error_of(data)
    assert err.line == line_of(TWO_JOINTS, "\tJOINT Spine") and "UTF-8" in str(err)
    # Valid UTF-8 names (and a BOM) are fine.
    m = bvh.loads(b"\xef\xbb\xbf" + TWO_JOINTS.replace("Spine", "Sp\xefne").encode("utf-8"))
    assert m.skeleton.names[1] == "Sp\xefne"


def test_crlf_tabs_and_spaces_parse_the_same():
    reference = bvh.loads(TWO_JOINTS)
    variants = [
        TWO_JOINTS.replace("\n", "\r\n"),
        TWO_JOINTS.replace("\t", "    "),
        TWO_JOINTS.replace(" ", "\t"),  # also gives 'Frame\tTime:\t0.0333333'
        TWO_JOINTS.replace("Frame Time: ", "Frame Time:\t\t"),
        TWO_JOINTS.replace("Frame Time: ", "Frame  Time :  "),
        TWO_JOINTS.replace("Frames: 2", "Frames:\t2"),
        TWO_JOINTS.replace("\n0 0 0 90", "\n\n  0 0 0 90").replace("0 0 0\n", "0 0 0 \n") + "\n\n",
        TWO_JOINTS.replace("\n", "\r\n").encode("utf-8"),
    ]
    for text in variants:
        m = bvh.loads(text)
        assert m.skeleton.names == reference.skeleton.names
        assert m.frame_time == reference.frame_time
        np.testing.assert_allclose(m.rotations, reference.rotations, atol=1e-12)
        np.testing.assert_allclose(m.root_translation, reference.root_translation)


def test_scientific_notation():
    text = replace_line(FIRST_FRAME, "1e0 2.0E+00 300e-2 0 0 0 0 0 0").replace(
        "OFFSET 0 10 0", "OFFSET 0 1.0e1 0"
    )
    m = bvh.loads(text)
    np.testing.assert_allclose(m.root_translation[0], [1, 2, 3])
    assert m.skeleton.offsets[1, 1] == 10


def test_errors_in_the_slow_path_on_a_big_file():
    """A bad value deep inside a long MOTION section is found and named."""
    frames = ["0 0 0 0 0 0 0 0 0"] * 5000
    frames[4321] = "0 0 0 0 0 0 0 0 1.5.2"
    head = TWO_JOINTS.split("Frames:")[0]
    text = head + "Frames: 5000\nFrame Time: 0.01\n" + "\n".join(frames) + "\n"
    err = error_of(text)
    assert err.line == FIRST_FRAME + 4321 and "'1.5.2'" in str(err)


def test_partial_rotation_channels():
    """A joint with only some rotation channels keeps them and holds the others at zero."""
    head = TWO_JOINTS.split("MOTION")[0].replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 1 Yrotation"
    )
    text = head + "MOTION\nFrames: 2\nFrame Time: 0.0333333\n1 2 3 0 0 0 30\n0 0 0 90 0 0 -45\n"
    m = bvh.loads(text)
    again = bvh.loads(bvh.dumps(m))
    assert again.skeleton.channels[1] == ("Yrotation",)
    np.testing.assert_allclose(np.abs(np.sum(again.rotations * m.rotations, -1)), 1, atol=1e-9)
