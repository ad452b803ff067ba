"""The :class:`Study`: a validated study file with its cases laid out."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import InputError
from ..metrics import HOLD_METRICS, METRICS, TRIM_METRICS
from ..validation import parse_toml, read_text
from ..scenario import load_scenario, packaged_scenarios
from . import schema
from .paths import Parameter, parse_parameter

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


def _lay_out(doc: schema.StudyDocument, params: list[Parameter]) -> tuple[np.ndarray, np.ndarray]:
    st = doc.study
    if st.design == "monte_carlo":
        dists = [_distribution(p) for p in doc.parameters]
        seeds = np.array([case_seed(st.seed, k) for k in range(st.cases)], dtype=np.uint64)
        values = np.empty((st.cases, len(dists)))
        for k, s in enumerate(seeds):
            u = np.random.default_rng(int(s)).random(len(dists))
            values[k] = [d.ppf(x) for d, x in zip(dists, u)]
        return values, seeds
    grids = [np.array(p.values) if p.values is not None else np.linspace(p.start, p.stop, p.num)
             for p in doc.parameters]
    if st.design == "full_factorial":
        values = np.array(list(itertools.product(*grids)), dtype=float)
    else:  # one at a time: the nominal case, then each parameter alone over its grid
        nominal = np.array([p.nominal for p in params])
        rows = [nominal]
        for j, g in enumerate(grids):
            for x in g:
                if x != nominal[j]:
                    row = nominal.copy()
                    row[j] = x
                    rows.append(row)
        values = np.array(rows)
    return values, np.zeros(len(values), dtype=np.uint64)


def study_from_dict(doc: dict, *, base_dir=None, source: str = "<study>", text: str = "") -> Study:
    """Build a :class:`Study` from a parsed TOML document (strict; errors name the key path)."""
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
    values, seeds = _lay_out(d, params)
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
        raise InputError.rule_only("", f"{exc.rule}; packaged studies: {packaged_studies()}",
                         file=str(path)) from None
    return loads_study(text, file=str(path), base_dir=path.parent)
