"""The study schema: every table, key, rule and default of a study file, in one place.

A study file is TOML:

.. code-block:: toml

    [study]
    name = "mass_and_lift"
    scenario = "paper_level_flight"   # packaged scenario name, or a path relative to this file
    design = "monte_carlo"            # full_factorial | one_at_a_time | monte_carlo
    cases = 200                       # monte_carlo: number of cases
    seed = 1                          # monte_carlo: the study seed (per-case seeds derive from it)

    [run]
    analysis = "flight"               # trim | flight (trim, then simulate `duration`)
    duration = 5.0                    # default: the scenario's
    floquet = true                    # Floquet multipliers of each trimmed orbit
    outputs = []                      # summary metrics kept (empty: all)
    trajectories = false              # keep each case's trajectory (trajectories/case_NNNNNN.parquet)

    [[parameters]]
    name = "bodies.fuselage.mass"     # ornithopter.studies.paths: what may be varied
    mode = "scale"                    # set (default) | scale
    distribution = "normal"           # uniform | normal | truncated_normal | lognormal
    mean = 1.0
    std = 0.02

Grid parameters give ``values = [...]`` or ``start``, ``stop``, ``num``
(``num`` evenly spaced values, both ends included) instead of a distribution.
Validation is strict and happens before any work: unknown keys, wrong types,
NaN, out-of-range values and impossible combinations raise
:class:`~ornithopter.errors.InputError` naming the key path
(``parameters[1].std``), the value and the rule.

>>> validate_study({"study": {"name": "s", "design": "one_at_a_time"},
...                 "parameters": [{"name": "stroke.amplitude", "values": [0.5, 0.7]}]}).run.analysis
'flight'
>>> validate_study({"study": {"name": "s", "design": "monte_carlo", "cases": 10},
...                 "parameters": [{"name": "bodies.fuselage.mass", "distribution": "normal", "mean": 1.0}]})
Traceback (most recent call last):
...
ornithopter.errors.InputError: parameters[0].std: required key is missing: a normal distribution needs mean and std
"""

from __future__ import annotations

import math
import numbers
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, ValidationError

from ..errors import InputError
from ..limits import LIMITS
from ..validation import Flag, Number, Positive, StrictTable, Text, bounded, bounded_rule, first_error, input_error
from ..validation import choice as _choice
from ..validation import rule as _rule

__all__ = ["StudyDocument"]

#: Designs: how cases are made from the parameters.
DESIGNS = ("full_factorial", "one_at_a_time", "monte_carlo")
GRID_DESIGNS = ("full_factorial", "one_at_a_time")
#: Distributions and the keys each needs.
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                 "truncated_normal": ("mean", "std", "low", "high"), "lognormal": ("median", "sigma")}
#: What runs per case.
ANALYSES = ("trim", "flight")


def _int(minimum, limit="cases"):
    def check(value):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
            raise _rule(f"must be an integer >= {minimum}")
        lim = LIMITS[limit]
        if limit == "cases" and value > lim.high:  # a size: the limit and what to do instead
            raise _rule(f"more than {int(lim.high)} cases (limit 'cases', docs/inputs.md); {lim.fix}")
        return bounded(value, limit)

    return BeforeValidator(check)


def _numbers(value):
    if not isinstance(value, list) or not value:
        raise _rule("must be a non-empty list of numbers")
    for i, x in enumerate(value):
        if bounded_rule(x, "parameter") is not None:
            raise _rule(f"must be a finite number; {LIMITS['parameter'].rule}", index=i)
    if len(set(value)) != len(value):
        raise _rule("values must not repeat")
    return tuple(float(x) for x in value)


def _names(value):
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise _rule("must be a list of metric names")
    return tuple(value)


def _tables(value):
    if not isinstance(value, list) or not value or not all(isinstance(x, dict) for x in value):
        raise _rule("must be one or more [[parameters]] tables")
    return value


class _Table(StrictTable):
    """A strict study table."""


class StudyTable(_Table):
    """``[study]``: name, base scenario, design."""

    name: Text = Field(description="name of the study (required)")
    description: Text = Field("", description="free text")
    scenario: Text = Field("paper_level_flight", description="packaged scenario name or scenario file (relative "
                                                              "to the study file)")
    design: Annotated[str, _choice(DESIGNS, "design")] = Field(description="how cases are made (required)")
    cases: Annotated[int, _int(1)] | None = Field(None, description="monte_carlo: number of cases (required there)")
    seed: Annotated[int, _int(0, "seed")] = Field(0, description="monte_carlo: study seed; case k draws from "
                                                         "SeedSequence(seed, spawn_key=(k,))")


class RunTable(_Table):
    """``[run]``: what runs per case and what is kept."""

    analysis: Annotated[str, _choice(ANALYSES, "analysis")] = Field(
        "flight", description="trim: trim (and Floquet multipliers) only; flight: trim, then simulate duration")
    duration: Positive | None = Field(None, description="simulated time after trim [s] (default: the scenario's)")
    floquet: Flag = Field(True, description="Floquet multipliers of each trimmed orbit")
    outputs: Annotated[tuple[str, ...], BeforeValidator(_names)] = Field(
        (), description="summary metrics kept in the table (empty: all)")
    trajectories: Flag = Field(False, description="keep each case's trajectory as Parquet")


class ParameterTable(_Table):
    """``[[parameters]]``: one varied parameter: a grid or a distribution."""

    name: Text = Field(description="parameter name or vehicle path (required)")
    mode: Annotated[str, _choice(("set", "scale"), "mode")] = Field(
        "set", description="set: the value replaces the field; scale: it multiplies the base value")
    values: Annotated[tuple[float, ...], BeforeValidator(_numbers)] | None = None
    start: Number | None = None
    stop: Number | None = None
    num: Annotated[int, _int(2)] | None = None
    distribution: Annotated[str, _choice(tuple(DISTRIBUTIONS), "distribution")] | None = None
    low: Number | None = None
    high: Number | None = None
    mean: Number | None = None
    std: Positive | None = None
    median: Positive | None = None
    sigma: Positive | None = None


class StudyDocument(_Table):
    """A whole study document."""

    study: StudyTable
    run: RunTable = RunTable()
    parameters: Annotated[list[ParameterTable], BeforeValidator(_tables)]


_GRID_KEYS = ("values", "start", "stop", "num")
_RANDOM_KEYS = ("distribution", "low", "high", "mean", "std", "median", "sigma")


def validate_study(doc: Any) -> StudyDocument:
    """Check a parsed study document (nested dicts, as TOML gives) against the schema.

    Returns
    -------
    StudyDocument
        With every default filled in.

    Raises
    ------
    InputError
        For the first problem found (no file named: the caller adds it).
    """
    if not isinstance(doc, dict):
        raise InputError("", doc, "a study must be a table")
    try:
        out = StudyDocument.model_validate(doc)
    except ValidationError as exc:
        raise input_error(first_error(exc.errors()), doc, StudyDocument) from None
    _check_combinations(out, doc)
    return out


def grid_size(d: StudyDocument) -> int:
    """The number of cases a grid design makes, counted from the design before it is laid out.

    ``full_factorial``: the product of the grid sizes (an exact integer, however large);
    ``one_at_a_time``: the nominal case and each grid value, ``1 + sum(sizes)`` (a grid value equal
    to the nominal one makes no case of its own, so the design may make up to one case per
    parameter fewer). 0 for a ``monte_carlo`` design.
    """
    sizes = [len(p.values) if p.values is not None else p.num for p in d.parameters]
    if d.study.design == "full_factorial":
        return math.prod(sizes)
    if d.study.design == "one_at_a_time":
        return 1 + sum(sizes)
    return 0


def _check_size(d: StudyDocument) -> None:
    """Refuse a design of more cases than the ``cases`` limit, before any case is laid out."""
    if d.study.design not in GRID_DESIGNS:
        return
    n = grid_size(d)
    slack = len(d.parameters) if d.study.design == "one_at_a_time" else 0  # nominal values among the grids
    lim = LIMITS["cases"]
    if n - slack > lim.high:
        sizes = [len(p.values) if p.values is not None else p.num for p in d.parameters]
        total = str(n) if n < 10 ** 16 else f"{n:.3e}"
        count = (f"{' x '.join(map(str, sizes[:8]))}{' x ...' if len(sizes) > 8 else ''} = {total}"
                 if d.study.design == "full_factorial" else f"about {total}")
        raise InputError("study.design", d.study.design,
                         f"the grids make {count} cases: more than {int(lim.high)} "
                         f"(limit 'cases', docs/inputs.md); {lim.fix}")


def _check_combinations(d: StudyDocument, doc: dict) -> None:
    st = d.study
    grid = st.design in GRID_DESIGNS
    if st.design == "monte_carlo" and st.cases is None:
        raise InputError.rule_only("study.cases", "required key is missing: a monte_carlo design needs the number "
                                                  "of cases")
    if grid and st.cases is not None:
        raise InputError("study.cases", st.cases, f"a {st.design} design makes its cases from the parameters' "
                                                  "values: leave cases out")
    names = [p.name for p in d.parameters]
    for i, p in enumerate(d.parameters):
        key = f"parameters[{i}]"
        given = set(doc["parameters"][i])
        if p.name in names[:i]:
            raise InputError(f"{key}.name", p.name, "parameter varied twice")
        if grid:
            extra = sorted(given & set(_RANDOM_KEYS))
            if extra:
                raise InputError(f"{key}.{extra[0]}", doc["parameters"][i][extra[0]],
                                 f"a {st.design} design takes grid values (values, or start/stop/num), "
                                 "not distributions")
            if p.values is None and (p.start is None or p.stop is None or p.num is None):
                if p.values is None and not (given & {"start", "stop", "num"}):
                    raise InputError.rule_only(f"{key}.values", "required key is missing: give values = [...] or "
                                                                "start, stop and num")
                missing = [k for k in ("start", "stop", "num") if getattr(p, k) is None]
                raise InputError.rule_only(f"{key}.{missing[0]}",
                                           "required key is missing: give start, stop and num together")
            if p.values is not None and given & {"start", "stop", "num"}:
                k = sorted(given & {"start", "stop", "num"})[0]
                raise InputError(f"{key}.{k}", doc["parameters"][i][k], "give values or start/stop/num, not both")
            if p.values is None and p.start == p.stop:
                raise InputError(f"{key}.stop", p.stop, "must differ from start")
        else:
            extra = sorted(given & set(_GRID_KEYS))
            if extra:
                raise InputError(f"{key}.{extra[0]}", doc["parameters"][i][extra[0]],
                                 "a monte_carlo design draws from distributions, not grid values")
            if p.distribution is None:
                raise InputError.rule_only(f"{key}.distribution",
                                           f"required key is missing (choose from {list(DISTRIBUTIONS)})")
            needed = DISTRIBUTIONS[p.distribution]
            for k in needed:
                if getattr(p, k) is None:
                    joined = " and ".join(needed) if len(needed) == 2 else ", ".join(needed)
                    raise InputError.rule_only(f"{key}.{k}", f"required key is missing: a "
                                               f"{p.distribution.replace('_', ' ')} distribution needs {joined}")
            for k in sorted(set(_RANDOM_KEYS) - {"distribution"} - set(needed)):
                if k in given:
                    raise InputError(f"{key}.{k}", doc["parameters"][i][k],
                                     f"not a parameter of the {p.distribution} distribution (it takes "
                                     f"{', '.join(needed)})")
            if p.low is not None and p.high is not None and not p.low < p.high:
                raise InputError(f"{key}.high", p.high, f"must be above low ({p.low})")
            if p.distribution == "truncated_normal" and not p.low < p.mean < p.high:
                raise InputError(f"{key}.mean", p.mean, f"must lie between low ({p.low}) and high ({p.high})")
    _check_size(d)
