"""The posture figures of the evaluation's part 6: leans measured at the same body points on
every rig, and the lean the training data itself gives each style (no torch needed)."""

from types import SimpleNamespace

import numpy as np

from model.training.user_view import role_leans, training_walk_leans
from motion import bvh
from motion import metrics as M
from motion.paths import samples_dir
from motion.rigs import to_canonical


def test_leans_by_role_agree_across_rigs_where_the_metric_does_not():
    content = bvh.load(samples_dir() / "bvh" / "xia_neutral_16_000.bvh")
    canonical = to_canonical(content)
    cmu, bandai = role_leans(content), role_leans(canonical)
    for role in ("Chest", "Neck", "Head"):
        assert abs(cmu[role] - bandai[role]) < 1.0, role
    # The metric's "neck" is the CMU rig's Neck, at the base of its chest (zero offset from
    # Spine1), and the Bandai rig's Neck, at the top of it: two different points.
    assert abs(M.figures(content).lean_deg - cmu["Chest"]) < 0.5
    assert abs(M.figures(canonical).lean_deg - bandai["Neck"]) < 0.5


def _standing(lean_deg: float, frames: int = 60) -> np.ndarray:
    """(T, 6, 3) a figure facing +Z whose neck leans forward by lean_deg over the hips."""
    a = np.radians(lean_deg)
    pose = np.array(
        [
            [0, 1.0, 0],  # Hips
            [0, 1.0 + 0.5 * np.cos(a), 0.5 * np.sin(a)],  # Neck
            [0.1, 1.0, 0],  # UpperLeg_L
            [-0.1, 1.0, 0],  # UpperLeg_R
            [0.2, 1.4, 0],  # UpperArm_L
            [-0.2, 1.4, 0],  # UpperArm_R
        ]
    )
    walk = np.repeat(pose[None], frames, 0)
    walk[:, :, 2] += np.linspace(0, 2, frames)[:, None]  # walking forward
    walk[:, 4:, 1] += 0.02 * np.sin(np.linspace(0, 12, frames))[:, None]  # swinging arms
    return walk


def test_training_walk_leans_are_each_styles_lean_over_the_normal_walks():
    clips = [
        ("walk", "normal", "dataset-1", 0.0),
        ("walk-left", "sad", "dataset-1", 15.0),
        ("walk", "sad", "dataset-2", 5.0),
        ("bow", "sad", "dataset-1", 60.0),  # not a walk: left out
        ("walk", "normal", "dataset-2", 0.0),
    ]
    positions = np.concatenate([_standing(lean) for *_, lean in clips])
    prepared = SimpleNamespace(
        meta={
            "joints": ["Hips", "Neck", "UpperLeg_L", "UpperLeg_R", "UpperArm_L", "UpperArm_R"],
            "fps": 30,
            "clips": [
                {"content": c, "style": s, "dataset": d, "frames": 60} for c, s, d, _ in clips
            ],
        },
        positions=positions,
    )
    leans = training_walk_leans(prepared)
    assert set(leans) == {"sad"}
    assert abs(leans["sad"]["dataset-1"] - 15) < 0.5
    assert abs(leans["sad"]["dataset-2"] - 5) < 0.5
    assert abs(leans["sad"]["all"] - 10) < 0.5  # pooled by frames
