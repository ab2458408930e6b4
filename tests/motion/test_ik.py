"""Two-bone leg IK and the foot-contact cleanup, on real walks with injected foot sliding."""

import numpy as np
import pytest

from motion import contacts, foot_cleanup, ik, rigs
from motion import rotations as R
from motion.kinematics import forward_kinematics
from tests.motion.motion_data import XIA, bandai, xia


def test_two_bone_ik_reaches_reachable_targets():
    rng = np.random.default_rng(0)
    clip = bandai("walk_normal_001")
    pos, glob = forward_kinematics(clip)
    hip, knee, ankle = (rigs.CANONICAL.index(n) for n in ("UpperLeg_L", "LowerLeg_L", "Foot_L"))
    a = np.linalg.norm(pos[:, knee] - pos[:, hip], axis=-1)
    b = np.linalg.norm(pos[:, ankle] - pos[:, knee], axis=-1)
    direction = R.normalize(rng.normal(size=(clip.num_frames, 4)))[:, 1:]
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    reach = rng.uniform(np.abs(a - b) + 1, a + b - 1)
    target = pos[:, hip] + reach[:, None] * direction
    thigh, shin = ik.two_bone_ik(
        pos[:, hip], pos[:, knee], pos[:, ankle], target, glob[:, hip], glob[:, knee]
    )
    offsets = clip.translations[0]  # Bandai animates bone lengths (by ~1e-5 cm)
    new_knee = pos[:, hip] + R.rotate(thigh, offsets[knee])
    new_ankle = new_knee + R.rotate(shin, offsets[ankle])
    np.testing.assert_allclose(new_ankle, target, atol=1e-4)
    # Out of reach: as close as a straight leg gets.
    far = pos[:, hip] + 2 * (a + b)[:, None] * direction
    thigh, shin = ik.two_bone_ik(
        pos[:, hip], pos[:, knee], pos[:, ankle], far, glob[:, hip], glob[:, knee]
    )
    got = pos[:, hip] + R.rotate(thigh, offsets[knee]) + R.rotate(shin, offsets[ankle])
    np.testing.assert_allclose(np.linalg.norm(got - pos[:, hip], axis=-1), a + b, rtol=1e-5)


def slide(motion, amount=0.04):
    """The motion with its whole body drifting (hence its feet sliding) by `amount` leg
    lengths, as a network's output does."""
    unit = rigs.leg_length(motion.skeleton)
    t = np.arange(motion.num_frames) * motion.frame_time
    drift = unit * np.stack(
        [
            amount * np.sin(2 * np.pi * t / 0.9),
            0 * t,
            0.75 * amount * np.sin(2 * np.pi * t / 1.3 + 1),
        ],
        axis=-1,
    )
    out = motion.copy()
    if out.translations is not None:
        out.translations[:, rigs.joint_map(motion.skeleton)["Hips"]] += drift
    else:
        out.root_translation += drift
    return out


def skating(motion, labels):
    found = rigs.joint_map(motion.skeleton)
    feet = [found[n] for n in rigs.FOOT_JOINTS]
    pos = forward_kinematics(motion)[0][:, feet]
    return contacts.skating(pos, labels, motion.frame_time) / rigs.leg_length(motion.skeleton)


@pytest.mark.parametrize("source", ["walk_normal_001", "walk_old_001", *XIA])
def test_cleanup_removes_foot_skating(source):
    content = bandai(source) if source.startswith("walk") else xia(source)
    labels = contacts.foot_contacts(content)
    output = slide(content)
    fixed = foot_cleanup.fix_foot_contacts(output, labels)
    before, after = skating(output, labels), skating(fixed, labels)
    assert before > 0.1  # leg lengths per second: the injected sliding is there
    assert after <= 0.1 * before
    # Only the legs move: the upper body and the root are the output's.
    found = rigs.joint_map(content.skeleton)
    upper = [found[n] for n in ("Head", "Hand_L", "Hand_R", "Chest")]
    np.testing.assert_allclose(
        forward_kinematics(fixed)[0][:, upper], forward_kinematics(output)[0][:, upper], atol=1e-9
    )


def test_cleanup_does_not_pop_at_contact_boundaries():
    content = bandai("walk_normal_001")
    labels = contacts.foot_contacts(content)
    output = slide(content)
    fixed = foot_cleanup.fix_foot_contacts(output, labels)
    pos_out = forward_kinematics(output)[0][:, list(rigs.FEET)]
    pos_fix = forward_kinematics(fixed)[0][:, list(rigs.FEET)]
    # Frame-to-frame foot jumps stay within what the output itself does, plus a little.
    jump_out = np.linalg.norm(np.diff(pos_out, axis=0), axis=-1).max()
    jump_fix = np.linalg.norm(np.diff(pos_fix, axis=0), axis=-1).max()
    assert jump_fix < 1.2 * jump_out


def test_cleanup_rejects_wrong_label_shapes():
    with pytest.raises(ValueError):
        foot_cleanup.fix_foot_contacts(xia(XIA[0]), np.zeros((3, 4), dtype=bool))


@pytest.mark.parametrize("source", XIA)
def test_cleanup_of_planted_feet_adds_no_jitter(source):
    """A clip whose feet already stand still where its contacts say: the cleanup may move
    them a little, but must not put a jerk into every step (HF share of joint velocity above
    5 Hz, motion.metrics, at the model's 30 fps on the canonical rig)."""
    from motion import metrics
    from motion.resample import resample

    content = rigs.to_canonical(resample(xia(source), 30))
    fixed = foot_cleanup.fix_foot_contacts(content, contacts.foot_contacts(content))
    assert metrics.figures(fixed).hf <= metrics.figures(content).hf + 0.01
    assert metrics.mpjpe(content, fixed) < 0.005


@pytest.mark.parametrize("source", ["walk_normal_001", "walk_old_001"])
def test_cleanup_of_sliding_feet_adds_little_jitter(source):
    """Where a heel lifts and the toes' pin takes over from the ankle's, the two pins ask
    for different ankle positions; the cleanup eases the difference in over a few frames
    instead of jumping the leg in one frame (which took the HF share of these clips from
    0.009-0.011 to 0.026-0.032, and of the model's outputs 3x)."""
    from motion import metrics
    from motion.resample import resample

    content = rigs.to_canonical(resample(bandai(source), 30))
    labels = contacts.foot_contacts(content)
    assert (labels[:, 1] & ~labels[:, 0]).any()  # the walk has heel-off frames
    output = slide(content)
    fixed = foot_cleanup.fix_foot_contacts(output, labels)
    assert metrics.figures(fixed).hf <= metrics.figures(output).hf + 0.012


def test_a_nearly_straight_leg_bends_about_its_hinge():
    """A straight leg's bending plane is noise: told to shorten, the leg bent about it
    (here: sideways); given the knee's hinge (the body's left, for a knee that bends
    forward), the knee goes forward."""
    n = 4
    hip = np.zeros((n, 3))
    knee = np.tile([0.3, -40.0, -0.2], (n, 1))  # a hair to the left and back: noise
    ankle = np.tile([0.0, -80.0, 0.0], (n, 1))
    target = np.tile([0.0, -72.0, 0.0], (n, 1))  # 90% of the leg's reach
    ident = R.identity((n,))
    hinge = np.tile([1.0, 0.0, 0.0], (n, 1))
    offsets = (knee - hip, ankle - knee)

    def new_knee(**kw):
        thigh, _ = ik.two_bone_ik(hip, knee, ankle, target, ident, ident, **kw)
        return R.rotate(thigh, offsets[0])

    plain, steered = new_knee(), new_knee(hinge=hinge)
    assert abs(plain[0, 2]) < abs(plain[0, 0])  # the noise's plane: mostly sideways
    assert steered[0, 2] > 15.0 and abs(steered[0, 0]) < 5.0  # forward, as knees bend
    # A zero hinge keeps the leg's own plane.
    np.testing.assert_allclose(new_knee(hinge=0 * hinge), plain, atol=1e-9)


def test_the_knee_hinge_is_read_from_the_motion_with_its_sign():
    """_own_hinge, the axis the cleanup bends a straight knee about: on a walk it is the
    rig's own knee axis (the rest-pose hinge where the rest leg is bent), sign included,
    and the knee bent backwards (the same walk with every knee bend mirrored) flips it."""
    from motion.resample import resample

    walk = rigs.to_canonical(resample(bandai("walk_normal_001"), 30))
    hip, knee, ankle = (rigs.CANONICAL.index(n) for n in ("UpperLeg_L", "LowerLeg_L", "Foot_L"))
    pos, glob = forward_kinematics(walk)
    own = foot_cleanup._own_hinge(pos, glob, hip, knee, ankle)
    assert own is not None and abs(np.linalg.norm(own) - 1) < 1e-9
    # In the thigh's frame, the bent knee's leg-plane normals agree with it frame by frame.
    normals = R.rotate(
        R.inverse(glob[:, hip]), np.cross(pos[:, knee] - pos[:, hip], pos[:, ankle] - pos[:, knee])
    )
    bent = np.linalg.norm(normals, axis=-1) > 0.3 * np.linalg.norm(normals, axis=-1).max()
    assert (normals[bent] @ own > 0).mean() > 0.95
    # Mirrored bends (positions reflected through the hip-ankle line) give the opposite axis.
    line = pos[:, ankle] - pos[:, hip]
    line /= np.linalg.norm(line, axis=-1, keepdims=True)
    rel = pos[:, knee] - pos[:, hip]
    along = np.sum(rel * line, axis=-1, keepdims=True) * line
    mirrored = pos.copy()
    mirrored[:, knee] = pos[:, hip] + 2 * along - rel
    flipped = foot_cleanup._own_hinge(mirrored, glob, hip, knee, ankle)
    assert flipped is not None and flipped @ own < -0.9


def test_a_zero_hinge_on_a_straight_leg_still_reaches():
    n = 2
    hip = np.zeros((n, 3))
    knee, ankle = np.tile([0, -40.0, 0], (n, 1)), np.tile([0, -80.0, 0], (n, 1))
    target = np.tile([0.0, -72.0, 0.0], (n, 1))
    ident = R.identity((n,))
    left = np.tile([1.0, 0.0, 0.0], (n, 1))
    thigh, shin = ik.two_bone_ik(hip, knee, ankle, target, ident, ident, left, hinge=0 * left)
    new_knee = R.rotate(thigh, knee - hip)
    new_ankle = new_knee + R.rotate(shin, ankle - knee)
    np.testing.assert_allclose(new_ankle, target, atol=1e-6)


def test_soft_reach_is_the_distance_until_the_last_share_then_eases_to_the_reach():
    reach, soft = 80.0, 0.01
    d = np.linspace(10.0, 90.0, 8001)
    got = ik.soft_reach(d, reach, soft)
    start = reach * (1 - soft)
    np.testing.assert_array_equal(got[d <= start], d[d <= start])
    assert np.all(got < reach) and np.all(np.diff(got) > 0)  # never straight, monotonic
    slope = np.diff(got) / np.diff(d)
    step = d[1] - d[0]
    # no kink where the easing starts: the slope turns by at most its curvature, 1/width
    assert np.abs(np.diff(slope)).max() <= 1.01 * step / (reach * soft)
    # the most it stops short of the hard limit: 1/e of the soft share of the reach
    assert np.isclose((np.minimum(d, reach) - got).max(), reach * soft / np.e, rtol=1e-3)


def test_two_contacts_with_a_short_gap_hand_over_smoothly():
    """A foot sliding 2 cm a frame, planted twice with five frames between: the eases of
    the two pins meet in the gap and share it; taking the larger one switched from one
    pin's offset to the other's in one frame (6.8 cm/frame^2 here, against 2.9)."""
    n = 40
    path = np.zeros((n, 3))
    path[:, 0] = np.arange(n) * 2.0
    planted = np.zeros(n, bool)
    planted[5:15] = planted[20:30] = True
    offset, weight = foot_cleanup._pin_offsets(path, planted, 4)
    goal = path + offset
    np.testing.assert_allclose(goal[5:15, 0], goal[5, 0])  # each pin holds
    np.testing.assert_allclose(goal[20:30, 0], goal[20, 0])
    assert np.abs(np.diff(goal[:, 0], 2)).max() < 3.5
    assert np.all((weight[15:20] > 0) & (weight[15:20] < 1))  # the gap is eased all through


@pytest.mark.parametrize("source", ["walk_normal_001", "walk_old_001"])
def test_cleanup_of_a_leg_pinned_nearly_straight_keeps_the_knee_smooth(source, monkeypatch):
    """The output's hips a little higher than the content's: the pins at the content's
    foot heights need the stance leg nearly straight, where a hard IK limit snaps the knee
    between bent and straight as the hips move. The soft reach takes most of that out of
    the knees' energy above 5 Hz (here 0.105 -> 0.071 and 0.185 -> 0.075)."""
    from motion import metrics
    from motion.resample import resample

    content = rigs.to_canonical(resample(bandai(source), 30))
    labels = contacts.foot_contacts(content)
    heights = forward_kinematics(content)[0][:, list(rigs.FEET), 1]
    output = content.copy()
    output.translations[:, rigs.HIPS, 1] += 0.02 * rigs.leg_length(content.skeleton)
    names = content.skeleton.names
    knees = [names.index("LowerLeg_L"), names.index("LowerLeg_R")]

    def knee_hf(motion):
        loc = metrics.motion_local(motion)[:, knees]
        v = np.diff(loc, axis=0) * 30
        f = np.fft.rfftfreq(len(v), 1 / 30)
        e = np.abs(np.fft.rfft(v - v.mean(0), axis=0)) ** 2
        return e[f > 5].sum() / e.sum()

    soft = knee_hf(foot_cleanup.fix_foot_contacts(output, labels, heights=heights))
    monkeypatch.setattr(foot_cleanup, "SOFT_REACH", 0.0)
    hard = knee_hf(foot_cleanup.fix_foot_contacts(output, labels, heights=heights))
    assert soft < 0.8 * hard


def test_the_soft_reach_leaves_frames_without_a_pin_alone():
    """The soft reach follows the pin's weight: on frames no pin acts on (beyond the eases)
    the ankle stays exactly where the motion has it, though the knee's hinge still turns
    the leg's plane there (at full share the walk's nearly straight legs lost up to 0.25
    cm there)."""
    from motion.resample import resample

    content = rigs.to_canonical(resample(bandai("walk_normal_001"), 30))
    labels = contacts.foot_contacts(content)
    fixed = foot_cleanup.fix_foot_contacts(content, labels)
    before, after = forward_kinematics(content)[0], forward_kinematics(fixed)[0]
    checked = 0
    for side, cols in (("L", [0, 1]), ("R", [2, 3])):
        free = foot_cleanup._widen(labels[:, cols].any(axis=1), 4) == 0
        ankle = rigs.CANONICAL.index(f"Foot_{side}")
        np.testing.assert_allclose(after[free, ankle], before[free, ankle], atol=1e-4)
        checked += free.sum()
    assert checked > 10
