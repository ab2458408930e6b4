"""docs/python-api.md's example runs as written (a notebook user's first cell)."""

import re

import numpy as np

from motion import bvh
from motion.paths import REPO_ROOT, samples_dir

DOC = REPO_ROOT / "docs" / "python-api.md"


def test_the_documented_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], str(DOC), "exec"), {"SAMPLES": samples_dir()})
    printed = capsys.readouterr().out
    assert "150 frames at 120 fps; up axis Y" in printed
    assert "frames used: [30, 121]" in printed
    assert "refused: strength:" in printed
    saved = bvh.load(tmp_path / "walk_old.bvh")
    assert saved.num_frames == 91 and (tmp_path / "walk_old.glb").stat().st_size > 1000
    assert np.isfinite(saved.rotations).all()
