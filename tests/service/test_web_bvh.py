"""The web page's own BVH reader (service/static/bvh.js), run in headless Chromium.

Its forward kinematics must put every joint and End Site where motion.kinematics does, on the
sample clips and on a hand-written file with 6-channel joints in several rotation orders, and
its errors must be readable. No service needed: the script is loaded into a blank page.
"""

from pathlib import Path

import numpy as np
import pytest
from playwright.sync_api import sync_playwright

from motion import bvh, kinematics
from motion.paths import samples_dir
from tests.service.test_web import CHROMIUM, CHROMIUM_ARGS

pytestmark = pytest.mark.browser

BVH_JS = Path(__file__).resolve().parents[2] / "service" / "static" / "bvh.js"

# Every joint animates its translation (like the Bandai rig), rotation orders differ per joint,
# and one joint lists its rotation channels before its position channels.
SIX_CHANNEL_BVH = """HIERARCHY
ROOT Root
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
\t\tJOINT Head
\t\t{
\t\t\tOFFSET 0 8 1
\t\t\tCHANNELS 6 Yrotation Zrotation Xrotation Xposition Yposition Zposition
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 3 0
\t\t\t}
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 2 -1 0
\t\tCHANNELS 3 Yrotation Xrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -9 0.5
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
"""


def six_channel_bvh() -> str:
    rng = np.random.default_rng(6)
    rows = []
    for _ in range(3):
        values = np.concatenate(
            [
                rng.uniform(-20, 20, 3),
                rng.uniform(-170, 170, 3),
                rng.uniform(-5, 5, 3) + [0, 10, 0],
                rng.uniform(-170, 170, 3),
                rng.uniform(-170, 170, 3),
                rng.uniform(-5, 5, 3) + [0, 8, 1],
                rng.uniform(-170, 170, 3),
            ]
        )
        rows.append(" ".join(f"{v:.6f}" for v in values))
    return SIX_CHANNEL_BVH + "\r\n".join(rows) + "\r\n"


@pytest.fixture(scope="module")
def page():
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page()
        page.set_content("<!doctype html><title>bvh.js</title>")
        page.add_script_tag(path=str(BVH_JS))
        yield page
        browser.close()


def browser_fk(page, text: str) -> dict:
    return page.evaluate(
        """(text) => {
            const parsed = StylizeBVH.parseBVH(text);
            const fk = StylizeBVH.forwardKinematics(parsed);
            return {names: parsed.joints.map((j) => j.name), frames: fk.frames, P: fk.P,
                    frameTime: fk.frameTime, points: Array.from(fk.points)};
        }""",
        text,
    )


def reference_points(text: str) -> tuple[list[str], np.ndarray, float]:
    """(T, joints + end sites, 3) from motion.bvh + motion.kinematics, in bvh.js's order."""
    motion = bvh.loads(text)
    positions, rotations = kinematics.forward_kinematics(motion)
    ends = kinematics.end_site_positions(motion, positions, rotations)
    points = [positions] + [ends[j][:, None] for j in sorted(ends)]
    return list(motion.skeleton.names), np.concatenate(points, axis=1), motion.frame_time


@pytest.mark.parametrize(
    "name", ["xia_neutral_16_000.bvh", "xia_angry_13_000.bvh", "xia_old_13_000.bvh", "six-channel"]
)
def test_browser_fk_matches_motion_kinematics(page, name):
    if name == "six-channel":
        text = six_channel_bvh()
    else:
        text = (samples_dir() / "bvh" / name).read_text()
    names, expected, frame_time = reference_points(text)
    got = browser_fk(page, text)
    assert got["names"] == names
    assert got["frameTime"] == pytest.approx(frame_time)
    points = np.array(got["points"]).reshape(got["frames"], got["P"], 3)
    assert points.shape == expected.shape
    scale = np.ptp(expected.reshape(-1, 3), axis=0).max()
    assert np.abs(points - expected).max() < 1e-5 * scale  # float32 storage in the browser


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "ends too early"),
        (
            "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}\n",
            'unknown channel "Wrotation"',
        ),
        (SIX_CHANNEL_BVH + "1 2 3\n", "need 63 values, the file has 3"),
        (SIX_CHANNEL_BVH.replace("Frames: 3", "Frames: 0"), "no frames"),
        (
            SIX_CHANNEL_BVH.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"),
            '"ten" is not a finite number',
        ),
        ("\x00\x00\x00 ftypmp42", 'expected "HIERARCHY"'),
    ],
)
def test_browser_bvh_errors_are_readable(page, text, message):
    error = page.evaluate(
        """(text) => { try { StylizeBVH.parseBVH(text); return null; }
                       catch (err) { return err.message; } }""",
        text,
    )
    assert error is not None and message in error
