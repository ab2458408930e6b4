"""The one table from domain errors to problem documents, and what the service no longer serves."""

import pytest

from model.runtime.errors import ModelInputError
from motion.errors import BVHError, RigError
from pose2d.errors import VideoError
from service.errors import UnknownId, UnknownStyle, UnusableInput, about_field
from service.problems import ERRORS, problem_for
from service.storage import STORES, open_store


@pytest.mark.parametrize(
    "error, status, kind, detail",
    [
        (
            BVHError("expected 6 values", line=3),
            422,
            "invalid-bvh",
            "'bvh' is not a readable BVH file: line 3: expected 6 values",
        ),
        (
            RigError("missing joints: Head"),
            422,
            "unmappable-rig",
            "'bvh' is a rig that cannot be mapped onto the model's skeleton: missing joints: Head",
        ),
        (
            VideoError("no frames"),
            422,
            "invalid-video",
            "'bvh' is a video that cannot be used: no frames",
        ),
        (
            ModelInputError("too short"),
            422,
            "invalid-input",
            "'bvh' is input that cannot be used: too short",
        ),
        (UnusableInput("over the limit"), 422, "invalid-input", "over the limit"),
    ],
)
def test_input_errors_name_their_field(error, status, kind, detail):
    with pytest.raises(type(error)) as raised, about_field("bvh"):
        raise error
    problem = problem_for(raised.value)
    assert (problem.status, problem.kind, problem.field, problem.detail) == (
        status,
        kind,
        "bvh",
        detail,
    )


def test_not_found_errors_keep_their_message_and_field():
    problem = problem_for(UnknownStyle("no library style 'x'", field="style"))
    assert (problem.status, problem.kind, problem.field) == (404, "unknown-style", "style")
    problem = problem_for(UnknownId("no stored motion with id 'y'", field="motion_id"))
    assert (problem.status, problem.kind, problem.detail) == (
        404,
        "unknown-id",
        "no stored motion with id 'y'",
    )


def test_the_table_lists_subclasses_before_their_bases():
    types = [row[0] for row in ERRORS]
    for i, later in enumerate(types):
        assert not any(issubclass(later, earlier) for earlier in types[:i]), later


def test_no_http_in_the_engine():
    import service.engine as engine

    source = open(engine.__file__).read()
    assert "Problem" not in source and "fastapi" not in source


def test_store_registry(tmp_path):
    assert "local" in STORES
    open_store(tmp_path, "local").close()
    with pytest.raises(ValueError, match="unknown store"):
        open_store(tmp_path, "nowhere")
