"""Building blocks of the package's strict input files: bounded pydantic types, error conversion, file reading.

Numbers are bounded by the ranges of :mod:`ornithopter.limits` (:func:`bounded`,
:func:`Bounded`); :func:`read_text` and :func:`parse_toml` are the one place
input files are read (UTF-8, a leading byte-order mark dropped).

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
import os
import tomllib
from pathlib import Path
from typing import Annotated, Any, Callable

from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError

from .errors import InputError, unknown_key_rule
from .limits import LIMITS

__all__ = ["rule", "number", "positive", "non_negative", "string", "flag", "choice", "Number", "Positive",
           "NonNegative", "Text", "Flag", "StrictTable", "GENERIC_RULES", "input_error", "key_path", "value_at", "bounded", "Bounded",
           "read_text", "parse_toml", "read_toml", "BOM"]


def rule(text: str, **context) -> PydanticCustomError:
    """The error a validator raises for a broken rule (``index`` in ``context`` points into a list)."""
    return PydanticCustomError("rule", text, context or None)


def number(value) -> float:
    """A finite number (not a boolean) within the generic ``parameter`` limit (no overflow)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise rule("must be a number")
    return bounded(value, "parameter")


def positive(value) -> float:
    """A finite number > 0 (within the generic ``parameter`` limit)."""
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


def bounded(value, limit: str, sign: str | None = None):
    """``value`` within ``LIMITS[limit]`` (:mod:`ornithopter.limits`), as a float (an int for integer limits).

    ``sign`` ("positive" or "non-negative") gives a broken sign its own
    message before the range is checked.

    >>> bounded(4.7, "frequency")
    4.7
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise rule("must be an integer" if LIMITS[limit].integer else "must be a number")
    if isinstance(value, float) and not math.isfinite(value):
        raise rule("must be finite (no NaN or inf)")
    if sign == "positive" and value <= 0:
        raise rule("must be positive")
    if sign == "non-negative" and value < 0:
        raise rule("must be non-negative")
    broken = LIMITS[limit].violation(value)
    if broken is not None:
        raise rule(broken)
    return int(value) if LIMITS[limit].integer else float(value)


def Bounded(limit: str, sign: str | None = None):
    """The pydantic type of a number within ``LIMITS[limit]`` (see :func:`bounded`).

    >>> from pydantic import TypeAdapter
    >>> TypeAdapter(Bounded("mass")).validate_python(0.34)
    0.34
    """
    kind = int if LIMITS[limit].integer else float
    return Annotated[kind, BeforeValidator(lambda value: bounded(value, limit, sign))]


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


# ------------------------------------------------------------------ reading input files
#: The UTF-8 byte-order mark. Input files that start with it are accepted (it is dropped).
BOM = "\ufeff"


def read_text(path: str | os.PathLike, what: str) -> str:
    """The text of an input file: UTF-8, with a leading byte-order mark dropped.

    Parameters
    ----------
    path : path
        The file.
    what : str
        What the file is, for the message (``"vehicle file"``).

    Raises
    ------
    InputError
        Naming the file, when it cannot be read or is not UTF-8 text (with
        the offset of the first bad byte).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError("", InputError._NO_VALUE, f"cannot read {what} ({exc.strerror or exc})",
                         file=str(path)) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError("", InputError._NO_VALUE,
                         f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                         "save it as UTF-8", file=str(path)) from None
    return text[1:] if text.startswith(BOM) else text


def parse_toml(text: str, file: str) -> dict:
    r"""Parse TOML text (a leading byte-order mark dropped); a syntax error is an :class:`InputError` naming ``file``.

    >>> parse_toml("\ufeff[scenario]\nname = 'x'\n", "s.toml")
    {'scenario': {'name': 'x'}}
    >>> parse_toml("[scenario\n", "s.toml")
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: s.toml: malformed TOML: Expected ']' at the end of a table declaration (at line 1, column 10)
    """
    if text.startswith(BOM):
        text = text[1:]
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("", InputError._NO_VALUE, f"malformed TOML: {exc}", file=file) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. a float literal tomllib cannot build
        raise InputError("", InputError._NO_VALUE, f"malformed TOML: {exc}", file=file) from None


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Read and parse a TOML input file (:func:`read_text`, then :func:`parse_toml`)."""
    return parse_toml(read_text(path, what), str(path))
