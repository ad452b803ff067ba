"""The :class:`Study`: a validated study file with its cases laid out."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import InputError
from ..limits import LIMITS
from ..metrics import HOLD_METRICS, METRICS, TRIM_METRICS
from ..validation import parse_toml, read_text
from ..scenario import load_scenario, packaged_scenarios
from . import schema
from .paths import Parameter, parse_parameter, physical_range

__all__ = ["Study", "load_study", "loads_study", "packaged_studies"]

#: Metrics of a flight a study can keep, beyond the window and hold metrics of :mod:`ornithopter.metrics`.
_RUN_METRICS = ("trim_residual", "floquet_moduli", "wall_time_s", "simulation_wall_time_s", "real_time_factor",
                "duration_s")


def metric_names(scenario, analysis: str) -> list[str]:
    """The ``summary.json`` metrics a study with this ``analysis`` can keep (``[run] outputs``).

    ``flight``: every metric of :mod:`ornithopter.metrics` (window and command-holding ones) and
    the run's own (trim residual, Floquet moduli, timings, duration); ``trim``: the trim's.
    """
    if analysis == "flight":
        return [*METRICS, *HOLD_METRICS, *_RUN_METRICS]
    return list(TRIM_METRICS)

#: Folder of the packaged studies.
STUDY_FOLDER = Path(str(resources.files("ornithopter.studies") / "data"))


def case_seed(seed: int, case: int) -> int:
    """The seed of one case: the first 64-bit word of ``SeedSequence(seed, spawn_key=(case,))``.

    Case ``k`` draws its values from ``numpy.random.default_rng(case_seed(seed, k))``, so a case's
    values depend on the study seed and its index only (not on the worker count or the order cases run).

    >>> case_seed(1, 0) == case_seed(1, 0), case_seed(1, 0) == case_seed(1, 1)
    (True, False)
    """
    return int(np.random.SeedSequence(int(seed), spawn_key=(int(case),)).generate_state(1, np.uint64)[0])


def _distribution(p: schema.ParameterTable):
    """The frozen scipy.stats distribution of a Monte Carlo parameter."""
    if p.distribution == "uniform":
        return stats.uniform(loc=p.low, scale=p.high - p.low)
    if p.distribution == "normal":
        return stats.norm(loc=p.mean, scale=p.std)
    if p.distribution == "truncated_normal":
        return stats.truncnorm((p.low - p.mean) / p.std, (p.high - p.mean) / p.std, loc=p.mean, scale=p.std)
    return stats.lognorm(s=p.sigma, scale=p.median)


@dataclass(frozen=True, eq=False)
class Study:
    """A study: base scenario, parameters, design, what runs per case; its cases laid out.

    Attributes
    ----------
    name, description : str
    design : {"full_factorial", "one_at_a_time", "monte_carlo"}
    scenario : Scenario
        The base scenario (with ``[run] duration`` applied).
    parameters : tuple of Parameter
    analysis : {"trim", "flight"}
    floquet, trajectories : bool
    outputs : tuple of str
        Summary metrics kept (empty: all).
    seed : int
    values : (n_cases, n_parameters) ndarray
        The value of every parameter in every case (``set``: the field's units; ``scale``: factors).
    seeds : (n_cases,) ndarray of uint64
        Per-case seeds (:func:`case_seed`; 0 for grids).
    source : str
        The study file.
    text : str
        The study file's text.
    """

    name: str
    description: str
    design: str
    scenario: object
    parameters: tuple
    analysis: str
    floquet: bool
    trajectories: bool
    outputs: tuple
    seed: int
    values: np.ndarray
    seeds: np.ndarray
    source: str = "<study>"
    text: str = ""
    document: dict = field(default_factory=dict, repr=False)

    @property
    def n_cases(self) -> int:
        """Number of cases."""
        return int(self.values.shape[0])

    @property
    def parameter_names(self) -> list[str]:
        """Names of the varied parameters (their columns in the results table)."""
        return [p.name for p in self.parameters]

    def cases(self) -> pd.DataFrame:
        """The case table: ``case``, ``seed`` and one column per parameter.

        >>> study = load_study("paper_monte_carlo_small")
        >>> study.cases().shape
        (24, 7)
        """
        df = pd.DataFrame(self.values, columns=self.parameter_names)
        df.insert(0, "seed", self.seeds)
        df.insert(0, "case", np.arange(self.n_cases))
        return df

    def case_scenario(self, case: int):
        """The scenario case ``case`` flies (InputError when its values break a rule)."""
        from .paths import apply_values

        return apply_values(self.scenario, self.parameters, self.values[case])

    def case_scenario_at(self, case: int, fraction: float):
        """The scenario a fraction of the way from the nominal one to case ``case``'s.

        Every varied parameter at ``nominal + fraction * (value - nominal)`` (its nominal
        value: the base scenario's for ``set``, 1 for ``scale``): the way a trim's homotopy
        follows from the nominal orbit to the case's (``trim(..., path=...)``).

        Parameters
        ----------
        case : int
            0-based index of the case.
        fraction : float
            0: the nominal values, 1: the case's (:meth:`case_scenario`).

        Returns
        -------
        Scenario

        Raises
        ------
        InputError
            When the values break a rule.

        >>> study = load_study("paper_monte_carlo_small")
        >>> mass = study.scenario.vehicle.body("fuselage").mass
        >>> half = study.case_scenario_at(1, 0.5).vehicle.body("fuselage").mass
        >>> bool(abs(half / mass - (1.0 + study.values[1, 0]) / 2.0) < 1e-12)
        True
        """
        from .paths import apply_values

        nominal = np.array([p.nominal for p in self.parameters], dtype=float)
        values = nominal + float(fraction) * (np.asarray(self.values[case], dtype=float) - nominal)
        return apply_values(self.scenario, self.parameters, values)

    def fingerprint(self) -> str:
        """SHA-256 of what decides the results: base scenario, run settings and every case's values."""
        body = {"scenario": self.scenario.to_dict(), "vehicle": repr(self.scenario.vehicle),
                "parameters": [(p.name, p.mode) for p in self.parameters], "analysis": self.analysis,
                "floquet": self.floquet, "trajectories": self.trajectories, "outputs": list(self.outputs),
                "values": self.values.tolist(), "seeds": [int(s) for s in self.seeds]}
        body["scenario"].pop("source", None)
        return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()

    def to_dict(self) -> dict:
        """JSON-friendly description (written to ``study.json`` beside the results)."""
        return {"name": self.name, "description": self.description, "design": self.design, "seed": self.seed,
                "n_cases": self.n_cases, "analysis": self.analysis, "floquet": self.floquet,
                "trajectories": self.trajectories, "outputs": list(self.outputs),
                "parameters": [{"name": p.name, "mode": p.mode, "kind": p.kind, "nominal": p.nominal,
                                **{k: v for k, v in spec.items() if k not in ("name", "mode")}}
                               for p, spec in zip(self.parameters, self.document.get("parameters", []))],
                "scenario": self.scenario.name, "source": self.source, "fingerprint": self.fingerprint()}


#: A distribution may put at most this probability outside its parameter's physical range (docs/sweeps.md).
OUTSIDE_PROBABILITY = 1e-6
#: Studies of at least this many cases show a progress bar (on a terminal) while their cases are laid out.
_PROGRESS_FROM = 200_000


def _check_ranges(d: schema.StudyDocument, params: list[Parameter], scenario) -> None:
    """Refuse grid values and distributions that leave their parameter's physical range, before any case."""
    for i, p in enumerate(d.parameters):
        key = f"parameters[{i}]"
        low, high, limit = physical_range(scenario, p.name, p.mode)
        what = (f"the physical range of {p.name} ({'scale factors ' if p.mode == 'scale' else ''}"
                f"[{low:.6g}, {high:.6g}], from limit {limit!r})")
        if d.study.design in schema.GRID_DESIGNS:
            given = ("values", p.values) if p.values is not None else None
            for k, v in ([given] if given else [("start", p.start), ("stop", p.stop)]):
                vals = v if isinstance(v, tuple) else (v,)
                bad = next((x for x in vals if not low <= x <= high), None)
                if bad is not None:
                    raise InputError(f"{key}.{k}", bad if k != "values" else list(vals),
                                     f"{bad:g} is outside {what}")
            continue
        dist = _distribution(p)
        with np.errstate(all="ignore"):
            outside = float(dist.cdf(low) + dist.sf(high))
        if outside <= OUTSIDE_PROBABILITY:
            continue
        centre = {"uniform": "low", "truncated_normal": "low", "normal": "mean", "lognormal": "median"}[p.distribution]
        spread = {"uniform": "high", "truncated_normal": "high", "normal": "std", "lognormal": "sigma"}[p.distribution]
        c = getattr(p, centre)
        k = centre if not low <= c <= high else spread
        prob = "an undefined probability" if not math.isfinite(outside) else f"probability {outside:.3g}"
        raise InputError(f"{key}.{k}", getattr(p, k),
                         f"the {p.distribution.replace('_', ' ')} distribution puts {prob} outside {what}; at most "
                         f"{OUTSIDE_PROBABILITY:g} is allowed (narrow it, or use a truncated_normal inside the range)")


def _lay_out(doc: schema.StudyDocument, params: list[Parameter], *, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """The cases' values (n_cases, n_parameters) and seeds; ``progress(n)`` is called as cases are laid out."""
    st = doc.study
    if st.design == "monte_carlo":
        dists = [_distribution(p) for p in doc.parameters]
        seeds = np.empty(st.cases, dtype=np.uint64)
        u = np.empty((st.cases, len(dists)))
        step = 10_000
        for k0 in range(0, st.cases, step):  # per case: its own seed and generator (values independent of order)
            for k in range(k0, min(k0 + step, st.cases)):
                seeds[k] = case_seed(st.seed, k)
                u[k] = np.random.default_rng(int(seeds[k])).random(len(dists))
            if progress is not None:
                progress(min(step, st.cases - k0))
        values = np.column_stack([d.ppf(u[:, j]) for j, d in enumerate(dists)]) if dists else u
        return values, seeds
    grids = [np.array(p.values) if p.values is not None else np.linspace(p.start, p.stop, p.num)
             for p in doc.parameters]
    if st.design == "full_factorial":  # the order of itertools.product: the last parameter varies fastest
        values = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, len(grids))
    else:  # one at a time: the nominal case, then each parameter alone over its grid
        nominal = np.array([p.nominal for p in params])
        blocks = [nominal[None, :]]
        for j, g in enumerate(grids):
            g = g[g != nominal[j]]
            block = np.repeat(nominal[None, :], len(g), axis=0)
            block[:, j] = g
            blocks.append(block)
        values = np.concatenate(blocks)
    if progress is not None:
        progress(len(values))
    return values, np.zeros(len(values), dtype=np.uint64)


def study_from_dict(doc: dict, *, base_dir=None, source: str = "<study>", text: str = "", progress=None) -> Study:
    """Build a :class:`Study` from a parsed TOML document (strict; errors name the key path).

    Before the cases are laid out, the design's size is checked against the ``cases`` limit
    (:func:`ornithopter.studies.schema.grid_size`) and every grid value and distribution against its
    parameter's physical range (:func:`ornithopter.studies.paths.physical_range`; a distribution may put
    at most :data:`OUTSIDE_PROBABILITY` outside it). ``progress(n)``, if given, is called as cases are
    laid out; without it, a study of 200 000 cases or more shows a progress bar on a terminal.
    """
    d = schema.validate_study(doc)
    sc_name = d.study.scenario
    path = Path(sc_name)
    if not path.is_absolute() and base_dir is not None and (Path(base_dir) / path).exists():
        path = Path(base_dir) / path
    if not path.exists() and sc_name not in packaged_scenarios():
        raise InputError("study.scenario", sc_name, f"neither a packaged scenario ({packaged_scenarios()}) "
                                                    "nor an existing scenario file")
    scenario = load_scenario(path if path.exists() else sc_name)
    if d.run.duration is not None:
        try:
            scenario = scenario.replace(duration=d.run.duration)
        except InputError as exc:
            raise InputError("run.duration", d.run.duration, exc.rule) from None
    if d.run.analysis == "flight" and not scenario.trim_enabled:
        pass  # a flight from the cycle-averaged guess is allowed (the scenario says so)
    params = [parse_parameter(p.name, p.mode, scenario, key=f"parameters[{i}].name")
              for i, p in enumerate(d.parameters)]
    known = metric_names(scenario, d.run.analysis)
    for i, name in enumerate(d.run.outputs):
        if name not in known:
            raise InputError(f"run.outputs[{i}]", name, f"unknown metric (metrics: {', '.join(known)})")
    _check_ranges(d, params, scenario)
    n_cases = d.study.cases if d.study.design == "monte_carlo" else schema.grid_size(d)
    bar = None
    if progress is None and n_cases >= _PROGRESS_FROM:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_cases, unit=" cases", desc="laying out the cases", leave=False, disable=None)
        progress = bar.update
    try:
        values, seeds = _lay_out(d, params, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    if len(values) > LIMITS["cases"].high:  # one_at_a_time, counted exactly (grid values equal to the nominal dropped)
        lim = LIMITS["cases"]
        raise InputError("study.design", d.study.design, f"the grids make {len(values)} cases: more than "
                         f"{int(lim.high)} (limit 'cases', docs/inputs.md); {lim.fix}")
    bad = np.flatnonzero(~np.isfinite(values).all(axis=0))
    if bad.size:
        j = int(bad[0])
        raise InputError(f"parameters[{j}]", d.parameters[j].name, "its distribution draws values that are not finite")
    return Study(name=d.study.name, description=d.study.description, design=d.study.design, scenario=scenario,
                 parameters=tuple(params), analysis=d.run.analysis, floquet=d.run.floquet,
                 trajectories=d.run.trajectories, outputs=d.run.outputs, seed=d.study.seed, values=values,
                 seeds=seeds, source=source, text=text, document=doc)


def loads_study(text: str, *, file: str = "<string>", base_dir=None) -> Study:
    """Parse a study from TOML text; errors name ``file``."""
    doc = parse_toml(text, file)
    try:
        return study_from_dict(doc, base_dir=base_dir, source=file, text=text)
    except InputError as exc:
        if exc.file:
            raise
        raise exc.with_file(file) from None


def packaged_studies() -> list[str]:
    """Names of the studies shipped with the package.

    >>> packaged_studies()
    ['paper_monte_carlo', 'paper_monte_carlo_small']
    """
    return sorted(p.stem for p in STUDY_FOLDER.glob("*.toml"))


def load_study(path) -> Study:
    """Load a study TOML file, or a packaged study by name (scenario paths inside are relative to the file)."""
    path = Path(path)
    if not path.exists() and path.suffix == "" and str(path) in packaged_studies():
        path = STUDY_FOLDER / f"{path}.toml"
    try:
        text = read_text(path, "study file")
    except InputError as exc:
        if exc.has_value:  # too large: the size, the limit and the fix say it all
            raise
        raise InputError.rule_only("", f"{exc.rule}; packaged studies: {packaged_studies()}",
                         file=str(path)) from None
    return loads_study(text, file=str(path), base_dir=path.parent)
