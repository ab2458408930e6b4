#!/usr/bin/env bash
# One command from a fresh clone to a running service on the bundled models (no torch).
# pip runs only when the venv is new or pyproject.toml (the dependencies) changed since the
# last install: .venv/.serve-installed holds the hash of the pyproject.toml it installed.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
STAMP=.venv/.serve-installed
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
WANT=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -x .venv/bin/stylize ] || [ "$(cat "$STAMP" 2>/dev/null)" != "$WANT" ]; then
    .venv/bin/pip install -q -e .
    echo "$WANT" >"$STAMP"
fi
exec .venv/bin/stylize serve "$@"
