"""The HTTP service: FastAPI app factory in service.app, `stylize serve` in service.serve_cli."""

from importlib import metadata

try:
    __version__ = metadata.version("stylize")
except metadata.PackageNotFoundError:  # running from a checkout that was never installed
    __version__ = "0.0.0+unknown"
