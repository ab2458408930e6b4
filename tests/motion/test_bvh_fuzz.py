"""Property tests: whatever the bytes, `loads` returns a Motion or raises BVHError, quickly."""

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motion import bvh
from motion.errors import BVHError
from motion.paths import samples_dir
from tests.motion.test_bvh import TWO_JOINTS


def _short_sample() -> str:
    """A real Xia file cut to 3 frames: the full rig, small enough to mutate fast."""
    text = sorted((samples_dir() / "bvh").glob("*.bvh"))[0].read_text()
    head, motion = text.split("MOTION", 1)
    lines = [line for line in motion.splitlines() if line.strip()]
    return head + "MOTION\nFrames: 3\n" + lines[1] + "\n" + "\n".join(lines[2:5]) + "\n"


BASES = [TWO_JOINTS, _short_sample()]
SPECIAL_TOKENS = [
    "{",
    "}",
    "ROOT",
    "JOINT",
    "End",
    "Site",
    "OFFSET",
    "CHANNELS",
    "MOTION",
    "HIERARCHY",
    "Frames:",
    "Frame",
    "Time:",
    "0",
    "-1",
    "7",
    "3",
    "6",
    "1e400",
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1.5.2",
    "0x10",
    "1_0",
    "Xrotation",
    "Yposition",
    "\x00",
    "\u00e9",
    "\u0663",
    "\u2028",
    "\x0c",
    "\r",
]


def check(data, **limits):
    """The property itself: a Motion that can be written and read back, or a BVHError."""
    try:
        motion = bvh.loads(data, **limits)
    except BVHError as err:
        assert "\n" not in str(err)
        return
    assert motion.num_frames > 0
    assert np.isfinite(motion.rotations).all() and np.isfinite(motion.root_translation).all()
    again = bvh.loads(bvh.dumps(motion))
    assert again.num_frames == motion.num_frames


FUZZ = settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.timeout(300)
@FUZZ
@given(st.binary(max_size=2000))
def test_arbitrary_bytes(data):
    check(data)


@pytest.mark.timeout(300)
@FUZZ
@given(st.text(max_size=2000))
def test_arbitrary_text(text):
    check(text)


def _split_tokens(text):
    # Keep the separators so the mutated file keeps its line structure.
    return re.split(r"(\s+)", text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(BASES))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["token", "line", "truncate", "bytes"]))
        if kind == "token":
            parts = _split_tokens(text)
            words = [i for i, p in enumerate(parts) if p and not p.isspace()]
            if not words:
                continue
            i = draw(st.sampled_from(words))
            op = draw(st.sampled_from(["drop", "dup", "replace", "number"]))
            if op == "drop":
                parts[i] = ""
            elif op == "dup":
                parts[i] = parts[i] + " " + parts[i]
            elif op == "replace":
                parts[i] = draw(st.sampled_from(SPECIAL_TOKENS) | st.text(max_size=5))
            else:
                parts[i] = repr(draw(st.floats(allow_nan=True, allow_infinity=True)))
            text = "".join(parts)
        elif kind == "line":
            lines = text.split("\n")
            i = draw(st.integers(0, len(lines) - 1))
            op = draw(st.sampled_from(["drop", "dup", "swap", "braces"]))
            if op == "drop":
                del lines[i]
            elif op == "dup":
                lines.insert(i, lines[i])
            elif op == "swap":
                k = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[k] = lines[k], lines[i]
            else:
                lines.insert(i, draw(st.sampled_from(["{", "}", "{ }", "} }", ""])))
            text = "\n".join(lines)
        elif kind == "truncate":
            text = text[: draw(st.integers(0, len(text)))]
        else:
            data = text.encode("utf-8")
            i = draw(st.integers(0, len(data)))
            junk = draw(st.binary(min_size=1, max_size=4))
            return data[:i] + junk + data[i:]
    return text if not draw(st.booleans()) else text.replace("\n", "\r\n")


@pytest.mark.timeout(300)
@settings(max_examples=600, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_files(data):
    check(data)


@pytest.mark.timeout(300)
@FUZZ
@given(mutated(), st.integers(1, 40), st.integers(1, 4))
def test_mutated_files_with_small_limits(data, max_joints, max_frames):
    check(data, max_joints=max_joints, max_frames=max_frames)


_VALUE_TOKENS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.floats(-1e3, 1e3).map("{:.6f}".format),
    st.integers(-(10**6), 10**6).map(str),
    st.text(alphabet="0123456789eE+-.naifNAIF_x", min_size=1, max_size=6),
)
_SEPARATORS = st.sampled_from([" ", "  ", "\t", " \r", "\x0b", "\x0c", "\x1c", "\xa0", "\u2003"])


@st.composite
def frame_sections(draw):
    """(data, frames, width): usually the right shape, so the values themselves get tested."""
    frames, width = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    rows = [[(draw(_VALUE_TOKENS), draw(_SEPARATORS)) for _ in range(width)] for _ in range(frames)]
    if draw(st.booleans()):
        rows[draw(st.integers(0, frames - 1))].pop()
    if draw(st.booleans()):
        rows.append(rows[0])
    data = "\n".join("".join(tok + sep for tok, sep in row) for row in rows) + "\n"
    return data, frames, width


@pytest.mark.timeout(300)
@FUZZ
@given(frame_sections())
def test_fast_and_slow_frame_parsers_agree(section):
    """The numpy fast path accepts exactly what the line-by-line reader accepts, same values."""
    data, frames, width = section
    try:
        slow = bvh._parse_frames_slowly(data, 10, 5, frames, width)
    except BVHError:
        slow = None
    try:
        fast = bvh._parse_frames(data, 0, 10, 5, frames, width)
    except BVHError:
        fast = None
    assert (fast is None) == (slow is None)
    if fast is not None:
        np.testing.assert_array_equal(fast, slow)


def test_rows_past_the_declared_frames_are_refused_without_parsing_them():
    """A file whose `Frames:` says 10 but holds 20,000 rows is refused after reading its 10
    rows and finding one more: the memory it costs does not follow the rows it holds."""
    import tracemalloc

    from motion.paths import samples_dir

    text = (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").read_text()
    head, rest = text.split("Frames:", 1)
    rows = [line for line in rest.split("\n")[2:] if line.strip()]
    body = "\n".join(rows[i % len(rows)] for i in range(20_000))
    lying = f"{head}Frames: 10\nFrame Time: 0.008333\n{body}\n"
    data_line = head.count("\n") + 3
    tracemalloc.start()
    try:
        with pytest.raises(BVHError, match="Frames: says 10 but more frames of data follow") as e:
            bvh.loads(lying)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.value.line == data_line + 10  # the first row past the declared ones
    assert peak < 0.05 * len(lying), (peak, len(lying))  # it parsed everything: ~7x
    # Blank lines after the declared rows are not rows; fewer rows than declared still say so.
    assert (
        bvh.loads(
            f"{head}Frames: 10\nFrame Time: 0.008333\n" + "\n".join(rows[:10]) + "\n \n\n"
        ).num_frames
        == 10
    )
    with pytest.raises(BVHError, match="Frames: says 10 but the file has 9"):
        bvh.loads(f"{head}Frames: 10\nFrame Time: 0.008333\n" + "\n".join(rows[:9]) + "\n")
