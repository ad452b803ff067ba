"""Figures and statistics of a study's results table.

* :func:`sensitivity`: the effect of a one-standard-deviation change of each
  input on a metric, from a linear regression of the metric on all inputs
  (ordinary least squares), with confidence intervals from the regression's
  standard errors (Student t) — the numbers behind the tornado;
* :func:`success_rate`: the fraction of completed cases with its Wilson interval;
* the standard figures of a study folder (metric vs parameter, histograms,
  success rate, the sensitivity tornado) are drawn from them by
  :func:`ornithopter.plots.study.save_report`.

>>> import numpy as np, pandas as pd
>>> rng = np.random.default_rng(0)
>>> df = pd.DataFrame({"a": rng.normal(size=400), "b": rng.normal(size=400)})
>>> df["y"] = 2.0 * df["a"] + 0.5 * df["b"] + 0.1 * rng.normal(size=400)
>>> s = sensitivity(df, "y", ["a", "b"])
>>> list(s.index), bool(abs(s.loc["a", "effect"] / df["a"].std() - 2.0) < 0.02)
(['a', 'b'], True)
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["sensitivity"]

#: Metrics drawn when none are asked for (those present in the table).
DEFAULT_METRICS = ("trim.wing.incidence", "trim.wing.twist_gain", "trim.pitch", "floquet_modulus_max",
                   "joint_mean_power_W.theta11", "pitch_amplitude_rad", "mean_airspeed_m_s")


def sensitivity(table: pd.DataFrame, metric: str, parameters, *, confidence: float = 0.95) -> pd.DataFrame:
    """Effect of each input on a metric: regression slope times the input's standard deviation.

    Parameters
    ----------
    table : DataFrame
        Rows with finite metric values are used.
    metric : str
    parameters : sequence of str
        Input columns.
    confidence : float
        Level of the intervals.

    Returns
    -------
    DataFrame
        Indexed by parameter, sorted by decreasing \\|effect\\|: ``effect`` (the change of the
        metric for a one-standard-deviation increase of the input, the others held; metric
        units), ``low``, ``high`` (its interval), ``slope``, ``std_error``, ``n``.
    """
    cols = list(parameters)
    data = table[cols + [metric]].apply(pd.to_numeric, errors="coerce").dropna()
    n, k = len(data), len(cols)
    x = data[cols].to_numpy(float)
    y = data[metric].to_numpy(float)
    sd = x.std(axis=0, ddof=1) if n > 1 else np.zeros(k)
    keep = sd > 0
    if n <= int(keep.sum()) + 1:
        raise ValueError(f"{n} usable rows: too few to regress {metric} on {int(keep.sum())} inputs")
    a = np.column_stack([np.ones(n), x[:, keep]])
    beta, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ beta
    dof = n - a.shape[1]
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(a.T @ a)
    se = np.sqrt(np.diag(cov))[1:]
    t = stats.t.ppf(0.5 + confidence / 2.0, dof)
    slope = np.full(k, np.nan)
    err = np.full(k, np.nan)
    slope[keep], err[keep] = beta[1:], se
    effect = slope * sd
    out = pd.DataFrame({"effect": effect, "low": effect - t * err * sd, "high": effect + t * err * sd,
                        "slope": slope, "std_error": err, "n": n}, index=pd.Index(cols, name="parameter"))
    return out.reindex(out["effect"].abs().sort_values(ascending=False).index)


def success_rate(table: pd.DataFrame, *, confidence: float = 0.95) -> tuple[float, float, float]:
    """(rate, low, high): fraction of ``completed`` cases and its Wilson score interval.

    >>> success_rate(pd.DataFrame({"status": ["completed"] * 9 + ["envelope"]}))
    (0.9, 0.59..., 0.98...)
    """
    k = int((table["status"] == "completed").sum())
    n = len(table)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return k / n, float(ci.low), float(ci.high)
