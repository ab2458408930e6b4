"""Start-up cost: what the service imports before it can answer."""

import subprocess
import sys

from service.app import DEFERRED_IMPORTS, create_app, warm_up
from service.settings import Settings


def test_the_app_module_does_not_import_the_deferred_modules():
    # scipy.interpolate alone is ~0.6 s of CPU: it is imported on first use, not at start.
    check = (
        "import sys, service.app, service.serve_cli, service.cli; "
        f"print([m for m in {DEFERRED_IMPORTS!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_warm_up_builds_the_schema_and_imports_them(tmp_path):
    app = create_app(Settings(data_dir=tmp_path))
    assert app.openapi_schema is None  # not built by create_app: it is not in the time to ready
    warm_up(app)
    assert app.openapi_schema is not None and "/transfer" in app.openapi_schema["paths"]
    assert all(name in sys.modules for name in DEFERRED_IMPORTS)
