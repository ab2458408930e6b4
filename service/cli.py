"""The `stylize` command. Each package adds its own subcommands through `register(subparsers)`."""

import argparse
import importlib
import sys

from motion.errors import InputError

# Packages that contribute subcommands, in --help order. Imported lazily inside their
# handlers where heavy (torch is only imported by training commands).
COMMAND_MODULES = ["motion.cli", "pose2d.cli", "model.cli", "service.serve_cli"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stylize",
        description="Motion style transfer from video to animation (Aberman et al. 2020).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # that part of the product is not built yet
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"stylize: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"stylize: error: {exc.strerror}: {exc.filename}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
