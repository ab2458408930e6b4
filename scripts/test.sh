#!/usr/bin/env bash
# One command from a fresh clone to a full test run: installs everything, then runs pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
# torch first: 2.13.0 is the CPU build on disk; anything later would pull a CUDA build.
.venv/bin/pip install -q torch==2.13.0
.venv/bin/pip install -q -e '.[train,dev]'

# Headless Chromium for the browser test of the web page (Debian packages).
if ! command -v chromium >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null
fi
# Blender, for the test that its glTF importer reads the glTF output (tests/motion/test_gltf.py).
if ! command -v blender >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
        blender python3-numpy >/dev/null
fi

# three.js and the Khronos glTF validator, pinned by tests/js/package-lock.json, for the
# glTF output's loading test (tests/motion/test_gltf.py).
if command -v npm >/dev/null 2>&1; then
    (cd tests/js && npm ci --silent --no-audit --no-fund)
fi

# PostgreSQL, Redis and RabbitMQ for the scale-out tests (tests/service/conftest.py).
./scripts/start-servers.sh

# The checks pre-commit runs (.pre-commit-config.yaml), so CI enforces them too.
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/mypy
.venv/bin/python -m pytest "$@"
