"""scripts/serve.sh installs only when the venv is new or pyproject.toml changed."""

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _fake_checkout(tmp_path: Path) -> Path:
    """A checkout with serve.sh, a pyproject.toml and a venv whose pip and stylize log calls."""
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "serve.sh", tmp_path / "scripts" / "serve.sh")
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "x"\n')
    bin_dir = tmp_path / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    log = tmp_path / "calls.log"
    for name in ("python", "pip", "stylize"):
        script = bin_dir / name
        script.write_text(f'#!/bin/sh\necho "{name} $*" >> "{log}"\n')
        script.chmod(0o755)
    return tmp_path


def _serve(checkout: Path) -> list[str]:
    log = checkout / "calls.log"
    log.unlink(missing_ok=True)
    subprocess.run(["bash", str(checkout / "scripts" / "serve.sh"), "--port", "9"], check=True)
    return log.read_text().splitlines()


def test_serve_installs_once_then_only_when_the_dependencies_change(tmp_path):
    checkout = _fake_checkout(tmp_path)
    assert _serve(checkout) == ["pip install -q -e .", "stylize serve --port 9"]
    assert _serve(checkout) == ["stylize serve --port 9"]  # nothing changed: straight to serve
    (checkout / "pyproject.toml").write_text('[project]\nname = "x"\ndependencies = ["y"]\n')
    assert _serve(checkout) == ["pip install -q -e .", "stylize serve --port 9"]
    assert _serve(checkout) == ["stylize serve --port 9"]


def test_serve_installs_when_the_venv_lacks_the_command(tmp_path):
    checkout = _fake_checkout(tmp_path)
    _serve(checkout)
    (checkout / ".venv" / "bin" / "stylize").unlink()
    calls = subprocess.run(
        ["bash", str(checkout / "scripts" / "serve.sh")], capture_output=True, text=True
    )
    # pip is called again (the fake one installs nothing, so exec then fails)
    assert "pip install -q -e ." in (checkout / "calls.log").read_text()
    assert calls.returncode != 0
