"""Analysis of variance of a least-squares model, as DOE software prints it.

Partial (type III) sums of squares: the increase of the residual sum of squares when one
term is dropped from the full model, every other term kept.  For a model fitted in coded
units on an orthogonal or near-orthogonal design this is what the commercial packages call
"sum of squares" for a term.  The residual is split into lack of fit and pure error when
some design points are replicated.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

COLUMNS = ["sum_sq", "df", "mean_sq", "F", "p"]


@dataclass
class AnovaResult:
    """ANOVA table and fit statistics of one response (units: the response's, squared for SS)."""

    table: pd.DataFrame
    r2: float
    r2_adj: float
    r2_pred: float
    adeq_precision: float
    cv_pct: float
    std_dev: float
    mean: float
    press: float
    notes: list[str] = field(default_factory=list)


def _sse(m: np.ndarray, y: np.ndarray) -> tuple[float, int, np.ndarray]:
    beta, *_ = np.linalg.lstsq(m, y, rcond=None)
    resid = y - m @ beta
    return float(resid @ resid), int(np.linalg.matrix_rank(m)), beta


def _row(ss: float, df: int, ms_error: float, df_error: int) -> dict:
    ms = ss / df if df > 0 else np.nan
    if df > 0 and df_error > 0 and ms_error > 0:
        f = ms / ms_error
        p = float(stats.f.sf(f, df, df_error))
    elif df > 0 and df_error > 0:  # exact fit: error mean square is zero
        f, p = np.inf, 0.0
    else:
        f = p = np.nan
    return {"sum_sq": ss, "df": df, "mean_sq": ms, "F": f, "p": p}


def replicate_groups(x: np.ndarray, decimals: int = 9) -> np.ndarray:
    """Integer label per run; runs at the same factor settings share a label."""
    rounded = np.round(np.asarray(x, dtype=float), decimals) + 0.0  # +0.0 folds -0 into 0
    _, labels = np.unique(rounded, axis=0, return_inverse=True)
    return labels.ravel()


def anova(m: np.ndarray, y: np.ndarray, term_names: list[str],
          groups: np.ndarray | None = None) -> AnovaResult:
    """ANOVA of ``y`` on model matrix ``m`` (first column the intercept, then one per term).

    ``groups`` labels replicated design points (see :func:`replicate_groups`); with at
    least one replicate the residual is split into "Lack of Fit" and "Pure Error".
    The model matrix must have full column rank (the caller checks and names aliased terms).
    """
    m = np.asarray(m, dtype=float)
    y = np.asarray(y, dtype=float)
    n, p = m.shape
    # unit-norm columns: sums of squares are unchanged by column scaling, and an uncentred
    # actual-unit model (F ~ 5e6 Pa, F^2 ~ 2.5e13) stays well conditioned
    norms = np.linalg.norm(m, axis=0)
    m = m / np.where(norms > 0, norms, 1.0)
    sse, rank, beta = _sse(m, y)
    if rank < p:
        raise ValueError("model matrix is rank deficient: some terms are aliased")
    df_e = n - p
    ms_e = sse / df_e if df_e > 0 else np.nan
    mean = float(y.mean())
    sst = float(((y - mean) ** 2).sum())
    rows: dict[str, dict] = {}
    rows["Model"] = _row(sst - sse, p - 1, ms_e, df_e)
    for j, name in enumerate(term_names, start=1):
        sse_j, _, _ = _sse(np.delete(m, j, axis=1), y)
        rows[name] = _row(max(sse_j - sse, 0.0), 1, ms_e, df_e)
    rows["Residual"] = {"sum_sq": sse, "df": df_e, "mean_sq": ms_e, "F": np.nan, "p": np.nan}
    notes = []
    if groups is not None:
        groups = np.asarray(groups)
        labels, inverse = np.unique(groups, return_inverse=True)
        group_means = np.bincount(inverse, weights=y) / np.bincount(inverse)
        ss_pe = float(((y - group_means[inverse]) ** 2).sum())
        df_pe = n - len(labels)
        df_lof = df_e - df_pe
        if df_pe > 0 and df_lof > 0 and ss_pe <= 1e-12 * sst:
            # replicates that agree to rounding (a deterministic simulator): the lack-of-fit
            # F would divide by a pure error of zero, so any misfit would be "significant"
            notes.append("replicated design points are identical (a deterministic "
                         "simulator): no pure error, no lack-of-fit test")
        elif df_pe > 0 and df_lof > 0:
            ms_pe = ss_pe / df_pe
            rows["Lack of Fit"] = _row(max(sse - ss_pe, 0.0), df_lof, ms_pe, df_pe)
            rows["Pure Error"] = {"sum_sq": ss_pe, "df": df_pe, "mean_sq": ms_pe,
                                  "F": np.nan, "p": np.nan}
        elif df_pe == 0:
            notes.append("no replicated design points: no pure error, no lack-of-fit test")
        else:
            notes.append("as many distinct points as model terms: no lack-of-fit test")
    rows["Cor Total"] = {"sum_sq": sst, "df": n - 1, "mean_sq": np.nan, "F": np.nan, "p": np.nan}
    table = pd.DataFrame.from_dict(rows, orient="index")[COLUMNS]

    fitted = m @ beta
    r2 = 1.0 - sse / sst if sst > 0 else np.nan
    r2_adj = 1.0 - ms_e / (sst / (n - 1)) if (sst > 0 and df_e > 0) else np.nan
    # PRESS from the hat matrix diagonal: leave-one-out residual e_i / (1 - h_ii)
    q, _ = np.linalg.qr(m)
    h = (q ** 2).sum(axis=1)
    resid = y - fitted
    if np.all(h < 1.0 - 1e-10):
        press = float(((resid / (1.0 - h)) ** 2).sum())
        r2_pred = 1.0 - press / sst if sst > 0 else np.nan
    else:
        press = r2_pred = np.nan
        notes.append("a run has leverage 1: predicted R^2 (PRESS) undefined")
    std_dev = float(np.sqrt(ms_e)) if df_e > 0 else np.nan
    # Adequate precision: range of predictions over the average standard error of a
    # prediction at the design points, sqrt(p * MSE / n), as DOE software defines it.
    adeq = (float(fitted.max() - fitted.min()) / np.sqrt(p * ms_e / n)
            if df_e > 0 and ms_e > 0 else np.nan)
    cv = 100.0 * std_dev / abs(mean) if mean != 0 and df_e > 0 else np.nan
    return AnovaResult(table=table, r2=r2, r2_adj=r2_adj, r2_pred=r2_pred,
                       adeq_precision=adeq, cv_pct=cv, std_dev=std_dev, mean=mean,
                       press=press, notes=notes)
