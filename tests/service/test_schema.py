"""The contract: openapi.yaml is the served schema, and no generated request gets a 5xx."""

import json
import re
import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
import yaml
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error

from service.app import create_app
from service.settings import Settings

# xdist_group: one test process for the module, as the last test counts the requests the
# generated ones made.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("schema")]

OPENAPI = Path(__file__).resolve().parents[2] / "openapi.yaml"


def test_openapi_yaml_is_the_served_schema(tmp_path):
    app = create_app(Settings(data_dir=tmp_path))
    with TestClient(app) as client:
        served = client.get("/openapi.json").json()
    written = yaml.safe_load(OPENAPI.read_text())
    assert written == json.loads(json.dumps(served)), (
        "openapi.yaml is stale: run `python -m service.openapi_dump > openapi.yaml`"
    )


def test_schema_documents_every_route_with_examples():
    schema = yaml.safe_load(OPENAPI.read_text())
    for path in (
        "/transfer",
        "/style-code",
        "/style-codes",
        "/motions",
        "/motions/{motion_id}",
        "/styles",
        "/healthz",
        "/readyz",
        "/version",
        "/metrics",
        "/jobs/transfer",
        "/jobs/{job_id}",
        "/jobs/{job_id}/result",
        "/pose2d",
    ):
        assert path in schema["paths"], path
    assert set(schema["paths"]["/style-code"]) == {"get", "post", "delete"}
    text = OPENAPI.read_text()
    assert text.count("example") >= 10
    # Every error is a problem document.
    for operations in schema["paths"].values():
        for operation in operations.values():
            for status, response in operation["responses"].items():
                if int(status) >= 400:
                    assert list(response["content"]) == ["application/problem+json"]


def operations(schema):
    for path, methods in schema["paths"].items():
        for method, operation in methods.items():
            yield f"{method.upper()} {path}", operation


def test_every_operation_id_is_explicit():
    schema = yaml.safe_load(OPENAPI.read_text())
    ids = [operation["operationId"] for _, operation in operations(schema)]
    assert len(ids) == len(set(ids))
    for name, operation in operations(schema):
        operation_id = operation["operationId"]
        # FastAPI's default is the function name, the path and the method: start_job_jobs_post.
        assert re.fullmatch(r"[a-z][a-zA-Z0-9]*", operation_id), (name, operation_id)


def test_every_json_answer_has_a_schema():
    schema = yaml.safe_load(OPENAPI.read_text())
    for name, operation in operations(schema):
        for status, response in operation["responses"].items():
            for media_type, content in response.get("content", {}).items():
                if status.startswith("2") and "json" in media_type:
                    assert content.get("schema"), (name, status)
                    assert "$ref" in content["schema"], (name, status, "a named model")


def test_every_request_body_has_an_example():
    schema = yaml.safe_load(OPENAPI.read_text())
    for name, operation in operations(schema):
        for content in operation.get("requestBody", {}).get("content", {}).values():
            assert content.get("examples") or content.get("example"), name


# The schema is loaded from openapi.yaml at import (schemathesis parametrizes from it); the
# app it calls is started, lifespan and all, by the fixture below.
DATA_DIR = Path(tempfile.mkdtemp(prefix="stylize-schemathesis-"))
APP = create_app(Settings(data_dir=DATA_DIR, load_in_background=False))


async def already_started(scope, receive, send):
    """APP for schemathesis, which starts a client (and a lifespan) per call: the fixture below
    runs the real lifespan once, so here lifespan events are only acknowledged."""
    if scope["type"] != "lifespan":
        await APP(scope, receive, send)
        return
    while True:
        message = await receive()
        if message["type"] == "lifespan.startup":
            await send({"type": "lifespan.startup.complete"})
        elif message["type"] == "lifespan.shutdown":
            await send({"type": "lifespan.shutdown.complete"})
            return


schema = schemathesis.openapi.from_path(OPENAPI)
schema.app = already_started


@pytest.fixture(scope="module")
def running_app():
    with TestClient(APP):  # store open, models loaded
        yield APP
    shutil.rmtree(DATA_DIR, ignore_errors=True)


OPERATIONS = {result.ok().label: result.ok() for result in schema.get_all_operations()}


# One test per operation, named by it (schemathesis' own parametrize gives every operation
# the same test id, and pytest-xdist then runs only one of them).
@pytest.mark.parametrize("label", sorted(OPERATIONS))
def test_no_request_gets_a_server_error(label, running_app):
    @given(case=OPERATIONS[label].as_strategy())
    @settings(
        max_examples=25, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
    )
    def check(case):
        case.call_and_validate(checks=[not_a_server_error])

    check()


def test_the_generated_requests_reached_the_app(running_app):
    # Guards the test above against passing without calling anything.
    counter = running_app.state.stylize.metrics.requests
    total = sum(
        sample.value
        for metric in counter.collect()
        for sample in metric.samples
        if sample.name.endswith("_total")
    )
    assert total > 100
