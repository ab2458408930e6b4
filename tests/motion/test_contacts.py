"""Foot contacts on real clips, in centimetre and metre units alike."""

import numpy as np

from motion import contacts
from motion.skeleton import Skeleton
from tests.motion.motion_data import XIA, bandai, xia


def scaled(motion, k):
    s = motion.skeleton
    skeleton = Skeleton(
        s.names, s.parents, s.offsets * k, s.channels, {j: v * k for j, v in s.end_sites.items()}
    )
    return motion.copy(
        skeleton=skeleton,
        root_translation=motion.root_translation * k,
        translations=None if motion.translations is None else motion.translations * k,
    )


def test_walk_alternates_feet():
    labels = contacts.foot_contacts(bandai("walk_normal_001"))
    assert labels.shape == (195, 4) and labels.dtype == bool
    left, right = labels[:, 0] | labels[:, 1], labels[:, 2] | labels[:, 3]
    for leg in (left, right):
        assert 0.35 < leg.mean() < 0.8
        assert np.count_nonzero(np.diff(leg.astype(int)) == 1) >= 4  # several steps
    assert (left | right).mean() > 0.9  # walking: some foot is nearly always down
    assert (left & right).mean() < 0.5


def test_run_has_flight_phases():
    labels = contacts.foot_contacts(bandai("run_normal_001"))
    assert (~labels.any(axis=1)).mean() > 0.2


def test_units_do_not_matter():
    for motion in (bandai("walk_normal_001"), xia(XIA[1])):
        labels = contacts.foot_contacts(motion)
        assert labels.any()
        for k in (0.01, 2.54):
            np.testing.assert_array_equal(contacts.foot_contacts(scaled(motion, k)), labels)


def test_skating_of_still_and_moving_feet():
    still = np.zeros((10, 2, 3))
    moving = still.copy()
    moving[:, :, 0] = np.arange(10)[:, None] * 0.5
    planted = np.ones((10, 2), dtype=bool)
    assert contacts.skating(still, planted, 0.1) == 0.0
    assert np.isclose(contacts.skating(moving, planted, 0.1), 5.0)


def test_no_contact_or_gap_inside_a_clip_is_shorter_than_a_tenth_of_a_second():
    from motion.gaps import runs

    for motion in (bandai("walk_normal_001"), bandai("run_normal_001"), *map(xia, XIA)):
        labels = contacts.foot_contacts(motion)
        shortest = round(contacts.SHORTEST / motion.frame_time)
        for column in labels.T:
            for flags in (column, ~column):  # contacts, and the gaps between them
                inner = [(a, b) for a, b in runs(flags) if a > 0 and b < len(column)]
                assert all(stop - start >= shortest for start, stop in inner)


def test_a_trembling_heel_does_not_break_its_stance():
    """A heel at the height limit for one frame mid-stance, and one frame of a swing that
    dips to the floor: one stance, one swing (at 30 fps, 0.1 s is 3 frames)."""
    t = 30
    feet = np.zeros((t, 1, 3))
    feet[12:, 0, 1] = 10.0  # stance 0-11, then the foot is up
    feet[5, 0, 1] = 0.5  # one trembling frame at the limit (0.06 x 5 = 0.3)
    feet[20, 0, 1] = 0.0  # one swing frame at floor height
    labels = contacts.contacts_from_positions(feet, 1 / 30, unit=5.0, speed=1e9)
    assert labels[:12, 0].all() and not labels[12:, 0].any()


def test_a_landing_cut_by_the_clip_end_stays():
    feet = np.full((30, 1, 3), 10.0)
    feet[:15, 0, 1] = 0.0  # a stance, a swing, then a landing on the last two frames
    feet[28:, 0, 1] = 0.0
    labels = contacts.contacts_from_positions(feet, 1 / 30, unit=5.0, speed=1e9)
    assert labels[:15, 0].all() and not labels[15:28, 0].any() and labels[28:, 0].all()
