"""BVH reading and writing.

Reading accepts any rotation order per joint, 0-6 channels per joint, End Sites, tabs or
spaces, CRLF, scientific notation and `Frame Time:` written with tabs or spaces. Every
malformed input raises :class:`BVHError` naming the line; nothing else escapes `loads`.

The MOTION section is parsed with numpy's C reader; only when that fast path fails (or
sees something odd) is the section re-read line by line in Python to find and name the
bad line.

Writing keeps the joint order, each joint's channel order (hence rotation order), the
frame time and the End Sites, so a file that goes in comes out the same rig.
"""

from __future__ import annotations

import io
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from motion import rotations as R
from motion.errors import BVHError
from motion.kinematics import body_height
from motion.skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton

MAX_JOINTS = 512
MAX_FRAMES = 1_000_000

_CHANNEL_NAMES = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t\r]*$", re.M | re.I)
_FRAMES_LINE = re.compile(r"\s*Frames\s*:\s*(\S*)\s*", re.I)
_NON_BLANK = re.compile(r"\S")
_FRAME_TIME_LINE = re.compile(r"\s*Frame\s+Time\s*:\s*(\S*)\s*", re.I)


# ----------------------------------------------------------------------------- reading


def load(path, *, max_joints: int = MAX_JOINTS, max_frames: int = MAX_FRAMES) -> Motion:
    """Read a BVH file. OSErrors (missing file, ...) pass through; bad content is BVHError."""
    return loads(Path(path).read_bytes(), max_joints=max_joints, max_frames=max_frames)


def loads(
    text: str | bytes, *, max_joints: int = MAX_JOINTS, max_frames: int = MAX_FRAMES
) -> Motion:
    """Parse BVH text (str, or bytes that must be UTF-8) into a Motion."""
    if isinstance(text, (bytes, bytearray, memoryview)):
        text = _decode(bytes(text))
    if text.startswith("\ufeff"):
        text = text[1:]

    match = _MOTION_LINE.search(text)
    header_end = match.start() if match else len(text)
    motion_line = text.count("\n", 0, header_end) + 1
    hierarchy = _parse_hierarchy(_Tokens(text, header_end), motion_line, max_joints)
    if match is None:
        raise BVHError("no MOTION section after the hierarchy", motion_line)
    num_channels = sum(len(c) for c in hierarchy.channels)
    if num_channels == 0:
        raise BVHError("the hierarchy has no CHANNELS to animate", motion_line)

    frames, frame_time, data_start, data_line, frames_line = _parse_motion_header(
        text, match.end(), motion_line, max_frames
    )
    values = _parse_frames(text, data_start, data_line, frames_line, frames, num_channels)
    return _build_motion(hierarchy, values, frame_time)


def _decode(data: bytes) -> str:
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise BVHError(f"not UTF-8 text (byte 0x{data[exc.start]:02x})", line) from None


class _Tokens:
    """Whitespace-separated tokens of text[:end] with their line numbers, produced lazily."""

    def __init__(self, text: str, end: int):
        self._gen = self._generate(text, end)
        self._peeked = None
        self.last_line = 1

    @staticmethod
    def _generate(text, end):
        pos, line = 0, 1
        while pos < end:
            stop = text.find("\n", pos, end)
            if stop < 0:
                stop = end
            for tok in text[pos:stop].split():
                yield tok, line
            pos, line = stop + 1, line + 1

    def peek(self):
        if self._peeked is None:
            self._peeked = next(self._gen, None)
        return self._peeked

    def next(self):
        tok = self.peek()
        self._peeked = None
        if tok is not None:
            self.last_line = tok[1]
        return tok


class _Hierarchy:
    def __init__(self):
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_sites: dict[int, np.ndarray] = {}


def _number(tok: str, line: int, what: str) -> float:
    try:
        # float() also takes '1_0' and non-ASCII digits; a BVH number is plain ASCII.
        if not tok.isascii() or "_" in tok:
            raise ValueError
        value = float(tok)
    except ValueError:
        raise BVHError(f"{what}: non-numeric value {_show(tok)}", line) from None
    if not math.isfinite(value):
        raise BVHError(f"{what}: {_show(tok)} is not a finite number (NaN or inf)", line)
    return value


def _show(tok: str, limit: int = 24) -> str:
    return repr(tok if len(tok) <= limit else tok[:limit] + "...")


def _parse_hierarchy(tokens: _Tokens, end_line: int, max_joints: int) -> _Hierarchy:
    h = _Hierarchy()
    first = tokens.next()
    if first is None or first[0].upper() != "HIERARCHY":
        found = "end of file" if first is None else _show(first[0])
        raise BVHError(f"expected HIERARCHY, found {found}", first[1] if first else 1)

    # Each open block: [kind ('joint' | 'end'), joint index, line opened, has OFFSET, has CHANNELS]
    stack: list[list] = []
    seen_root = False
    while True:
        item = tokens.next()
        if item is None:
            if stack:
                kind, j, opened = stack[-1][:3]
                what = "End Site" if kind == "end" else f"joint {_show(h.names[j])}"
                raise BVHError(
                    f"unbalanced braces: {what} opened at line {opened} is never closed",
                    end_line,
                )
            if not seen_root:
                raise BVHError("no ROOT joint in the HIERARCHY", end_line)
            return h
        tok, line = item
        key = tok.upper()
        if not stack and seen_root and tok != "}":
            raise BVHError(f"unexpected {_show(tok)} after the end of the hierarchy", line)

        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and (seen_root or stack):
                raise BVHError("only one ROOT is supported, at the top of the hierarchy", line)
            if key == "JOINT" and not stack:
                raise BVHError("JOINT outside the ROOT", line)
            if stack and stack[-1][0] == "end":
                raise BVHError("JOINT inside an End Site", line)
            name_parts = []
            while (nxt := tokens.peek()) is not None and nxt[1] == line and nxt[0] != "{":
                name_parts.append(tokens.next()[0])
            if not name_parts:
                raise BVHError(f"{key} without a name", line)
            name = " ".join(name_parts)
            if name in h.names:
                raise BVHError(f"duplicate joint name {_show(name)}", line)
            if len(h.names) >= max_joints:
                raise BVHError(f"more than {max_joints} joints (the limit)", line)
            _expect_open(tokens, key)
            h.names.append(name)
            h.parents.append(stack[-1][1] if stack else -1)
            h.offsets.append((0.0, 0.0, 0.0))
            h.channels.append(())
            stack.append(["joint", len(h.names) - 1, line, False, False])
            seen_root = True

        elif key == "END":
            nxt = tokens.next()
            if nxt is None or nxt[0].upper() != "SITE" or nxt[1] != line:
                raise BVHError("expected 'End Site'", line)
            if not stack or stack[-1][0] == "end":
                raise BVHError("End Site outside a joint", line)
            j = stack[-1][1]
            if j in h.end_sites:
                raise BVHError(f"joint {_show(h.names[j])} has more than one End Site", line)
            _expect_open(tokens, "End Site")
            h.end_sites[j] = np.zeros(3)
            stack.append(["end", j, line, False, False])

        elif key == "OFFSET":
            if not stack:
                raise BVHError("OFFSET outside a joint", line)
            block = stack[-1]
            if block[3]:
                raise BVHError("second OFFSET in one block", line)
            values = []
            for _ in range(3):
                nxt = tokens.next()
                if nxt is None:
                    raise BVHError("OFFSET needs three numbers", line)
                values.append(_number(nxt[0], nxt[1], "OFFSET"))
            block[3] = True
            if block[0] == "end":
                h.end_sites[block[1]] = np.array(values)
            else:
                h.offsets[block[1]] = (values[0], values[1], values[2])

        elif key == "CHANNELS":
            if not stack or stack[-1][0] == "end":
                raise BVHError("CHANNELS outside a joint", line)
            block = stack[-1]
            if block[4]:
                raise BVHError("second CHANNELS in one joint", line)
            h.channels[block[1]] = _parse_channels(tokens, line)
            block[4] = True

        elif tok == "}":
            if not stack:
                raise BVHError("unbalanced braces: '}' without a matching '{'", line)
            kind, j, opened, has_offset, has_channels = stack.pop()
            what = "End Site" if kind == "end" else f"joint {_show(h.names[j])}"
            if not has_offset:
                raise BVHError(f"{what} (opened at line {opened}) has no OFFSET", line)
            if kind == "joint" and not has_channels:
                raise BVHError(f"{what} (opened at line {opened}) has no CHANNELS", line)

        elif tok == "{":
            raise BVHError("unbalanced braces: '{' that opens no joint", line)
        else:
            raise BVHError(f"unexpected {_show(tok)} in the HIERARCHY", line)


def _expect_open(tokens: _Tokens, what: str) -> None:
    nxt = tokens.next()
    if nxt is None or nxt[0] != "{":
        found = "end of the hierarchy" if nxt is None else _show(nxt[0])
        line = nxt[1] if nxt else tokens.last_line
        raise BVHError(f"expected '{{' after {what}, found {found}", line)


def _parse_channels(tokens: _Tokens, line: int) -> tuple[str, ...]:
    nxt = tokens.next()
    if nxt is None or not (nxt[0].isascii() and nxt[0].isdigit()) or int(nxt[0]) > 6:
        found = "nothing" if nxt is None else _show(nxt[0])
        raise BVHError(f"CHANNELS needs a count from 0 to 6, found {found}", line)
    names = []
    for _ in range(int(nxt[0])):
        ch = tokens.next()
        name = _CHANNEL_NAMES.get(ch[0].lower()) if ch is not None else None
        if name is None:
            found = "nothing" if ch is None else _show(ch[0])
            raise BVHError(f"CHANNELS {nxt[0]}: expected a channel name, found {found}", line)
        if name in names:
            raise BVHError(f"channel {name} listed twice", line)
        names.append(name)
    return tuple(names)


def _parse_motion_header(text: str, pos: int, line: int, max_frames: int):
    """Read `Frames:` and `Frame Time:`; returns (frames, frame_time, data offset, data line,
    line of Frames:)."""

    def next_line(pos, line):
        # Skip blank lines; return (content, pos after it, its line number).
        while pos < len(text):
            stop = text.find("\n", pos)
            stop = len(text) if stop < 0 else stop
            content = text[pos:stop]
            pos, line = stop + 1, line + 1
            if content.strip():
                return content, pos, line
        return None, pos, line + 1

    # pos is at the end of the MOTION line (before its newline).
    pos = pos + 1
    content, pos, frames_line = next_line(pos, line)
    m = _FRAMES_LINE.fullmatch(content or "")
    if m is None:
        raise BVHError("expected 'Frames: N' after MOTION", frames_line if content else line)
    count = m.group(1)
    if not (count.isascii() and count.isdigit()):
        raise BVHError(f"Frames: count {_show(count)} is not a whole number", frames_line)
    frames = int(count)
    if frames == 0:
        raise BVHError("zero frames", frames_line)
    if frames > max_frames:
        raise BVHError(f"{frames} frames is more than the limit of {max_frames}", frames_line)

    content, pos, time_line = next_line(pos, frames_line)
    m = _FRAME_TIME_LINE.fullmatch(content or "")
    if m is None:
        raise BVHError("expected 'Frame Time: SECONDS' after Frames:", time_line)
    frame_time = _number(m.group(1), time_line, "Frame Time")
    if frame_time <= 0:
        raise BVHError("Frame Time must be positive", time_line)
    return frames, frame_time, min(pos, len(text)), time_line + 1, frames_line


def _declared_rows(text: str, start: int, first_line: int, frames: int) -> str:
    """The data from `start` that holds its first `frames` non-blank lines; BVHError at
    once if a non-blank line follows them. Only those lines are looked at (and then
    parsed): a file whose rows go on past its `Frames:` costs what its header says, not its
    size."""
    pos, count = start, 0
    while count < frames and pos < len(text):
        stop = text.find("\n", pos)
        stop = len(text) if stop < 0 else stop
        if stop > pos and not text[pos:stop].isspace():
            count += 1
        pos = stop + 1
    more = _NON_BLANK.search(text, min(pos, len(text)))
    if count == frames and more is not None:
        line = first_line + text.count("\n", start, more.start())
        raise BVHError(f"Frames: says {frames} but more frames of data follow", line)
    return text[start:pos]


def _parse_frames(
    text: str, start: int, first_line: int, frames_line: int, frames: int, width: int
):
    """(frames, width) float array of the MOTION values (the text from `start`), or
    BVHError naming the bad line."""
    data = _declared_rows(text, start, first_line, frames)
    if data.isascii() and data.strip():
        try:
            values = np.loadtxt(io.StringIO(data), dtype=np.float64, comments=None, ndmin=2)
        except (ValueError, OverflowError):
            values = None
        if values is not None and values.shape == (frames, width) and np.isfinite(values).all():
            return values
    return _parse_frames_slowly(data, first_line, frames_line, frames, width)


def _parse_frames_slowly(data, first_line, frames_line, frames, width):
    rows: list[list[float]] = []
    for k, text_line in enumerate(data.split("\n")):
        toks = text_line.split()
        if not toks:
            continue
        line = first_line + k
        if len(rows) == frames:
            raise BVHError(f"Frames: says {frames} but more frames of data follow", line)
        if len(toks) != width:
            raise BVHError(
                f"expected {width} values per frame (the sum of CHANNELS), found {len(toks)}",
                line,
            )
        rows.append([_number(tok, line, "frame values") for tok in toks])
    if len(rows) != frames:
        raise BVHError(f"Frames: says {frames} but the file has {len(rows)}", frames_line)
    return np.array(rows, dtype=np.float64)


def _full_order(channels: tuple[str, ...]) -> tuple[str, int]:
    """The joint's Euler order completed with any missing axes (held at zero), and how many
    rotation channels it really has."""
    present = "".join(c[0] for c in channels if c in ROTATION_CHANNELS)
    return present + "".join(a for a in "XYZ" if a not in present), len(present)


def _build_motion(h: _Hierarchy, values: np.ndarray, frame_time: float) -> Motion:
    skeleton = Skeleton(
        names=tuple(h.names),
        parents=np.array(h.parents),
        offsets=np.array(h.offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(h.channels),
        end_sites=h.end_sites,
    )
    frames, num_joints = len(values), skeleton.num_joints
    local = np.broadcast_to(skeleton.offsets, (frames, num_joints, 3)).copy()
    angles = np.zeros((frames, num_joints, 3))
    orders: dict[str, list[int]] = {}
    pos_j, pos_axis, pos_col, rot_j, rot_slot, rot_col = [], [], [], [], [], []
    col = 0
    for j, channels in enumerate(skeleton.channels):
        order, _ = _full_order(channels)
        orders.setdefault(order, []).append(j)
        for name in channels:
            if name in POSITION_CHANNELS:
                pos_j.append(j)
                pos_axis.append(_AXIS[name[0]])
                pos_col.append(col)
            else:
                rot_j.append(j)
                rot_slot.append(order.index(name[0]))
                rot_col.append(col)
            col += 1
    local[:, pos_j, pos_axis] = values[:, pos_col]
    angles[:, rot_j, rot_slot] = values[:, rot_col]

    rotations = np.empty((frames, num_joints, 4))
    for order, joints in orders.items():
        rotations[:, joints] = R.from_euler(angles[:, joints], order, degrees=True)
    animated = any(skeleton.has_position_channels(j) for j in range(1, num_joints))
    return Motion(
        skeleton=skeleton,
        rotations=rotations,
        root_translation=local[:, 0].copy(),
        frame_time=frame_time,
        translations=local if animated else None,
    )


# ----------------------------------------------------------------------------- writing


def dumps(motion: Motion) -> str:
    """BVH text for a motion, in its skeleton's joint order and channel layout."""
    sk = motion.skeleton
    roots = [j for j, p in enumerate(sk.parents) if p < 0]
    if len(roots) != 1:
        raise ValueError(f"a BVH skeleton needs exactly one root, this one has {len(roots)}")
    # Small rigs (metres, or scaled down) get more decimals, so the round trip stays
    # within 1e-6 of body height whatever the units.
    height = body_height(sk)
    decimals = int(min(15, 6 + max(0, math.ceil(-math.log10(height))))) if height > 0 else 6
    pos_fmt = f"%.{decimals}f"

    def vec(v):
        return " ".join(pos_fmt % x for x in v)

    children: list[list[int]] = [[] for _ in range(sk.num_joints)]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)

    out = ["HIERARCHY"]
    order = []  # joints in the order written; the MOTION columns follow it
    # Explicit stack (not recursion): ('open', joint, depth) or ('close', joint, depth).
    stack = [("open", roots[0], 0)]
    while stack:
        action, j, depth = stack.pop()
        pad = "\t" * depth
        if action == "close":
            if j in sk.end_sites:
                out += [
                    f"{pad}\tEnd Site",
                    f"{pad}\t{{",
                    f"{pad}\t\tOFFSET {vec(sk.end_sites[j])}",
                    f"{pad}\t}}",
                ]
            out.append(f"{pad}}}")
            continue
        order.append(j)
        channels = sk.channels[j]
        out += [
            f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {sk.names[j]}",
            f"{pad}{{",
            f"{pad}\tOFFSET {vec(sk.offsets[j])}",
            f"{pad}\tCHANNELS {len(channels)}{''.join(' ' + c for c in channels)}",
        ]
        stack.append(("close", j, depth))
        stack += [("open", c, depth + 1) for c in reversed(children[j])]

    frames = motion.num_frames
    local = motion.local_translations()
    angles = np.zeros((frames, sk.num_joints, 3))
    for full in set(_full_order(c)[0] for c in sk.channels):
        joints = [j for j in range(sk.num_joints) if _full_order(sk.channels[j])[0] == full]
        angles[:, joints] = R.to_euler(motion.rotations[:, joints], full, degrees=True)

    columns, fmts = [], []
    for j in order:
        full, _ = _full_order(sk.channels[j])
        for name in sk.channels[j]:
            if name in POSITION_CHANNELS:
                columns.append(local[:, j, _AXIS[name[0]]])
                fmts.append(pos_fmt)
            else:
                columns.append(angles[:, j, full.index(name[0])])
                fmts.append("%.6f")
    row_fmt = " ".join(fmts)
    table = np.stack(columns, axis=1) if columns else np.zeros((frames, 0))
    # repr: the shortest text that reads back as the same float (a file's own text).
    out += ["MOTION", f"Frames: {frames}", f"Frame Time: {float(motion.frame_time)!r}"]
    out += [row_fmt % tuple(row) for row in table.tolist()]
    return "\n".join(out) + "\n"


def save(motion: Motion, path) -> None:
    """Write a BVH file atomically: a temp file in the same folder, then rename over."""
    path = Path(path)
    text = dumps(motion)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
