"""The training commands refuse, in one line with exit 2 and before importing torch, a
missing prepared data cache (naming it and the command that makes it) and a train-2d -o
into the bundled model's folder."""

import pytest

from model.runtime.inference import BUNDLED_DIR
from service.cli import main


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["evaluate", "--videos", "clips"], "--data"),
        (["evaluate", "--quick"], "--data"),
        (["train-2d", "--run-dir", "RUN"], "--data"),
        (["data", "spread"], "--cache"),
        (["export", "ckpt.pt", "-o", "out", "--library", "cache/bandai.npz"], "--library"),
    ],
)
def test_a_missing_cache_is_named_with_the_command_that_makes_it(
    argv, flag, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)  # no cache/bandai.npz here
    assert main([a.replace("RUN", str(tmp_path / "run")) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"stylize: error: {flag}: no prepared data at cache/bandai.npz")
    assert "`stylize data prepare --output cache/bandai.npz`" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("output", [str(BUNDLED_DIR), "model/bundled", "model/bundled/"])
def test_train_2d_refuses_to_overwrite_the_bundled_model(output, monkeypatch, capsys):
    monkeypatch.chdir(BUNDLED_DIR.parent.parent)
    assert main(["train-2d", "-o", output, "--data", "missing.npz"]) == 2
    err = capsys.readouterr().err
    assert "bundled model's folder" in err and "--overwrite-bundled" in err


def test_train_2d_overwrite_bundled_lifts_the_refusal(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = ["train-2d", "-o", str(BUNDLED_DIR), "--overwrite-bundled", "--data", "missing.npz"]
    assert main(argv) == 2  # past the refusal, stopped by the missing cache
    assert "--data: no prepared data at missing.npz" in capsys.readouterr().err
