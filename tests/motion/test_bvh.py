"""BVH reading and writing: known values, layout kept, round trips on real files."""

import tarfile

import numpy as np
import pytest

from motion import bvh
from motion import rotations as R
from motion.kinematics import body_height, end_site_positions, forward_kinematics
from motion.paths import bandai_subset_dir, samples_dir
from motion.skeleton import Motion, Skeleton

SAMPLE_BVHS = sorted((samples_dir() / "bvh").glob("*.bvh"))

TWO_JOINTS = """\
HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0
0 0 0 90 0 0 0 0 0
"""


def world_points(motion):
    """Joint and End Site world positions, (T, J + E, 3)."""
    positions, rotations = forward_kinematics(motion)
    ends = end_site_positions(motion, positions, rotations)
    return np.concatenate([positions] + [e[:, None] for e in ends.values()], axis=1)


def round_trip_error(motion) -> float:
    """Largest world-position change after write + read, relative to body height."""
    again = bvh.loads(bvh.dumps(motion))
    return float(np.abs(world_points(again) - world_points(motion)).max()) / body_height(
        motion.skeleton
    )


def test_known_values():
    m = bvh.loads(TWO_JOINTS)
    assert m.skeleton.names == ("Hips", "Spine")
    assert list(m.skeleton.parents) == [-1, 0]
    assert m.skeleton.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    assert m.frame_time == pytest.approx(0.0333333)
    np.testing.assert_allclose(m.root_translation, [[1, 2, 3], [0, 0, 0]])
    assert m.translations is None  # only the root has position channels
    points = world_points(m)
    # Frame 0: identity rotations, shifted by the root translation.
    np.testing.assert_allclose(points[0], [[1, 2, 3], [1, 12, 3], [1, 17, 3]], atol=1e-12)
    # Frame 1: root turned 90 degrees about Z carries +Y onto -X.
    np.testing.assert_allclose(points[1], [[0, 0, 0], [-10, 0, 0], [-15, 0, 0]], atol=1e-12)


def test_dumps_keeps_layout():
    m = bvh.loads(TWO_JOINTS)
    text = bvh.dumps(m)
    again = bvh.loads(text)
    assert again.skeleton.names == m.skeleton.names
    assert again.skeleton.channels == m.skeleton.channels
    assert again.frame_time == m.frame_time
    assert "Frame Time: 0.0333333\n" in text
    np.testing.assert_allclose(again.skeleton.end_sites[1], [0, 5, 0])
    assert round_trip_error(m) < 1e-6


def test_save_is_atomic_and_readable(tmp_path):
    m = bvh.loads(TWO_JOINTS)
    out = tmp_path / "out.bvh"
    bvh.save(m, out)
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]  # no temp file left behind
    np.testing.assert_allclose(bvh.load(out).rotations, m.rotations, atol=1e-8)


@pytest.mark.parametrize("path", SAMPLE_BVHS, ids=lambda p: p.name)
def test_round_trip_samples(path):
    m = bvh.load(path)
    assert m.num_frames > 0
    assert round_trip_error(m) < 1e-4


def bandai_clips(archive: str, count: int):
    """The first `count` BVH members of a Bandai archive (stops reading there: dataset-2 is big)."""
    with tarfile.open(bandai_subset_dir() / archive, "r:xz") as tar:
        clips = []
        for member in tar:
            if member.name.endswith(".bvh"):
                clips.append((member.name.rsplit("/", 1)[-1], tar.extractfile(member).read()))
                if len(clips) == count:
                    break
    return clips


@pytest.mark.parametrize("archive", ["dataset-1.tar.xz", "dataset-2.tar.xz"])
def test_round_trip_bandai(archive):
    clips = bandai_clips(archive, 10)
    assert len(clips) == 10
    for name, data in clips:
        m = bvh.loads(data)
        # The Bandai rig animates every joint's translation: it must survive.
        assert m.translations is not None, name
        assert all(len(c) == 6 for c in m.skeleton.channels), name
        again = bvh.loads(bvh.dumps(m))
        np.testing.assert_allclose(again.translations, m.translations, atol=1e-5)
        assert round_trip_error(m) < 1e-4, name


def test_rotations_match_file_angles():
    """The parsed quaternions are the file's ZYX Euler angles, checked on a real sample."""
    path = SAMPLE_BVHS[0]
    m = bvh.load(path)
    text = path.read_text()
    first_frame = text.split("Frame Time:")[1].split("\n")[1].split()
    values = np.array(first_frame, dtype=float)
    j = 1  # LHipJoint: 3 channels right after the root's 6
    assert m.skeleton.channels[j] == ("Zrotation", "Yrotation", "Xrotation")
    expected = R.from_euler(values[6:9], "ZYX", degrees=True)
    assert R.angle_between(m.rotations[0, j], expected) < 1e-9


def test_round_trip_random_motion_every_order():
    """A motion that did not come from a file (random rotations, every Euler order)."""
    rng = np.random.default_rng(1)
    orders = R.EULER_ORDERS
    names = ("root",) + tuple(f"j_{o}" for o in orders)
    pos = ("Xposition", "Yposition", "Zposition")
    channels = [pos + ("Yrotation", "Xrotation", "Zrotation")]
    channels += [
        (pos if i % 2 else ()) + tuple(f"{a}rotation" for a in o) for i, o in enumerate(orders)
    ]
    skeleton = Skeleton(
        names=names,
        parents=np.arange(-1, len(orders)),
        offsets=rng.normal(size=(7, 3)),
        channels=tuple(channels),
        end_sites={6: np.array([0.0, 1.0, 0.0])},
    )
    frames = 50
    translations = skeleton.offsets + rng.normal(scale=0.1, size=(frames, 7, 3))
    animated = [j for j in range(7) if skeleton.has_position_channels(j)]
    fixed = [j for j in range(7) if j not in animated]
    translations[:, fixed] = skeleton.offsets[fixed]  # no channels to carry anything else
    motion = Motion(
        skeleton,
        R.normalize(rng.normal(size=(frames, 7, 4))),
        translations[:, 0],
        1 / 60,
        translations=translations,
    )
    # 1e-6 degree steps over a 7-joint chain: well inside the 1e-4 the product needs.
    assert round_trip_error(motion) < 1e-5
    again = bvh.loads(bvh.dumps(motion))
    assert again.skeleton.channels == skeleton.channels
    assert again.frame_time == motion.frame_time
    np.testing.assert_allclose(
        again.translations[:, animated], translations[:, animated], atol=1e-6
    )


def test_dumps_writes_children_depth_first():
    """A skeleton whose joints are not in depth-first order is written as a valid tree."""
    skeleton = Skeleton(
        names=("root", "a", "b", "a_child"),
        parents=np.array([-1, 0, 0, 1]),
        offsets=np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0.0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
    )
    rotations = R.from_axis_angle([0, 0, 1], np.array([[0.1, 0.2, 0.3, 0.4]]))
    motion = Motion(skeleton, rotations, np.zeros((1, 3)), 1 / 30)
    again = bvh.loads(bvh.dumps(motion))
    assert again.skeleton.names == ("root", "a", "a_child", "b")
    by_name = dict(zip(again.skeleton.names, forward_kinematics(again)[0][0], strict=True))
    for name, point in zip(skeleton.names, forward_kinematics(motion)[0][0], strict=True):
        np.testing.assert_allclose(by_name[name], point, atol=1e-6)
