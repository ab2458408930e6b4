# `pre-commit install` once (from the activated .venv: `pip install -e '.[dev]'` brings
# pre-commit, ruff and mypy). Local hooks: they run the versions the dev extra installed,
# with this repository's settings (pyproject.toml), and need no download.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      # The whole package code at once ([tool.mypy] files=), not only the staged files:
      # a change in one module can break its callers.
      - id: mypy
        name: mypy (motion, pose2d, model, service)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
