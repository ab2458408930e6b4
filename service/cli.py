"""The `stylize` command. Each package adds its own subcommands through `register(subparsers)`."""

import argparse
import os
import sys
from importlib.metadata import PackageNotFoundError, version

from model import cli as model_cli
from motion import cli as motion_cli
from motion.errors import InputError
from pose2d import cli as pose2d_cli
from service import keys, serve_cli, worker_cli

# Packages that contribute subcommands, in --help order. Each imports its heavy modules
# inside its handlers (torch only in the training commands).
COMMAND_MODULES = [motion_cli, pose2d_cli, model_cli, serve_cli, worker_cli, keys]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stylize",
        description="Motion style transfer from video to animation (Aberman et al. 2020).",
    )
    parser.add_argument("--version", action="version", version=f"stylize {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def _version() -> str:
    try:
        return version("stylize")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader went away (`stylize bvh info F | head -1`): stop quietly, as a Unix
        # tool killed by SIGPIPE does; stdout goes to /dev/null so the exit flush cannot fail
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    except InputError as exc:
        print(f"stylize: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"stylize: error: {exc.strerror}: {exc.filename}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except ValueError as exc:  # a STYLIZE_* setting pydantic refused (service/settings.py)
        from pydantic import ValidationError

        if not isinstance(exc, ValidationError):
            raise
        print(f"stylize: error: {settings_problem(exc)}", file=sys.stderr)
        return 2


def settings_problem(exc) -> str:
    """A pydantic ValidationError of the settings as one line per setting, each naming it."""
    lines = []
    for error in exc.errors():
        message = str(error.get("msg", "")).removeprefix("Value error, ")
        name = "STYLIZE_" + "_".join(str(p) for p in error.get("loc", ())).upper()
        lines.append(message if name in message else f"{name}: {message}")
    return "; ".join(lines)


if __name__ == "__main__":
    sys.exit(main())
