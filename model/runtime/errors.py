"""The errors the model raises for input a user can fix (subclasses of motion's InputError)."""

from motion.errors import InputError


class ModelInputError(InputError):
    """An input the model cannot use (too short, no visible joints, bad style code...)."""


class UnknownStyleError(ModelInputError, KeyError):
    """A style name that is not in the library."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""
