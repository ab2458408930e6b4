"""Start-up cost: what the service imports before it can answer."""

import subprocess
import sys

from service.app import DEFERRED_IMPORTS, warm_up


def test_the_app_module_does_not_import_the_deferred_modules():
    # scipy.interpolate alone is ~0.6 s of CPU: it is imported on first use, not at start.
    check = (
        "import sys, service.app, service.serve_cli, service.cli; "
        f"print([m for m in {DEFERRED_IMPORTS!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_warm_up_imports_them():
    warm_up()
    assert all(name in sys.modules for name in DEFERRED_IMPORTS)
