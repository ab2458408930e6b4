"""No joint under the floor and no spike at the contacts' edges, on the real samples through
the bundled model: each preset rig (the Xia clip renamed into every naming convention, the
Bandai rig), at strength 0 and 1, with a style timeline and with variations."""

import numpy as np
import pytest

from model import pipeline
from model.options import TransferOptions
from motion import rigs
from motion.contacts import foot_contacts
from motion.floor import floor_of
from motion.kinematics import forward_kinematics
from tests.motion import variants as V
from tests.motion.motion_data import bandai, xia


def rig_clip(rig: str):
    neutral = xia("xia_neutral_16_000.bvh")
    tables = {"unreal": V.UNREAL, "rigify": V.RIGIFY, "mocapbank": V.MOCAPBANK,
              "biovision": V.BIOVISION}  # fmt: skip
    if rig == "cmu":
        return neutral
    if rig == "mixamo":
        return V.with_fingers(neutral)
    if rig == "bandai":
        return bandai("walk_normal_001")
    return V.renamed(neutral, tables[rig])


def deepest(out, content) -> float:
    """How far (body heights) the output's lowest joint goes under the content's floor."""
    floor, height = floor_of(content)
    return float((floor - forward_kinematics(out)[0][..., 1].min()) / height)


@pytest.mark.parametrize(
    "rig", ["cmu", "mixamo", "unreal", "rigify", "mocapbank", "biovision", "bandai"]
)
@pytest.mark.parametrize("strength", [0.0, 1.0])
def test_no_joint_under_the_floor(stylizer, rig, strength):
    clip = rig_clip(rig)
    assert rigs.recognise(clip.skeleton) == rig
    style = pipeline.library_style(stylizer, "elderly")
    out, _ = pipeline.transfer(stylizer, clip, style, TransferOptions(strength=strength))
    assert deepest(out, clip) <= 0.01


def test_no_joint_under_the_floor_with_a_timeline_and_variations(stylizer):
    sad, proud = (pipeline.library_style(stylizer, s) for s in ("sad", "proud"))
    long = bandai("walk_old_001")
    timeline = [pipeline.TimedStyle(0.0, sad), pipeline.TimedStyle(long.duration / 2, proud)]
    out, _ = pipeline.transfer(stylizer, long, timeline)
    assert deepest(out, long) <= 0.01
    clip = xia("xia_angry_13_000.bvh")  # whose stylized feet went 5 % H under before
    for out, _ in pipeline.iter_variations(stylizer, clip, sad, count=2):
        assert deepest(out, clip) <= 0.01


def edge_acceleration(motion, contacts) -> float:
    """p90 over the content's contact edges of the pinned joint's peak acceleration within
    7 frames of the edge, at 30 fps, in body heights / s^2."""
    found = rigs.joint_map(motion.skeleton)
    joints = [found.get(n, found[n.replace("Toes", "Foot")]) for n in rigs.FOOT_JOINTS]
    step = max(1, round(motion.fps / 30))
    pos = forward_kinematics(motion)[0][::step, joints]
    height = np.median(np.ptp(forward_kinematics(motion)[0][..., 1], axis=1))
    acc = np.linalg.norm(np.diff(pos, 2, axis=0), axis=-1) / (step * motion.frame_time) ** 2
    c = contacts[::step]
    peaks = [
        acc[e - 7 : e + 6, k].max()
        for k in range(4)
        for e in np.flatnonzero(np.diff(c[:, k].astype(int))) + 1
        if 7 <= e <= len(c) - 7
    ]
    return float(np.percentile(peaks, 90)) / height


@pytest.mark.parametrize("clip", ["xia_neutral_16_000.bvh", "xia_old_13_000.bvh"])
def test_pinned_feet_do_not_spike_at_contact_edges(stylizer, clip):
    """Before the eased pins: 60 and 40 H/s^2 here against the content's 23 and 24."""
    content = xia(clip)
    contacts = foot_contacts(content)
    out, _ = pipeline.transfer(stylizer, content, pipeline.library_style(stylizer, "elderly"))
    assert edge_acceleration(out, contacts) <= 1.25 * edge_acceleration(content, contacts)
