"""The one error family for input a user can fix.

Every package raises a subclass of :class:`InputError` for bad input (a malformed BVH,
an unreadable video, a rig that cannot be mapped). The CLI prints it as one line and
the service answers it with a 4xx problem document; anything else is a bug.
"""


class InputError(ValueError):
    """Input the user can act on: the message says what is wrong."""

    field: str | None = None  # the form field concerned, where the service knows it


class BVHError(InputError):
    """A BVH file that cannot be read; the message names the line and the problem."""

    def __init__(self, message: str, line: int | None = None):
        self.line = line
        super().__init__(f"line {line}: {message}" if line is not None else message)


class RigError(InputError):
    """A skeleton that cannot be mapped onto the canonical rig."""
