"""Building blocks of the package's strict input files (scenarios, studies): pydantic types and error conversion.

Every rule broken by a value becomes one :class:`~ornithopter.errors.InputError`
naming the key path, the value and the rule; the caller adds the file.

>>> from pydantic import BaseModel
>>> class Flight(StrictTable):
...     airspeed: Positive = 5.0
>>> class Document(StrictTable):
...     flight: Flight = Flight()
>>> try:
...     Document.model_validate({"flight": {"airspeed": -1}})
... except Exception as exc:
...     print(input_error(exc.errors()[0], {"flight": {"airspeed": -1}}, Document))
flight.airspeed = -1: must be positive
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Callable

from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError

from .errors import InputError, unknown_key_rule

__all__ = ["rule", "number", "positive", "non_negative", "string", "flag", "choice", "Number", "Positive",
           "NonNegative", "Text", "Flag", "StrictTable", "GENERIC_RULES", "input_error", "key_path", "value_at"]


def rule(text: str, **context) -> PydanticCustomError:
    """The error a validator raises for a broken rule (``index`` in ``context`` points into a list)."""
    return PydanticCustomError("rule", text, context or None)


def number(value) -> float:
    """A finite number (not a boolean)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise rule("must be a number")
    if not math.isfinite(value):
        raise rule("must be finite (no NaN or inf)")
    return float(value)


def positive(value) -> float:
    """A finite number > 0."""
    value = number(value)
    if value <= 0.0:
        raise rule("must be positive")
    return value


def non_negative(value) -> float:
    """A finite number >= 0."""
    value = number(value)
    if value < 0.0:
        raise rule("must be non-negative")
    return value


def string(value) -> str:
    """A string."""
    if not isinstance(value, str):
        raise rule("must be a string")
    return value


def flag(value) -> bool:
    """``true`` or ``false`` (not 0 or 1)."""
    if not isinstance(value, bool):
        raise rule("must be true or false")
    return value


def choice(choices, what: str) -> BeforeValidator:
    """A validator accepting one of ``choices`` (``what`` names them in the message)."""
    def check(value):
        if value not in choices:
            raise rule(f"unknown {what} (choose from {list(choices)})")
        return value

    return BeforeValidator(check)


Number = Annotated[float, BeforeValidator(number)]
Positive = Annotated[float, BeforeValidator(positive)]
NonNegative = Annotated[float, BeforeValidator(non_negative)]
Text = Annotated[str, BeforeValidator(string)]
Flag = Annotated[bool, BeforeValidator(flag)]


class StrictTable(BaseModel):
    """A TOML table: unknown keys forbidden, no type coercion, frozen, no NaN or inf."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


#: Messages of pydantic's own error kinds, in the package's words.
GENERIC_RULES = {
    "missing": "required key is missing",
    "model_type": "must be a table",
    "model_attributes_type": "must be a table",
    "dict_type": "must be a table",
}


def key_path(loc) -> str:
    """Dotted key path of a pydantic location: ``("parameters", 0, "name")`` → ``parameters[0].name``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def value_at(doc, loc):
    """The value of a nested document at a location."""
    for part in loc:
        doc = doc[part]
    return doc


def input_error(err: dict, doc: Any, model_at: Callable[[list], type[BaseModel]] | type[BaseModel]) -> InputError:
    """One pydantic error of ``doc`` as an :class:`InputError` (key path, value, rule).

    Parameters
    ----------
    err : dict
        An entry of ``ValidationError.errors()``.
    doc : mapping
        The document validated.
    model_at : callable or pydantic model class
        The table model at a location (for the allowed keys of an unknown
        key); a model class walks its nested fields (list items skipped).
    """
    loc = list(err["loc"])
    ctx = err.get("ctx") or {}
    kind = err["type"]
    if kind == "rule" and ctx.get("index") is not None:
        loc.append(ctx["index"])
        value = value_at(doc, loc)
    elif kind == "missing":
        value = InputError._NO_VALUE
    else:
        value = err.get("input")
    if kind == "rule":
        text = err["msg"]
    elif kind == "extra_forbidden":
        table = _walk(model_at, loc[:-1]) if isinstance(model_at, type) else model_at(loc[:-1])
        text = unknown_key_rule(str(loc[-1]), table.model_fields)
    else:
        text = GENERIC_RULES.get(kind, err["msg"])
    return InputError(key_path(loc), value, text)


def _walk(model: type[BaseModel], loc) -> type[BaseModel]:
    for part in loc:
        if not isinstance(part, int):
            model = model.model_fields[part].annotation
    return model
