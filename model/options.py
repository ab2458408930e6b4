"""The options of a transfer, checked in one place for the command line, the HTTP API and
the Python API: `stylize transfer`'s flags and POST /transfer's form fields both build a
TransferOptions, so both accept and refuse exactly the same values.
"""

from __future__ import annotations

import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from model.runtime.transfer import CONTENT_POSTURE, MAX_STRENGTH
from motion.errors import InputError
from motion.rigs.registry import orient_name_map

OutputFormat = Literal["bvh", "glb", "gltf"]


class TransferOptions(BaseModel):
    """How to transfer: every field has the default the CLI, the API and the page share."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    strength: float = Field(
        1.0,
        ge=0.0,
        le=MAX_STRENGTH,
        allow_inf_nan=False,
        description="0 keeps the content's own style, 1 the target's; above 1, up to "
        f"{MAX_STRENGTH:g}, exaggerates it: the style code goes on past the target's along "
        "the same line (2: twice the step from the content's code), the content's posture "
        "kept as at 1 (keep_posture).",
    )
    keep_posture: float = Field(
        CONTENT_POSTURE,
        ge=0.0,
        le=1.0,
        description="How much of the content's own posture (its lean, its hunch) to keep "
        "where the target style's typical posture would replace it: 0 the style's, 1 the "
        "take's own (the style's change of posture still applies). More keeps the content "
        "closer and the style less recognisable.",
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


MAX_TIMELINE_SEGMENTS = 64


class TimelineEntry(BaseModel):
    """One segment of a style timeline as the CLI's --timeline file and the API's `timeline`
    field give it: a start (seconds from the content's first frame used), exactly one style
    (a library `style` name, a stored `style_code_id` (API only), a `mix` of weights over
    library names or stored code ids, or the 144 values of a `code`), and the seconds of
    crossfade into it (`blend`, centred on its start)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    start: float = Field(ge=0.0)
    style: str | None = Field(None, min_length=1, max_length=64)
    style_code_id: str | None = Field(None, min_length=1, max_length=64)
    mix: dict[str, float] | None = None
    code: list[float] | None = None
    blend: float = Field(0.5, ge=0.0, le=10.0)

    @model_validator(mode="after")
    def _one_style(self):
        given = [k for k in ("style", "style_code_id", "mix", "code") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(
                "each segment needs exactly one of style, style_code_id, mix, code"
                + (f" (got {', '.join(given)})" if given else "")
            )
        if self.mix is not None:
            if len(self.mix) > 8 or any(not (w >= 0) for w in self.mix.values()):
                raise ValueError("mix: at most 8 weights, each >= 0")
            if sum(self.mix.values()) <= 0:
                raise ValueError("mix weights must not all be zero")
        return self


def parse_timeline(value, field: str = "timeline") -> list[TimelineEntry]:
    """A timeline from JSON text or a list of dicts, its starts increasing, or OptionsError
    naming `field`. (Whether the clip can carry it is checked at transfer time:
    model/runtime/timeline.py.)"""

    def fail(message: str) -> OptionsError:
        error = OptionsError(f"{field}: {message}")
        error.field = field
        return error

    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError as exc:
            raise fail(f"not JSON: {exc}") from None
    if not isinstance(value, list) or not value:
        raise fail(
            'a JSON list of segments, e.g. [{"start": 0, "style": "proud"}, '
            '{"start": 3, "style": "exhausted", "blend": 0.5}]'
        )
    if len(value) > MAX_TIMELINE_SEGMENTS:
        raise fail(f"{len(value)} segments; at most {MAX_TIMELINE_SEGMENTS}")
    entries = []
    for k, item in enumerate(value):
        try:
            entries.append(TimelineEntry.model_validate(item))
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            message = first["msg"].removeprefix("Value error, ")
            raise fail(f"segment {k}: {where + ': ' if where else ''}{message}") from None
    for k in range(1, len(entries)):
        if entries[k].start <= entries[k - 1].start:
            raise fail(
                f"segment {k}: starts must increase ({entries[k].start:g} s after "
                f"{entries[k - 1].start:g} s)"
            )
    return entries
