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
