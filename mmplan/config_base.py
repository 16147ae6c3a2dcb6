"""The base every configuration model shares, and the one-line messages of its errors.

Every field of every section is finite (no NaN or infinity) and bounded in
magnitude; constructing a model with bad values raises ``ConfigError`` (not
pydantic's ValidationError) with the same message the command line prints.
"""

from __future__ import annotations

import difflib
import reprlib
from typing import Any, Iterable, Optional

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

from mmplan.errors import ConfigError

MAX_MAGNITUDE = 1e9  # no quantity in an experiment is larger (in its SI unit): beyond it, float arithmetic is no longer trustworthy
MAX_VALUE_CHARS = 200  # an error message shows at most this much of the offending value

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = _repr.maxfrozenset = 8
_repr.maxstring = MAX_VALUE_CHARS
_repr.maxlong = 40
_repr.maxother = MAX_VALUE_CHARS


def short_repr(value: Any) -> str:
    """repr() of ``value``, at most MAX_VALUE_CHARS long, without walking a huge structure."""
    text = _repr.repr(value)
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 3] + "..."


def short_text(text: str) -> str:
    text = str(text)
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 3] + "..."


def check_corners_ordered(lower: Iterable[float], upper: Iterable[float], axes: str) -> None:
    """An axis-aligned box's corners: ``upper`` exceeds ``lower`` on every axis (ValueError naming it)."""
    for axis, lo, hi in zip(axes, lower, upper):
        if not hi > lo:
            raise ValueError(f"max.{axis} ({hi}) must exceed min.{axis} ({lo})")


def _too_large(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return abs(value) > MAX_MAGNITUDE
    if isinstance(value, tuple):
        return any(_too_large(v) for v in value)
    return False


class ConfigModel(BaseModel):
    """Frozen, no unknown keys, every number finite and at most MAX_MAGNITUDE in size."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as err:
            raise ConfigError(format_validation_error(err, type(self).__name__, type(self))) from None

    # marked as pydantic's own __init__, so that validating a whole experiment does not call it per section
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @field_validator("*")
    @classmethod
    def _bounded(cls, value: Any, info: ValidationInfo) -> Any:
        if _too_large(value):
            raise ValueError(f"out of range: every number must be within +-{MAX_MAGNITUDE:g}")
        return value


def _nested_model(annotation: Any) -> Optional[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _nested_model(arg)
        if found is not None:
            return found
    return None


def section_model(root: type[BaseModel], loc: Iterable[Any]) -> Optional[type[BaseModel]]:
    """The model class an error location points into (None if it leaves the models)."""
    current: Optional[type[BaseModel]] = root
    for part in loc:
        if isinstance(part, int):
            continue
        fields = current.model_fields if current is not None else {}
        if part not in fields:
            return None
        current = _nested_model(fields[part].annotation)
        if current is None:
            return None
    return current


def _dotted(loc: Iterable[Any]) -> str:
    return short_text(".".join(str(p) for p in loc))


def _pick(errors: list[dict]) -> dict:
    """The error to report: an unknown key first (it often explains a 'missing'), then a bad value, then a missing key."""
    for kinds in (("extra_forbidden",), None, ("missing",)):
        for e in errors:
            if kinds is None and e["type"] not in ("extra_forbidden", "missing"):
                return e
            if kinds is not None and e["type"] in kinds:
                return e
    return errors[0]


def format_validation_error(err: ValidationError, source: str, root: type[BaseModel]) -> str:
    """One line naming the field and (at most MAX_VALUE_CHARS of) the value."""
    errors = err.errors()
    first = _pick(errors)
    loc = list(first["loc"])
    field = _dotted(loc) or "<top level>"
    if first["type"] == "extra_forbidden":
        key, parent = loc[-1], loc[:-1]
        model = section_model(root, parent)
        valid = sorted(model.model_fields) if model is not None else []
        where = f" in {_dotted(parent)}" if parent else ""
        # a misspelt required key is also reported missing: name the key it most likely meant
        missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing" and list(e["loc"][:-1]) == parent]
        guess = difflib.get_close_matches(str(key), missing, n=1, cutoff=0.5) or difflib.get_close_matches(str(key), valid, n=1, cutoff=0.6)
        hint = f" (did you mean '{guess[0]}'?)" if guess else (f" (valid: {', '.join(valid)})" if valid else "")
        return f"{source}: unknown key '{short_text(key)}'{where}{hint}"
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):
        return f"{source}: {_dotted(loc[:-1])}: expected {loc[-1] + 1} or more values (x, y, z)"
    if first["type"] == "missing":
        return f"{source}: missing required field '{field}'"
    msg = first["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if first["type"] == "enum":
        msg = "must be one of " + str(first.get("ctx", {}).get("expected", "")).replace("'", "").replace(" or ", ", ")
    value = first.get("input")
    if isinstance(value, dict) and first["type"] in ("value_error", "assertion_error"):
        return f"{source}: {field}: {msg}" if loc else f"{source}: {msg}"  # a rule across fields: the message names them
    return f"{source}: {field} = {short_repr(value)}: {msg}"
