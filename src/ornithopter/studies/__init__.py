"""Parameter sweeps and Monte Carlo studies: many flights, on this machine's cores or a Dask cluster.

A study file (TOML, :mod:`ornithopter.studies.schema`) names a base scenario,
the parameters to vary (:mod:`ornithopter.studies.paths`: the trim vocabulary,
flight conditions and vehicle fields), a design (full-factorial or
one-at-a-time grids, or Monte Carlo draws with per-case seeds) and what runs
per case. :func:`run_study` runs it on a local Dask cluster (or a given
client, or a scheduler address, or serially), writes each finished case at
once into the output folder, resumes what an interrupted run left, and returns
one tidy table; :mod:`ornithopter.studies.report` draws its figures.

.. code-block:: python

    from ornithopter.studies import load_study, run_study
    table = run_study("paper_monte_carlo_small", "out/mc", workers=2)
    (table["status"] == "completed").mean()

See ``docs/sweeps.md``.
"""

from .paths import CONDITIONS, Parameter, apply_values, parse_parameter
from .runner import (LOCAL_CLUSTER_CONFIG, RESULT_SET, RETRIED_STATUSES, STATUSES, ResultStore, load_results,
                     metric_names, run_case, run_study, table_columns)
from .schema import StudyDocument, validate_study
from .study import STUDY_FOLDER, Study, case_seed, load_study, loads_study, packaged_studies, study_from_dict

__all__ = ["Study", "load_study", "loads_study", "packaged_studies", "run_study", "load_results", "StudyDocument"]
