"""The service's domain errors. The engine raises these (and the InputErrors of motion,
pose2d and model, with the form field they concern); service/problems.py maps every one of
them to an HTTP status, a problem type and the field, in one table.
"""

from __future__ import annotations

from contextlib import contextmanager

from motion.errors import InputError


class NotFound(LookupError):
    """A stored record or a library style that is not there; the message says which."""

    def __init__(self, detail: str, field: str | None = None):
        super().__init__(detail)
        self.field = field


class UnknownId(NotFound):
    """No stored motion, style code or job with that id."""


class UnknownStyle(NotFound):
    """No library style with that name."""


class UnusableInput(InputError):
    """Input the service refuses as a whole (over a limit, degenerate); the message is the
    complete detail, not prefixed with what the field is."""

    def __init__(self, detail: str, field: str | None = None):
        super().__init__(detail)
        self.field = field


@contextmanager
def about_field(field: str):
    """Input errors raised inside are about this form field."""
    try:
        yield
    except InputError as exc:
        exc.field = exc.field or field  # an error that names its own field keeps it
        raise
