"""The package's error types: bad vehicle, scenario and command-line input, and a full disk while writing results."""

from __future__ import annotations

import difflib
import errno
import math
from collections.abc import Iterable

__all__ = ["DiskFullError", "InputError"]


def _show(value: object) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 20:
        return _show_huge_int(value)
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


def _one_line(text: str) -> str:
    r"""``text`` with every unprintable character (a newline in a key, a NUL in a file name) escaped.

    >>> _one_line("bodies.a\nb: must be a table")
    'bodies.a\\nb: must be a table'
    """
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


def _show_huge_int(value: int) -> str:
    """A huge integer by its size, not its thousands of digits (str() fails past 4300 digits)."""
    sign = "-" if value < 0 else ""
    if abs(value).bit_length() < 14000:
        d = str(abs(value))
        return f"{sign}{d[0]}.{d[1:4]}e{len(d) - 1} (an integer of {len(d)} digits)"
    return f"{sign}1e{int(math.log10(abs(value)))} (an integer of thousands of digits)"


class InputError(ValueError):
    """Bad user input: names the file, the key path, the value and the rule broken.

    Parameters
    ----------
    key : str
        Dotted key path inside the document, e.g. ``bodies.right_wing.inertia``.
        Empty when the problem concerns the whole document.
    value : object
        The offending value (shown with ``repr``). A problem with no value to
        show (a missing key, an unreadable file) is made with :meth:`rule_only`.
    rule : str
        The rule the value breaks, in words.
    file : str, optional
        The file the value came from, when it came from a file.

    Attributes
    ----------
    key, value, rule, file
        As given (``value`` is None when :attr:`has_value` is False).
    has_value : bool
        Whether the error carries a value (False for :meth:`rule_only` errors).

    Examples
    --------
    >>> err = InputError("flight.airspeed", -1.0, "must be positive", file="fast.toml")
    >>> print(err)
    fast.toml: flight.airspeed = -1.0: must be positive
    >>> print(InputError("flight.airspeed", -1.0, "must be positive"))
    flight.airspeed = -1.0: must be positive
    >>> print(InputError.rule_only("bodies.wing.mass", "required key is missing", file="v.toml"))
    v.toml: bodies.wing.mass: required key is missing
    """

    # Passing this as ``value`` is the same as :meth:`rule_only` (kept for older callers).
    _NO_VALUE = object()

    def __init__(self, key: str, value: object, rule: str, *, file: str | None = None):
        self.key = key
        self.has_value = value is not InputError._NO_VALUE
        self.value = value if self.has_value else None
        self.rule = rule
        self.file = file
        super().__init__(self._message())

    @classmethod
    def rule_only(cls, key: str, rule: str, *, file: str | None = None) -> "InputError":
        """An error with no value to show: a missing key, an unreadable or malformed file, a missing option.

        Parameters
        ----------
        key : str
            Dotted key path (empty for the whole document).
        rule : str
            The rule broken, in words.
        file : str, optional
            The file concerned.

        Examples
        --------
        >>> err = InputError.rule_only("stroke.amplitude", "no stroke amplitude given")
        >>> print(err)
        stroke.amplitude: no stroke amplitude given
        >>> err.has_value, err.value
        (False, None)
        """
        return cls(key, InputError._NO_VALUE, rule, file=file)

    def _message(self) -> str:
        where = ": ".join(part for part in (self.file, self.key) if part)
        if self.has_value:
            where += f" = {_show(self.value)}"
        return _one_line(f"{where}: {self.rule}" if where else str(self.rule))

    def _value_arg(self) -> object:
        return self.value if self.has_value else InputError._NO_VALUE

    def with_file(self, file: str) -> "InputError":
        """Return a copy of this error that names ``file``."""
        err = type(self)(self.key, self._value_arg(), self.rule, file=str(file))
        err.__cause__ = self.__cause__
        return err

    def with_key(self, key: str, *, file: str | None = None) -> "InputError":
        """Return a copy of this error at another key path (a value, or its absence, kept).

        For re-raising an error of an inner document under its place in an
        outer one, e.g. ``exc.with_key(f"vehicle.{exc.key}")``; ``file``
        names the file of the copy (default: this error's).

        Examples
        --------
        >>> inner = InputError.rule_only("stroke.amplitude", "required key is missing")
        >>> print(inner.with_key("vehicle." + inner.key, file="s.toml"))
        s.toml: vehicle.stroke.amplitude: required key is missing
        """
        err = type(self)(key, self._value_arg(), self.rule, file=self.file if file is None else str(file))
        err.__cause__ = self.__cause__
        return err

    def __reduce__(self):  # keep pickling (multiprocessing) working, "no value" included
        return (_rebuild, (type(self), self.key, self.has_value, self.value, self.rule, self.file))


def _rebuild(cls, key, has_value, value, rule, file):
    return cls(key, value if has_value else InputError._NO_VALUE, rule, file=file)


def unknown_key_rule(key: str, allowed: Iterable[str]) -> str:
    """The rule text for an unknown key, with the closest allowed key suggested.

    Examples
    --------
    >>> unknown_key_rule("airsped", ["airspeed", "altitude"])
    "unknown key (did you mean 'airspeed'? allowed keys: airspeed, altitude)"
    >>> unknown_key_rule("colour", ["mass", "com"])
    'unknown key (allowed keys: com, mass)'
    """
    allowed = sorted(allowed)
    close = difflib.get_close_matches(str(key), allowed, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown key ({hint}allowed keys: {', '.join(allowed)})"


#: The error numbers of a full device or an exhausted disk quota.
_DISK_FULL = frozenset(e for e in (getattr(errno, "ENOSPC", None), getattr(errno, "EDQUOT", None)) if e is not None)


class DiskFullError(OSError):
    """The disk (or the disk quota) filled up while results were written; one line says where and what is left.

    Raised by the result-set writer (:func:`ornithopter.results.result_set`) in
    place of the ``OSError`` (``ENOSPC``, ``EDQUOT``) of the write that failed;
    the command line prints it as one line and exits 1. It is an ``OSError``
    with the original ``errno``.

    Parameters
    ----------
    code : int
        ``errno.ENOSPC`` or ``errno.EDQUOT``.
    file : str
        The file being written (its final name, not the staging one), or the folder.
    state : str
        What is left, in words (e.g. ``"the previous results in out are as they were"``).

    Examples
    --------
    >>> import errno
    >>> print(DiskFullError(errno.ENOSPC, "out/flight.html", "the previous results in out are as they were"))
    out/flight.html: no space left on device (ENOSPC) while writing; the previous results in out are as they were; free some space and rerun
    """

    def __init__(self, code: int, file: str, state: str):
        super().__init__(code, "no space left on device" if code == errno.ENOSPC else "disk quota exceeded", file)
        self.state = state

    def __str__(self) -> str:
        return _one_line(f"{self.filename}: {self.strerror} ({errno.errorcode.get(self.errno, self.errno)}) while "
                         f"writing; {self.state}; free some space and rerun")

    def __reduce__(self):
        return (type(self), (self.errno, self.filename, self.state))

    @staticmethod
    def cause(exc: BaseException) -> OSError | None:
        """The ``OSError`` of a full disk in ``exc`` or its chain of causes and contexts, or None.

        Examples
        --------
        >>> import errno
        >>> try:
        ...     try:
        ...         raise OSError(errno.ENOSPC, "No space left on device", "x.png")
        ...     except OSError as inner:
        ...         raise RuntimeError("the figure could not be saved") from inner
        ... except RuntimeError as outer:
        ...     DiskFullError.cause(outer).filename
        'x.png'
        >>> DiskFullError.cause(ValueError("no")) is None
        True
        """
        seen = set()
        while exc is not None and id(exc) not in seen:
            seen.add(id(exc))
            if isinstance(exc, OSError) and exc.errno in _DISK_FULL:
                return exc
            exc = exc.__cause__ or exc.__context__
        return None
