"""Running a study: one case, the results store, serial and Dask execution, the table."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import math
import multiprocessing
import os
import re
import sys
import time
import warnings
import weakref
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from .._files import atomic_path, atomic_write_text
from ..errors import InputError
from ..flight import fly, jsonable
from ..layout import V_Q, V_U, V_W
from ..results import check_results, prepare_output, result_set
from ..trim import TrimError, continuation_start, floquet_state_names, trim
from .study import Study, load_study, metric_names

__all__ = ["run_study", "load_results", "failure_counts", "failure_summary"]

#: Statuses a case row may hold: the simulator's (``completed``, ``envelope``, ``ground``, ...) plus these.
STATUSES = {"completed": "the case ran to its end", "no_trim": "no trim within tolerance (reason: best residual)",
            "invalid": "the case's values break a rule (e.g. a negative mass)",
            "error": "an unexpected exception in the case (reason: type and message)",
            "lost": "the worker running it died too often; retried when the study is run again"}
#: Statuses a rerun computes again (not results of the case itself).
RETRIED_STATUSES = ("lost",)

#: Dask settings of the local cluster :func:`run_study` starts itself (a client or scheduler you give keeps
#: its own). Every case is one long, serial computation, so the per-process services that watch short
#: tasks cost CPU that the cases need (measured in ``benchmarks/README.md``, Sweeps): the statistical
#: profiler (samples every worker thread's stack every 10 ms), the memory monitor (100 ms), the system
#: monitor (500 ms), the event-loop tick watchdog (20 ms) and work stealing (at most two tasks per thread
#: are in flight, so there is nothing to steal). Worker processes also run their BLAS, OpenMP and Numba
#: thread pools on one thread (one case per core).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "1s",
    "distributed.scheduler.work-stealing": False,
    "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                            "OPENBLAS_NUM_THREADS": 1, "NUMBA_NUM_THREADS": 1},
}

#: Name of the result set (``manifest.json``, :mod:`ornithopter.results`) holding ``results.parquet`` and
#: ``results.csv``.
RESULT_SET = "sweep"

#: Start method of the local cluster's worker processes where the platform has it and it is safe (Linux): a
#: forked worker starts with the package already imported (a spawned one imports it again, ≈ 2 s of CPU each)
#: and ends without the interpreter's teardown (a spawned worker that imported the package takes 1.5–2 s to
#: close); elsewhere Dask's default (spawn). Measured in ``benchmarks/README.md``, Sweeps.
LOCAL_START_METHOD = "fork"
#: Temporaries of atomic writes (``.<stem>.<random>.tmp<suffix>``) a killed run may leave in ``cases/``.
_TEMPORARY = re.compile(r"^\..+\.tmp(\.[A-Za-z0-9]+)?$")

_COLUMNS: "weakref.WeakKeyDictionary[Study, list]" = weakref.WeakKeyDictionary()


def table_columns(study: Study) -> list[str]:
    """Every column of the study's results table, in order.

    ``case``, ``seed``, the varied parameters, ``status``, ``reason``, the trim
    (``trim.<free parameter>``, ``trim.pitch``, ``trim.u``, ``trim.w``, ``trim.q``,
    ``trim.stable``, ``trim.n_evaluations``, ``trim.cold_start``: trimmed from a cold start, not by
    continuation from the nominal orbit, ``trim.homotopy_steps``: steps of the continuation's homotopy
    from the nominal values, 0 when it went straight), the kept summary metrics under their
    ``summary.json`` names (a per-joint metric as ``name.joint``, the Floquet
    moduli as ``floquet_moduli[k]``, by decreasing modulus), ``floquet_modulus_max`` and
    ``case_wall_time_s``.
    """
    if study in _COLUMNS:
        return list(_COLUMNS[study])
    sc = study.scenario
    cols = ["case", "seed", *study.parameter_names, "status", "reason"]
    if sc.trim_enabled:
        cols += [f"trim.{n}" for n in sc.trim_free] + ["trim.pitch", "trim.u", "trim.w", "trim.q", "trim.stable",
                                                      "trim.n_evaluations", "trim.cold_start", "trim.homotopy_steps"]
    for m in study.outputs or metric_names(sc, study.analysis):
        if m == "floquet_moduli":
            if study.floquet and sc.trim_enabled:
                cols += [f"floquet_moduli[{k}]" for k in range(len(floquet_state_names(sc)))]
                cols.append("floquet_modulus_max")
        elif m in ("joint_torque_max_Nm", "joint_mean_power_W"):
            cols += [f"{m}.{j}" for j in sc.vehicle.joint_names]
        else:
            cols.append(m)
    _COLUMNS[study] = cols + ["case_wall_time_s"]
    return list(_COLUMNS[study])


#: Nominal orbits of the studies this process ran cases of (continuation starts), by scenario.
_NOMINAL: dict = {}
_NOMINAL_KEYS: "weakref.WeakKeyDictionary[Study, str]" = weakref.WeakKeyDictionary()


def _nominal_orbit(study: Study, *, threads: int = 1):
    """The trimmed orbit of the study's nominal scenario, ready for continuation; None when it does not trim.

    Every case trims by continuation from this orbit (its state, parameters and
    an accurate Jacobian, :func:`~ornithopter.trim.continuation_start`) instead
    of from a cold guess. It is computed once per process and study scenario,
    and only from the nominal scenario, never from another case: a case's row
    does not depend on which cases ran before it in the same process. For a
    study with Floquet multipliers its own are formed by blocks too: under a
    law whose joints' errors evolve on their own the cases take its joints'
    blocks over (``TrimResult.joint_blocks_key``; 2 flights a case fewer).
    """
    key = _NOMINAL_KEYS.get(study)
    if key is None:
        sc = study.scenario
        text = json.dumps({"scenario": {k: v for k, v in sc.to_dict().items() if k != "source"},
                           "vehicle": repr(sc.vehicle), "floquet": bool(study.floquet)},
                          sort_keys=True, default=str)
        key = _NOMINAL_KEYS[study] = hashlib.sha256(text.encode()).hexdigest()
    if key not in _NOMINAL:
        try:
            nominal = trim(study.scenario, floquet="blocks" if study.floquet else False, workers=threads)
            nominal = continuation_start(study.scenario, nominal, workers=threads)
        except (TrimError, InputError):
            nominal = None
        if len(_NOMINAL) >= 4:
            _NOMINAL.pop(next(iter(_NOMINAL)))
        _NOMINAL[key] = nominal
    return _NOMINAL[key]


def run_case(study: Study, case: int, *, threads: int = 1):
    """Run one case of a study; never raises for a failing case.

    Parameters
    ----------
    study : Study
    case : int
        0-based index of the case.
    threads : int
        Threads for the case's own parallel flights (trim stencils, monodromy).

    Returns
    -------
    row : dict
        The case's row of the results table (:func:`table_columns`).
    trajectory : pandas.DataFrame or None
        The flight's trajectory when the study keeps trajectories.
    """
    wall0 = time.perf_counter()
    row: dict = {"case": int(case), "seed": int(study.seeds[case]),
                 **{n: float(v) for n, v in zip(study.parameter_names, study.values[case])}}
    traj = None
    try:
        sc = study.case_scenario(case)
    except InputError as exc:
        row.update(status="invalid", reason=str(exc))
        return _finish(study, row, None, wall0), None
    try:
        # Floquet multipliers by blocks where the law allows (the same multipliers, fewer flights)
        floquet = "blocks" if study.floquet else False
        start = _nominal_orbit(study, threads=threads) if sc.trim_enabled else None
        # where the continuation from the nominal orbit diverges, the way from the nominal values in steps
        path = functools.partial(study.case_scenario_at, case)
        if study.analysis == "trim" and sc.trim_enabled:
            t0 = time.perf_counter()
            tr = trim(sc, floquet=floquet, workers=threads, start=start, path=path)
            fm = tr.floquet_multipliers
            summary = {"trim_residual": float(tr.residual), "wall_time_s": time.perf_counter() - t0,
                       "floquet_moduli": None if fm is None else [float(abs(z)) for z in fm]}
            status, reason = "completed", "trimmed"
        else:  # the flight fly() flies: gusts, turbulence and the autopilot of the scenario included
            run = fly(sc, floquet=floquet, workers=threads, trim_start=start, trim_path=path)
            tr = run.trim
            summary = run.summary(diagnostics=False)  # a row keeps metrics only (metric_names)
            status, reason = run.result.status, run.result.reason
            traj = run.result.to_pandas() if study.trajectories else None
        row.update(status=status, reason=reason)
        if tr is not None:
            row.update({f"trim.{k}": float(v) for k, v in tr.parameters.items()})
            row.update({"trim.pitch": float(tr.pitch), "trim.u": float(tr.v0[V_U]), "trim.w": float(tr.v0[V_W]),
                        "trim.q": float(tr.v0[V_Q]), "trim.stable": tr.stable, "trim.n_evaluations": tr.n_evaluations,
                        "trim.cold_start": not tr.continued, "trim.homotopy_steps": tr.homotopy_steps})
        _metrics(study, row, summary)
    except TrimError as exc:
        row.update(status="no_trim", reason=str(exc))
    except InputError as exc:
        row.update(status="invalid", reason=str(exc))
    except Exception as exc:  # a failing case is a row, not a crash of the study
        row.update(status="error", reason=f"{type(exc).__name__}: {exc}")
    return _finish(study, row, traj, wall0), traj


def _metrics(study: Study, row: dict, summary: dict) -> None:
    for m in study.outputs or metric_names(study.scenario, study.analysis):
        v = summary.get(m)
        if m == "floquet_moduli":
            if v is not None:
                row.update({f"floquet_moduli[{k}]": float(x) for k, x in enumerate(v)})
                row["floquet_modulus_max"] = float(max(v))
        elif isinstance(v, dict):
            row.update({f"{m}.{j}": float(x) for j, x in v.items()})
        else:
            row[m] = v


def _finish(study, row, traj, wall0) -> dict:
    row["case_wall_time_s"] = time.perf_counter() - wall0
    cols = table_columns(study)
    return {c: jsonable(row.get(c)) for c in cols}


def _run_chunk(study: Study, cases: list[int]) -> list:
    """A Dask task: run several cases in a row (one thread each)."""
    logging.getLogger("numba").setLevel(logging.WARNING)
    return [run_case(study, k, threads=1) for k in cases]


class ResultStore:
    """The output folder of a study: one JSON file per finished case, then the table.

    Layout of ``folder``: ``study.toml`` (the study file), ``study.json``
    (its description, fingerprint and whether the results are complete),
    ``cases/case_NNNNNN.json`` (one row each, written atomically as the case
    finishes), ``trajectories/case_NNNNNN.parquet`` (when kept, written before
    the row), ``results.parquet`` and ``results.csv`` (written at the end,
    atomically, as the result set ``sweep`` of ``manifest.json``,
    :mod:`ornithopter.results`).

    ``study.json`` key ``complete`` is ``false`` from the moment a run starts
    until it has written the table of every case (none ``lost``); ``counts``
    gives the cases by status and ``n_done`` the cases with a row.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self._meta: dict = {}

    def check(self, study: Study) -> None:
        """Check the folder before any work (nothing is written but the folder itself).

        Raises
        ------
        InputError
            The path is a file, passes through a file, cannot be created or is
            not writable; or it holds something else than this study's results.
        """
        self.folder = prepare_output(self.folder)
        meta = self.folder / "study.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old = {}
            if old.get("fingerprint") != study.fingerprint():
                raise InputError("--output", str(self.folder),
                                 f"holds the results of another study ({old.get('name', '?')!r}, or the same one "
                                 "with other cases or settings): give another --output folder, or remove it")
        elif any(self.folder.iterdir()) and not (self.folder / "cases").is_dir():
            raise InputError("--output", str(self.folder), "exists and holds no study results: give an "
                                                            "empty or new folder")

    def open(self, study: Study) -> None:
        """Check the folder (:meth:`check`), remove what a killed run left, mark the results incomplete."""
        self.check(study)
        for sub in ("cases", "trajectories"):
            folder = self.folder / sub
            if folder.is_dir():
                for entry in folder.iterdir():
                    if _TEMPORARY.match(entry.name) and entry.is_file():
                        with contextlib.suppress(OSError):
                            entry.unlink()
        (self.folder / "cases").mkdir(exist_ok=True)
        if study.text:
            atomic_write_text(self.folder / "study.toml", study.text)
        self._meta = jsonable(study.to_dict())
        self._write_meta(complete=False, rows={})

    def _write_meta(self, *, complete: bool, rows: dict) -> None:
        counts = Counter(r["status"] for r in rows.values())
        meta = {**self._meta, "complete": bool(complete), "n_done": len(rows),
                "counts": dict(sorted(counts.items())),
                "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write_text(self.folder / "study.json", json.dumps(meta, indent=2) + "\n")

    def case_path(self, case: int) -> Path:
        """Path of one case's row."""
        return self.folder / "cases" / f"case_{case:06d}.json"

    def done(self) -> dict[int, dict]:
        """Rows of the finished cases (statuses in :data:`RETRIED_STATUSES` excluded)."""
        out = {}
        for p in sorted((self.folder / "cases").glob("case_*.json")):
            try:
                row = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if row.get("status") not in RETRIED_STATUSES:
                out[int(row["case"])] = row
        return out

    def write(self, row: dict, trajectory=None) -> None:
        """Write one case (its trajectory first, then its row), each atomically."""
        if trajectory is not None:
            with atomic_path(self.folder / "trajectories" / f"case_{row['case']:06d}.parquet") as tmp:
                trajectory.to_parquet(tmp)
        atomic_write_text(self.case_path(row["case"]), json.dumps(row) + "\n")

    def write_table(self, table: pd.DataFrame, n_cases: int | None = None) -> bool:
        """Write ``results.parquet`` and ``results.csv`` as one result set, then mark completeness.

        Both tables are staged and moved into place together (``manifest.json``
        lists them with sizes and hashes); ``study.json`` is rewritten last with
        ``complete`` true when the table holds every case of the study and none
        is ``lost``.

        Returns
        -------
        bool
            Whether the results are complete.
        """
        n = len(table) if n_cases is None else int(n_cases)
        complete = len(table) == n and not (table["status"] == "lost").any()
        rows = {int(c): {"status": s} for c, s in zip(table["case"], table["status"])}
        with result_set(self.folder, RESULT_SET, inputs={"study": self._meta.get("name"),
                                                         "fingerprint": self._meta.get("fingerprint"),
                                                         "complete": complete}) as stage:
            table.to_parquet(stage / "results.parquet", index=False)
            table.to_csv(stage / "results.csv", index=False)
        self._write_meta(complete=complete, rows=rows)
        return complete


def _table(study: Study, rows: dict[int, dict]) -> pd.DataFrame:
    cols = table_columns(study)
    df = pd.DataFrame([rows[k] for k in sorted(rows)], columns=cols)
    for c in cols:
        if c in ("status", "reason"):
            df[c] = df[c].astype("string")
        elif c in ("trim.stable", "trim.cold_start"):
            df[c] = df[c].astype("boolean")
        elif c in ("case", "seed"):
            df[c] = df[c].astype("uint64" if c == "seed" else "int64")
        elif c in ("trim.n_evaluations", "trim.homotopy_steps"):
            df[c] = df[c].astype("Int64")
        else:
            df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    return df


def load_results(folder) -> pd.DataFrame:
    """The results table of a study folder, as a DataFrame, and whether it is complete.

    Returns ``results.parquet``; a study still running or interrupted before
    its first table (or a table that cannot be read) gives the rows of its
    finished cases (``cases/``) instead.
    ``table.attrs`` says which:

    * ``complete`` (bool): the table holds every case of the study (none
      ``lost``), as written at the end of a run that finished, and the table
      files are the ones it wrote (``manifest.json``);
    * ``n_cases`` (int or None), ``counts`` (cases by status), ``fingerprint``
      (the study's SHA-256), ``source`` (``"results.parquet"`` or ``"cases"``)
      and ``problem`` (why it is not complete, or ``""``).

    A table that is not complete also raises a :class:`UserWarning` naming the folder.
    """
    folder = Path(folder)
    table_path = folder / "results.parquet"
    if not table_path.exists() and not (folder / "cases").is_dir():
        raise InputError.rule_only("", "no study results here (no results.parquet, no cases/)",
                         file=str(folder))
    try:
        meta = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = {}
    problem = ""
    table = None
    if table_path.exists():
        try:
            table = pd.read_parquet(table_path)
        except (OSError, ValueError) as exc:
            problem = f"results.parquet cannot be read ({type(exc).__name__}: {exc})"
    if table is not None:
        source = "results.parquet"
        status = check_results(folder)
        entry = status.sets.get(RESULT_SET)
        if entry is None:
            problem = "its table is not recorded in manifest.json (a run cut short while writing it)"
        elif not entry.complete:
            problem = "; ".join(entry.problems)
        elif meta.get("complete") is not True:
            problem = ("the study is not finished (study.json: complete = false): a run is going on or was "
                       "interrupted, or cases were lost; rerun the study to complete it")
    else:
        rows = []
        for p in sorted((folder / "cases").glob("case_*.json")):
            with contextlib.suppress(OSError, ValueError):
                rows.append(json.loads(p.read_text(encoding="utf-8")))
        table = pd.DataFrame(rows)
        source = "cases"
        problem = (problem or "no results table yet") + f": {len(rows)} finished cases read from cases/"
    counts = table["status"].value_counts().to_dict() if "status" in table else {}
    table.attrs.update(complete=not problem, n_cases=meta.get("n_cases"), fingerprint=meta.get("fingerprint"),
                       counts={str(k): int(v) for k, v in counts.items()}, source=source, problem=problem)
    if problem:
        warnings.warn(f"{folder}: partial study results: {problem}", UserWarning, stacklevel=2)
    return table


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_study(study, output=None, *, client=None, scheduler: str | None = None, workers: int | None = None,
              serial: bool = False, chunk_size: int | None = None, progress: bool = False,
              log=None) -> pd.DataFrame:
    """Run every case of a study not yet done; return the results table (one row per case).

    Parameters
    ----------
    study : Study, path or str
        A :class:`Study`, a study file or a packaged study name.
    output : path, optional
        Results folder (:class:`ResultStore`): each case is written as it
        finishes; cases already there are skipped (resume); ``results.parquet``
        and ``results.csv`` are written at the end. None: nothing is written.
    client : dask.distributed.Client, optional
        Run on the cluster of this client (left open).
    scheduler : str, optional
        Address of a running Dask scheduler to connect to (``tcp://host:8786``).
    workers : int, optional
        Worker processes of the local cluster started when neither ``client``
        nor ``scheduler`` is given (default: this machine's cores).
    serial : bool
        Run the cases one after the other in this process (no Dask).
    chunk_size : int, optional
        Cases per Dask task. Default: 1 for the first tasks, then enough for a
        task to take about 0.5 s (the per-task overhead stays below 1 %), capped so
        every worker still gets 4 tasks of what remains.
    progress : bool
        Progress bar (done / failed / remaining).
    log : callable, optional
        Called with one line of text at the start and end (the CLI prints them).

    Returns
    -------
    pandas.DataFrame
        Columns :func:`table_columns`, sorted by ``case``; ``attrs["complete"]``:
        every case has its row and none is ``lost``.

    Raises
    ------
    InputError
        Before any case runs: ``output`` is a file, passes through a file,
        cannot be created or written, or holds another study's results.
    ImportError
        Before any case runs and before ``output`` is made: the ``sweep`` extra is
        missing (pyarrow for ``output``, dask and distributed unless ``serial``).
    """
    if not isinstance(study, Study):
        study = load_study(study)
    _require_extra(("pyarrow",) * (output is not None) + ("dask", "distributed") * (not serial))
    if client is not None and scheduler is not None:
        raise ValueError("give client or scheduler, not both")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise InputError("--workers", workers, "must be a positive integer")
    store = None
    rows: dict[int, dict] = {}
    if output is not None:
        store = ResultStore(output)
        store.open(study)
        rows = {k: r for k, r in store.done().items() if k < study.n_cases}
    todo = [k for k in range(study.n_cases) if k not in rows]
    say = log or (lambda text: None)
    say(f"study {study.name!r}: {study.n_cases} cases, {len(rows)} already done, {len(todo)} to run")
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=study.n_cases, initial=len(rows), unit="case", desc=study.name, disable=None)
    failed = sum(1 for r in rows.values() if r["status"] != "completed")

    def finished(row, traj):
        nonlocal failed
        if store is not None:
            store.write(row, traj)
        rows[row["case"]] = row
        failed += row["status"] != "completed"
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=failed, remaining=study.n_cases - len(rows), refresh=False)

    t0 = time.perf_counter()
    try:
        if todo and serial:
            for k in todo:
                finished(*run_case(study, k, threads=1))
        elif todo:
            _run_dask(study, todo, finished, client=client, scheduler=scheduler, workers=workers,
                      chunk_size=chunk_size)
    finally:
        if bar is not None:
            bar.close()
    table = _table(study, rows)
    complete = len(table) == study.n_cases and not (table["status"] == "lost").any()
    if store is not None:
        complete = store.write_table(table, study.n_cases)
    table.attrs["complete"] = complete
    lost = int((table["status"] == "lost").sum())
    failures = failure_counts(table)
    table.attrs["failures"] = failures
    say(f"ran {len(todo)} cases in {time.perf_counter() - t0:.1f} s; {int((table['status'] == 'completed').sum())} "
        f"of {len(table)} completed" + (f"; {lost} lost to dying workers (run again to retry them)" if lost else "")
        + (f"; not completed: {failure_summary(table)}" if failures else ""))
    return table


def failure_counts(table: pd.DataFrame) -> dict[str, int]:
    """The cases that did not complete, counted by status (``invalid``, ``no_trim``, ``error``, ``ground``, ...).

    Parameters
    ----------
    table : pandas.DataFrame
        A results table (:func:`run_study`, :func:`load_results`).

    Returns
    -------
    dict of str to int
        Status -> number of cases, most frequent first; empty when every case completed.
    """
    if "status" not in table or table.empty:
        return {}
    counts = table.loc[table["status"] != "completed", "status"].value_counts()
    return {str(k): int(v) for k, v in counts.items()}


def failure_summary(table: pd.DataFrame) -> str:
    """One line counting the cases that did not complete, by status, with the first reason of each.

    E.g. ``invalid 2 (case 0: bodies.fuselage.mass = inf: must be finite ...)``; empty when every case
    completed.
    """
    parts = []
    for status, n in failure_counts(table).items():
        first = table[table["status"] == status].iloc[0]
        reason = " ".join(str(first.get("reason", "")).split())
        if len(reason) > 160:
            reason = reason[:157] + "..."
        parts.append(f"{status} {n} (case {int(first['case'])}: {reason})")
    return "; ".join(parts)


def _require_extra(modules) -> None:
    """Raise, before any work, the ImportError naming the ``sweep`` extra when one of ``modules`` is missing."""
    import importlib

    missing = []
    for name in dict.fromkeys(modules):
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise ImportError(f"run_study needs the `sweep` extra ({', '.join(missing)} not installed): "
                          "pip install 'ornithopter[sweep]'")


def _run_dask(study, todo, finished, *, client, scheduler, workers, chunk_size) -> None:
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    own = client is None
    if own:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError("--scheduler", scheduler, f"cannot connect to a Dask scheduler there "
                                                           f"({type(exc).__name__}: {exc})") from None
        else:
            settings = contextlib.ExitStack()
            settings.enter_context(dask.config.set(_local_cluster_config()))
            try:
                cluster = LocalCluster(n_workers=int(workers or _cores()), threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
                client = Client(cluster)
            except BaseException:
                settings.close()
                raise
    try:
        slots = max(1, sum(client.nthreads().values()))
        queue = list(todo)
        times: list[float] = []

        def next_chunk():
            if chunk_size is not None:
                n = int(chunk_size)
            elif len(times) < slots:
                n = 1
            else:
                mean = float(np.mean(times))
                n = max(1, min(math.ceil(0.5 / max(mean, 1e-3)), len(queue) // (4 * slots)))
            chunk, queue[:] = queue[:n], queue[n:]
            return chunk

        def submit(ac=None):
            chunk = next_chunk()
            if not chunk:
                return None
            fut = client.submit(_run_chunk, study, chunk, pure=False, key=f"study-{study.name}-{chunk[0]}-"
                                f"{os.getpid()}-{time.monotonic_ns()}")
            chunks[fut.key] = chunk
            if ac is not None:
                ac.add(fut)
            return fut

        chunks: dict[str, list[int]] = {}
        first = [f for f in (submit() for _ in range(2 * slots)) if f is not None]
        ac = as_completed(first, with_results=False)
        for fut in ac:
            chunk = chunks.pop(fut.key)
            try:
                results = fut.result()
            except Exception as exc:  # the worker died too often (KilledWorker) or the task could not run
                results = [(_lost(study, k, exc), None) for k in chunk]
            for row, traj in results:
                times.append(row["case_wall_time_s"])
                finished(row, traj)
            fut.release()
            submit(ac)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
                settings.close()


def _local_cluster_config() -> dict:
    """:data:`LOCAL_CLUSTER_CONFIG`, the worker environment merged over the one Dask already sets, and the workers'
    start method (:data:`LOCAL_START_METHOD` on Linux)."""
    import dask
    import distributed  # noqa: F401  (loads the defaults of the distributed.* settings)

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    env.update(LOCAL_CLUSTER_CONFIG["distributed.nanny.pre-spawn-environ"])
    config = {**LOCAL_CLUSTER_CONFIG, "distributed.nanny.pre-spawn-environ": env}
    if sys.platform.startswith("linux") and LOCAL_START_METHOD in multiprocessing.get_all_start_methods():
        config["distributed.worker.multiprocessing-method"] = LOCAL_START_METHOD
    return config


def _lost(study, case, exc) -> dict:
    row = {"case": case, "seed": int(study.seeds[case]),
           **{n: float(v) for n, v in zip(study.parameter_names, study.values[case])},
           "status": "lost", "reason": f"{type(exc).__name__}: {exc}", "case_wall_time_s": float("nan")}
    return {c: jsonable(row.get(c)) for c in table_columns(study)}
