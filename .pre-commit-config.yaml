# `.venv/bin/pre-commit install` once (`pip install -e '.[dev]'` brings pre-commit, ruff and
# mypy). Local hooks: they run .venv/bin's ruff and mypy (the versions the dev extra
# installed, no activated venv needed) with this repository's settings (pyproject.toml), and
# need no download. scripts/test.sh runs the same three checks.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      # The whole package code at once ([tool.mypy] files=), not only the staged files:
      # a change in one module can break its callers.
      - id: mypy
        name: mypy (motion, pose2d, model, service)
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
