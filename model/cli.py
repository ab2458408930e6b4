"""The model's `stylize` subcommands. service/cli.py calls register(subparsers).

Each group of commands lives in its own module with its own register function:
model/train_cli.py (data prepare, train) and model/transfer_cli.py (transfer, style-code,
evaluate). No module here imports torch at import time: the service must never import it.
"""

from __future__ import annotations

import importlib

COMMAND_MODULES = ("model.training.cli", "model.runtime.cli")


def register(subparsers) -> None:
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # not written yet
                continue
            raise
        module.register(subparsers)
