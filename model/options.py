"""The options of a transfer, checked in one place for the command line, the HTTP API and
the Python API: `stylize transfer`'s flags and POST /transfer's form fields both build a
TransferOptions, so both accept and refuse exactly the same values.
"""

from __future__ import annotations

import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from motion.errors import InputError
from motion.rigs.registry import orient_name_map

OutputFormat = Literal["bvh", "glb", "gltf"]


class TransferOptions(BaseModel):
    """How to transfer: every field has the default the CLI, the API and the page share."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    strength: float = Field(
        1.0, ge=0.0, le=1.0, description="0 keeps the content's own style, 1 the target's."
    )
    foot_fix: bool = Field(True, description="Pin the feet during the content's contacts.")
    velocity_warp: bool = Field(
        False,
        description="Retime the output by the style's global velocity (paper eq. 2, clamped "
        "to 0.5-2x). Off by default: the output keeps the content's duration.",
    )
    in_place: bool = Field(False, description="Remove the root's horizontal travel.")
    start: float | None = Field(None, ge=0.0, description="Use the content from this second.")
    end: float | None = Field(None, gt=0.0, description="Use the content up to this second.")
    up: Literal["auto", "y", "z", "x"] = Field(
        "auto", description="The content's up axis; auto detects it (motion/up_axis.py)."
    )
    name_map: dict[str, str] | None = Field(
        None, description="{canonical joint: the content's joint} for unrecognised rigs."
    )

    @field_validator("up", mode="before")
    @classmethod
    def _lower(cls, value):
        return value.strip().lower() if isinstance(value, str) else value

    @field_validator("name_map", mode="before")
    @classmethod
    def _name_map(cls, value):
        if isinstance(value, str):
            if not value.strip():
                return None
            try:
                value = json.loads(value)
            except ValueError as exc:
                raise ValueError(f"not JSON: {exc}") from None
        if value is None:
            return None
        try:
            return orient_name_map(value)
        except InputError as exc:
            raise ValueError(str(exc)) from None

    @model_validator(mode="after")
    def _range(self):
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise ValueError("end must be after start")
        return self

    @property
    def up_axis(self) -> str | None:
        """'X', 'Y', 'Z', or None to detect."""
        return None if self.up == "auto" else self.up.upper()


class OptionsError(InputError):
    """Options outside their range; `field` names the first one."""


def build(**values) -> TransferOptions:
    """TransferOptions from loose values (None: the default), or OptionsError naming the field."""
    try:
        return TransferOptions(**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or None
        message = first["msg"].removeprefix("Value error, ")
        error = OptionsError(f"{where}: {message}" if where else message)
        error.field = where or ("end" if "end must be" in message else None)
        raise error from None
