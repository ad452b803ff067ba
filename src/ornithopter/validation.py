"""Building blocks of the package's strict input files: bounded pydantic types, error conversion, file reading.

Numbers are bounded by the ranges of :mod:`ornithopter.limits` (:func:`bounded_rule`,
the one number check; :func:`Bounded`, :func:`Vector`, :func:`Matrix3`, its
pydantic types); :func:`read_text` and :func:`parse_toml` are the one place
input files are read (UTF-8, a leading byte-order mark dropped).

The scenario, study and vehicle file schemas are built from these types, and
the package's own constructors (the vehicle dataclasses) run the same checks
through :func:`checked`, so one value breaks one rule with one message
whichever way it comes in. Every rule broken by a value becomes one
:class:`~ornithopter.errors.InputError` naming the key path, the value and
the rule; the caller adds the file.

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
import numbers
import os
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Callable

from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError

from .errors import InputError, unknown_key_rule
from .limits import LIMITS

__all__: list[str] = []


def rule(text: str, **context) -> PydanticCustomError:
    """The error a validator raises for a broken rule.

    ``index`` in ``context`` points inside the value: an int (a list item) or
    a tuple of them (``(1, 2)``: row 1, column 2 of a matrix); the error's key
    path and shown value are then those of that item.
    """
    return PydanticCustomError("rule", text, context or None)


class RuleBroken(ValueError):
    """A broken rule of a check that runs both inside pydantic and outside it (:func:`Vector`, :func:`checked`).

    Attributes
    ----------
    text : str
        The rule.
    index : tuple of int
        Where inside the value (empty: the whole value).
    """

    def __init__(self, text: str, index: tuple = ()):
        super().__init__(text)
        self.text = text
        self.index = tuple(index)


def _is_number(value) -> bool:
    """True for real numbers (Python or NumPy), False for booleans and everything else."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def number(value) -> float:
    """A finite number (not a boolean) within the generic ``parameter`` limit (no overflow)."""
    if not _is_number(value):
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


def bounded_rule(value, limit: str, sign: str | None = None, label: str | None = None) -> str | None:
    """The rule a number breaks, or None: the one check of every bounded number of every input file.

    In order: a number (not a boolean; an integer for integer limits),
    finite, of the right ``sign`` ("positive" or "non-negative", a broken
    sign gets its own message, led by ``label`` when given: "mass must be
    positive"), within ``LIMITS[limit]`` (:mod:`ornithopter.limits`).

    >>> bounded_rule(-0.04, "mass", "positive", label="mass")
    'mass must be positive'
    >>> bounded_rule(2e4, "mass", "positive")
    'must be a number in [1e-12, 1e4] kg'
    >>> bounded_rule(0.34, "mass", "positive") is None
    True
    """
    lim = LIMITS[limit]
    if not _is_number(value):
        return "must be an integer" if lim.integer else "must be a number"
    if not isinstance(value, numbers.Integral) and not math.isfinite(value):
        return "must be finite (no NaN or inf)"
    lead = f"{label} " if label else ""
    if sign == "positive" and value <= 0:
        return f"{lead}must be positive"
    if sign == "non-negative" and value < 0:
        return f"{lead}must be non-negative"
    return lim.violation(value)


def bounded(value, limit: str, sign: str | None = None, label: str | None = None):
    """``value`` within ``LIMITS[limit]`` (:mod:`ornithopter.limits`), as a float (an int for integer limits).

    The rules are those of :func:`bounded_rule`; a broken one raises :func:`rule`.

    >>> bounded(4.7, "frequency")
    4.7
    """
    broken = bounded_rule(value, limit, sign, label)
    if broken is not None:
        raise rule(broken)
    return int(value) if LIMITS[limit].integer else float(value)


def Bounded(limit: str, sign: str | None = None, label: str | None = None):
    """The pydantic type of a number within ``LIMITS[limit]`` (see :func:`bounded`).

    >>> from pydantic import TypeAdapter
    >>> TypeAdapter(Bounded("mass")).validate_python(0.34)
    0.34
    """
    kind = int if LIMITS[limit].integer else float
    return Annotated[kind, BeforeValidator(lambda value: bounded(value, limit, sign, label))]


def _sequence(value) -> tuple | None:
    """``value`` as a tuple when it is a sequence of items (not a string or a table), else None."""
    if isinstance(value, (str, bytes, Mapping)):
        return None
    try:
        return tuple(value)
    except TypeError:
        return None


def vector_of(value, limit: str, n: int = 3) -> tuple[float, ...]:
    """A vector of ``n`` numbers within ``LIMITS[limit]``, as a tuple of floats.

    Raises
    ------
    RuleBroken
        With ``index`` None when the whole value is wrong, ``i`` when item ``i`` is.

    >>> vector_of([0.1, 0.2], "length")
    Traceback (most recent call last):
    ...
    ornithopter.validation.RuleBroken: must be a list of 3 numbers, got 2
    """
    seq = _sequence(value)
    if seq is None:
        raise RuleBroken(f"must be a list of {n} numbers")
    if len(seq) != n:
        raise RuleBroken(f"must be a list of {n} numbers, got {len(seq)}")
    for i, x in enumerate(seq):
        broken = bounded_rule(x, limit)
        if broken is not None:
            raise RuleBroken(broken, (i,))
    return tuple(float(x) for x in seq)


def matrix3_of(value, limit: str) -> tuple[tuple[float, ...], ...]:
    """A 3x3 matrix (list of 3 rows) of numbers within ``LIMITS[limit]``; :class:`RuleBroken` as :func:`vector_of`.

    >>> matrix3_of([[1, 0, 0], [0, "big", 0], [0, 0, 1]], "inertia")
    Traceback (most recent call last):
    ...
    ornithopter.validation.RuleBroken: must be a number
    """
    rows = _sequence(value)
    if rows is None or len(rows) != 3:
        raise RuleBroken("must be a 3x3 list of lists of numbers")
    out = []
    for i, r in enumerate(rows):
        try:
            out.append(vector_of(r, limit))
        except RuleBroken as exc:
            raise RuleBroken(exc.text, (i, *exc.index)) from None
    return tuple(out)


def _validator(check):
    """A pydantic validator from a check raising :class:`RuleBroken` (the item's index passed on)."""
    def validate(value):
        try:
            return check(value)
        except RuleBroken as exc:
            raise (rule(exc.text, index=exc.index) if exc.index else rule(exc.text)) from None

    return BeforeValidator(validate)


def Vector(limit: str, n: int = 3):
    """The pydantic type of a list of ``n`` numbers within ``LIMITS[limit]`` (see :func:`vector_of`)."""
    return Annotated[Any, _validator(lambda value: vector_of(value, limit, n))]


def Matrix3(limit: str):
    """The pydantic type of a 3x3 list of lists of numbers within ``LIMITS[limit]`` (see :func:`matrix3_of`)."""
    return Annotated[Any, _validator(lambda value: matrix3_of(value, limit))]


def checked(key: str, value, check: Callable, *args, **kwargs):
    """One building block's check outside a file schema (the package's constructors), raising an InputError.

    Parameters
    ----------
    key : str
        Key path named by the error (a broken item's index is appended).
    value : object
        The value checked.
    check : callable
        :func:`bounded`, :func:`vector_of` or :func:`matrix3_of` (called as
        ``check(value, *args, **kwargs)``).

    Returns
    -------
    object
        What ``check`` returns (the converted value).

    Raises
    ------
    InputError
        Naming ``key`` (with the broken item's index), the value and the
        rule: the message a file schema gives for the same value.

    >>> checked("bodies.b.com", [0.0, "x", 0.0], vector_of, "length")
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: bodies.b.com[1] = 'x': must be a number
    >>> checked("bodies.b.mass", -1.0, bounded, "mass", "positive", label="mass")
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: bodies.b.mass = -1.0: mass must be positive
    """
    try:
        return check(value, *args, **kwargs)
    except RuleBroken as exc:
        item = value
        for i in exc.index or ():
            item = tuple(item)[i]
        raise InputError(key + "".join(f"[{i}]" for i in exc.index or ()), item, exc.text) from None
    except PydanticCustomError as exc:
        raise InputError(key, value, exc.message()) from None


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


def first_error(errors: list[dict]) -> dict:
    """The error of ``ValidationError.errors()`` to report: the first, but a table's unknown key before its missing one.

    A misspelt key (``mas = 0.3``) is both unknown and leaves a required key
    missing; its unknown-key rule suggests the right spelling.

    >>> first_error([{"type": "missing", "loc": ("a", "mass")}, {"type": "extra_forbidden", "loc": ("a", "mas")}])
    {'type': 'extra_forbidden', 'loc': ('a', 'mas')}
    """
    first = errors[0]
    if first["type"] == "missing":
        table = tuple(first["loc"][:-1])
        for err in errors[1:]:
            if err["type"] == "extra_forbidden" and tuple(err["loc"][:-1]) == table:
                return err
    return first


def input_error(err: dict, doc: Any, model_at: Callable[[list], type[BaseModel]] | type[BaseModel]) -> InputError:
    """One pydantic error of ``doc`` as an :class:`InputError` (key path, value, rule).

    A :func:`rule` raised with ``index`` names the item inside the value; one
    raised with ``no_value=True`` (e.g. a rule about a key that is missing)
    shows no value, like a missing key.

    Parameters
    ----------
    err : dict
        An entry of ``ValidationError.errors()``.
    doc : mapping
        The document validated.
    model_at : callable or pydantic model class
        The table model at a location (for the allowed keys of an unknown
        key); a model class walks its nested fields, through lists, tables of
        tables and optional tables.
    """
    loc = list(err["loc"])
    ctx = err.get("ctx") or {}
    kind = err["type"]
    index = ctx.get("index") if kind == "rule" else None
    if index is not None:
        loc.extend(index if isinstance(index, (tuple, list)) else (index,))
    if kind == "missing" or (kind == "rule" and ctx.get("no_value")):
        return InputError.rule_only(key_path(loc), err["msg"] if kind == "rule" else GENERIC_RULES["missing"])
    value = value_at(doc, loc) if index is not None else err.get("input")
    if kind == "rule":
        text = err["msg"]
    elif kind == "extra_forbidden":
        table = _walk(model_at, loc[:-1]) if isinstance(model_at, type) else model_at(loc[:-1])
        text = unknown_key_rule(str(loc[-1]), table.model_fields)
    else:
        text = GENERIC_RULES.get(kind, err["msg"])
    return InputError(key_path(loc), value, text)


def _unwrap(tp):
    """The model or container inside ``Annotated[...]`` and ``X | None``."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            tp = next(a for a in typing.get_args(tp) if a is not type(None))
        else:
            return tp


def _walk(model: type[BaseModel], loc) -> type[BaseModel]:
    """The table model at ``loc`` inside ``model`` (fields, list items, values of tables of tables)."""
    tp: Any = model
    for part in loc:
        tp = _unwrap(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            tp = tp.model_fields[part].annotation
        elif typing.get_origin(tp) in (dict, Mapping):
            tp = typing.get_args(tp)[1]
        elif typing.get_origin(tp) in (list, tuple):
            tp = typing.get_args(tp)[0]
    return _unwrap(tp)


# ------------------------------------------------------------------ reading input files
#: The UTF-8 byte-order mark. Input files that start with it are accepted (it is dropped).
BOM = "\ufeff"


#: The size limit of each kind of input file (:data:`ornithopter.limits.LIMITS`), checked before it is read.
_FILE_SIZE_LIMITS = {"vehicle file": "vehicle_file_bytes", "scenario file": "scenario_file_bytes",
                     "study file": "study_file_bytes"}


def _mib(n: float) -> str:
    return f"{n / 2 ** 20:g} MiB"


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
        Naming the file, when it is larger than its size limit (checked
        before it is read: ``vehicle_file_bytes``, ``scenario_file_bytes``,
        ``study_file_bytes``, else ``input_file_bytes`` of
        :data:`ornithopter.limits.LIMITS`), cannot be read or is not UTF-8
        text (with the offset of the first bad byte).
    """
    path = Path(path)
    limit = _FILE_SIZE_LIMITS.get(what, "input_file_bytes")
    try:
        size = path.stat().st_size
    except OSError:
        size = 0  # the read below names the problem
    if path.is_file() and size > LIMITS[limit].high:
        high = int(LIMITS[limit].high)
        raise InputError("size", size, f"a {what} is at most {_mib(high)} ({high} bytes; limit {limit!r}, "
                         f"docs/inputs.md): {LIMITS[limit].fix}", file=str(path))
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError.rule_only("", f"cannot read {what} ({exc.strerror or exc})", file=str(path)) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError.rule_only(
            "", f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); save it as UTF-8",
            file=str(path)) from None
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
        raise InputError.rule_only("", f"malformed TOML: {exc}", file=file) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. a float literal tomllib cannot build
        raise InputError.rule_only("", f"malformed TOML: {exc}", file=file) from None


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """Read and parse a TOML input file (:func:`read_text`, then :func:`parse_toml`)."""
    return parse_toml(read_text(path, what), str(path))
