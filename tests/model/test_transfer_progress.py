"""A single transfer says on stderr which stage it is in, as each starts: by default only
where stderr is a terminal (silent in pipes, logs and these tests); --progress and
--no-progress force it."""

import re

import pytest

from model import cli as model_cli
from service.cli import main
from tests.service.test_api import XIA

STAGE = re.compile(r"^stylize: \d+\.\d s: (.+)$", re.M)


def _stages(capsys, tmp_path, *flags: str) -> list[str]:
    out = tmp_path / "out.bvh"
    argv = ["transfer", "--content", str(XIA), "--style-name", "proud", "-o", str(out)]
    assert main([*argv, *flags]) == 0
    return STAGE.findall(capsys.readouterr().err)


def test_silent_by_default_when_stderr_is_not_a_terminal(capsys, tmp_path):
    assert _stages(capsys, tmp_path) == []


@pytest.fixture
def terminal(monkeypatch):
    monkeypatch.setattr(model_cli, "_stderr_is_tty", lambda: True)


def test_stages_on_a_terminal(terminal, capsys, tmp_path):
    assert _stages(capsys, tmp_path) == [
        "loading the model",
        "reading the style",
        "reading the content",
        "transferring 150 frames",
        f"writing {tmp_path / 'out.bvh'}",
    ]


def test_no_progress_silences_a_terminal(terminal, capsys, tmp_path):
    assert _stages(capsys, tmp_path, "--no-progress") == []


def test_progress_forces_the_stages_in_a_pipe(capsys, tmp_path):
    assert _stages(capsys, tmp_path, "--progress")[-1].startswith("writing")


def test_style_code_stages(terminal, capsys, tmp_path):
    argv = ["style-code", "--bvh", str(XIA), "-o", str(tmp_path / "code.json")]
    assert main(argv) == 0
    assert STAGE.findall(capsys.readouterr().err) == ["loading the model", "reading the style"]
