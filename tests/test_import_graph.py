"""The package structure: no import cycles, torch only under model/training/, and the
service, pose2d and motion reach the model through model.runtime (and model.pipeline) only."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts" / "import_graph.py")
import_graph = importlib.util.module_from_spec(spec)
spec.loader.exec_module(import_graph)

# `stylize` is one command line for serving and training: its builder may register the
# training commands (which import torch inside their handlers only).
COMMAND_LINES = {"service.cli", "model.cli"}


@pytest.fixture(scope="module")
def edges():
    """The import graph of the checkout, parsed once for the module."""
    return import_graph.graph()


def test_no_import_cycles(edges):
    assert import_graph.cycles(edges) == []


def test_torch_only_under_model_training():
    importers = import_graph.torch_importers()
    assert importers, "the scan found no torch import at all"
    outside = [m for m in importers if not m.startswith("model.training")]
    assert outside == []


def test_only_training_imports_training(edges):
    users = sorted(
        a
        for a, targets in edges.items()
        if not a.startswith("model.training")
        and a not in COMMAND_LINES
        and any(t.startswith("model.training") for t in targets)
    )
    assert users == []


def test_runtime_needs_neither_pose2d_nor_the_service(edges):
    runtime = {a: t for a, t in edges.items() if a.startswith("model.runtime")}
    assert runtime, "no model.runtime modules found"
    for module, targets in runtime.items():
        assert not [t for t in targets if t.split(".")[0] in ("pose2d", "service")], module


LAYERS = ("motion", "pose2d", "model", "service")


def test_no_import_goes_up_a_layer(edges):
    """motion < pose2d < model < service: a module imports its own layer and those below."""
    rank = {name: i for i, name in enumerate(LAYERS)}
    layer = lambda module: rank.get(module.split(".")[0])  # noqa: E731
    up = sorted(
        (a, t)
        for a, targets in edges.items()
        if a not in COMMAND_LINES and layer(a) is not None
        for t in targets
        if layer(t) is not None and layer(t) > layer(a)
    )
    assert up == []
