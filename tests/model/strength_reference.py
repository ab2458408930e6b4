"""The reference outputs at strengths 0, 0.5 and 1 that tests/model/test_exaggeration.py
holds the transfer to: made with the code from before strength could exceed 1, so that
allowing exaggeration provably changed nothing at or below 1.

    .venv/bin/python -m tests.model.strength_reference     # rewrite strength_reference.npz

The file records the bundled model's files' sha256; a retrained bundled model makes other
outputs, and the test then asks for the file to be rewritten (with the code of the day).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from model import api
from motion.skeleton import Motion

REFERENCE = Path(__file__).with_name("strength_reference.npz")
STRENGTHS = (0.0, 0.5, 1.0)
STYLE = "sad"
EVERY = 3  # frames kept of each output: equal on every third frame is equal enough
MODEL_FILES = (
    "content_encoder.onnx",
    "decoder.onnx",
    "style_encoder_3d.onnx",
    "stats.npz",
    "styles.json",
)


def model_sha(stylizer) -> str:
    """sha256 over the bundled model's files a BVH transfer reads."""
    digest = hashlib.sha256()
    folder = Path(stylizer.model_dir)
    for name in MODEL_FILES:
        digest.update((folder / name).read_bytes())
    return digest.hexdigest()


def contents() -> dict[str, Motion]:
    """A Xia sample (another actor, another rig) and a Bandai walk (the training actor)."""
    from tests.motion.motion_data import bandai, xia

    return {"xia_neutral": xia("xia_neutral_16_000.bvh"), "bandai_walk": bandai("walk_normal_001")}


def outputs(stylizer) -> dict[str, np.ndarray]:
    """{clip/strength/rotations|root: array} of the default transfer in STYLE without the
    foot cleanup (which strength does not reach, and which changes on its own), float32,
    on every EVERY-th frame."""
    found = {}
    for name, motion in contents().items():
        for s in STRENGTHS:
            out, _ = api.stylize(motion, STYLE, stylizer=stylizer, strength=s, foot_fix=False)
            found[f"{name}/{s:g}/rotations"] = out.rotations[::EVERY].astype(np.float32)
            found[f"{name}/{s:g}/root"] = out.root_translation[::EVERY].astype(np.float32)
    return found


def main() -> None:
    from model.runtime.inference import Stylizer

    stylizer = Stylizer.load(threads=1)
    np.savez_compressed(REFERENCE, model_sha=model_sha(stylizer), **outputs(stylizer))
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
