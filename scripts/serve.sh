#!/usr/bin/env bash
# One command from a fresh clone to a running service on the bundled models (no torch).
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/pip install -q -e .
exec .venv/bin/stylize serve "$@"
