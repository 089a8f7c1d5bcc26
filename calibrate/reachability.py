"""Can the targets be reached?  Said from the fitted surrogate before any verification run.

For every target response the surrogate's prediction is minimised in ``|y - t|`` over the
search box (a scrambled Sobol sample of the box, the best points refined by L-BFGS-B): the
target is *reachable* when that distance is within its tolerance.  All targets together are
reachable when one point of the box meets each of them within its own tolerance, i.e. when
``max_i |y_i - t_i| / tol_i <= 1`` somewhere (the same search on that quantity).

What limits an unreachable target is said in words, from the best point of its search and
from the runs of the design:

- the best point sits on a bound of the box (the target lies beyond it, in that direction);
- each target is reachable alone but not together: at the best joint point the named
  response cannot follow the other (where one is met, the other misses by so much);
- the range the design's runs produced, beside the target.

The tolerance of a target is the study's lab sd of that response, a value the user gives, or
1 % of the target (:func:`default_tolerance`).  Nothing here knows of DEM: any fitted model
with ``predict(X)`` of actual-unit factors to the responses will do.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

DEFAULT_REL_TOLERANCE = 0.01   # 1 % of the target when neither the lab sd nor a value is given
_N_SOBOL = 2048                # points of the box sampled before the local refinement
_N_REFINE = 8                  # best sample points refined by L-BFGS-B


def default_tolerance(target: float, lab_sd: float | None = None) -> float:
    """The lab sd when it is known and positive, else 1 % of |target|."""
    if lab_sd is not None and math.isfinite(lab_sd) and lab_sd > 0:
        return float(lab_sd)
    return DEFAULT_REL_TOLERANCE * abs(float(target))


@dataclass
class TargetReach:
    """One target: the best the surrogate can do inside the box."""

    response: str
    target: float
    tolerance: float
    reachable: bool
    best_distance: float                     # min |y - t| in the box, response units
    best_point: dict[str, float]             # where that minimum is, actual units
    best_prediction: float
    predicted_range: tuple[float, float]     # min and max of the prediction over the sample
    design_range: tuple[float, float] | None  # min and max of the runs, when given
    on_bounds: list[str] = field(default_factory=list)  # "X7 = 0.3 (upper bound)"

    def to_json(self) -> dict:
        return {"target": self.target, "tolerance": self.tolerance,
                "reachable": self.reachable, "best_distance": self.best_distance,
                "best_point": dict(self.best_point), "best_prediction": self.best_prediction,
                "predicted_range": list(self.predicted_range),
                "design_range": None if self.design_range is None else list(self.design_range),
                "on_bounds": list(self.on_bounds)}


@dataclass
class Reachability:
    """Per target and all together, with the warnings that say why not."""

    targets: dict[str, TargetReach]
    all: bool
    joint_point: dict[str, float]            # the point best for all targets at once
    joint_prediction: dict[str, float]
    joint_score: float                       # max_i |y_i - t_i| / tol_i at that point
    bounds: dict[str, tuple[float, float]]
    warnings: list[str] = field(default_factory=list)

    @property
    def flags(self) -> dict:
        """``{"<response>": bool, ..., "all": bool}``: the JSON field ``reachable``."""
        out = {r: t.reachable for r, t in self.targets.items()}
        out["all"] = self.all
        return out

    def to_json(self) -> dict:
        return {"reachable": self.flags,
                "targets": {r: t.to_json() for r, t in self.targets.items()},
                "joint": {"point": dict(self.joint_point), "prediction": dict(self.joint_prediction),
                          "score": self.joint_score},
                "bounds": {f: list(b) for f, b in self.bounds.items()},
                "warnings": list(self.warnings)}

    def table(self) -> pd.DataFrame:
        """One row per target, for reports."""
        rows = []
        for r, t in self.targets.items():
            rows.append({"response": r, "target": t.target, "tolerance": t.tolerance,
                         "design min": np.nan if t.design_range is None else t.design_range[0],
                         "design max": np.nan if t.design_range is None else t.design_range[1],
                         "surrogate min": t.predicted_range[0],
                         "surrogate max": t.predicted_range[1],
                         "closest prediction": t.best_prediction,
                         "reachable": "yes" if t.reachable else "NO"})
        return pd.DataFrame(rows)

    def summary(self) -> str:
        """One sentence: reachable or not, and where it was searched."""
        box = ", ".join(f"{f} {lo:g}..{hi:g}" for f, (lo, hi) in self.bounds.items())
        if self.all:
            return (f"every target is reachable at one point of the box ({box}) within its "
                    f"tolerance, by the surrogate")
        missing = [r for r, t in self.targets.items() if not t.reachable]
        if missing:
            return (f"not reachable in the box ({box}): {', '.join(missing)} "
                    f"(see the warnings)")
        return (f"each target is reachable alone in the box ({box}), but not all at one "
                f"point (see the warnings)")


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _bound_hits(point: dict, bounds: dict, rel: float = 1e-3) -> list[str]:
    hits = []
    for f, (lo, hi) in bounds.items():
        x = point[f]
        span = hi - lo
        if x <= lo + rel * span:
            hits.append(f"{f} = {_fmt(lo)} (lower bound)")
        elif x >= hi - rel * span:
            hits.append(f"{f} = {_fmt(hi)} (upper bound)")
    return hits


def _minimise(fun, lo: np.ndarray, hi: np.ndarray, seed: int, U0: np.ndarray):
    """Global-then-local minimum of ``fun`` (vectorised over rows of actual-unit points) in
    the box: the sample ``U0`` (unit cube), then L-BFGS-B from its best points."""
    from scipy.optimize import minimize

    span = hi - lo
    X0 = lo + U0 * span
    v0 = fun(X0)
    order = np.argsort(v0)[:_N_REFINE]
    best_x, best_v = X0[order[0]].copy(), float(v0[order[0]])
    for i in order:
        res = minimize(lambda u: float(fun((lo + u * span)[None, :])[0]), U0[i],
                       method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(lo),
                       options={"maxiter": 200})
        if res.fun < best_v:
            best_v, best_x = float(res.fun), lo + np.clip(res.x, 0, 1) * span
    return best_x, best_v


def assess(predict, factors: list[str], bounds: dict[str, tuple[float, float]],
           targets: dict[str, float], tolerances: dict[str, float], *,
           fixed: dict[str, float] | None = None, responses: list[str] | None = None,
           data: pd.DataFrame | None = None, seed: int = 0) -> Reachability:
    """Whether each target (and all together) is reached by ``predict`` inside ``bounds``.

    predict : ``predict(X)`` with ``X`` (n, len(factors)) in actual units -> (n, len(responses)).
    factors : the model's factor names in column order; every one is in ``bounds`` or ``fixed``.
    targets, tolerances : response -> target value and tolerance (response units, > 0).
    responses : the model's outputs in order (default: the targets' order).
    data : the design's runs (columns named after the responses) for the ranges they produced.
    """
    from scipy.stats import qmc

    fixed = {k: float(v) for k, v in dict(fixed or {}).items()}
    responses = list(responses or targets)
    free = [f for f in factors if f not in fixed]
    lo = np.array([float(bounds[f][0]) for f in free])
    hi = np.array([float(bounds[f][1]) for f in free])
    base = np.array([fixed.get(f, np.nan) for f in factors])
    idx = [factors.index(f) for f in free]

    def full(Xf):
        X = np.tile(base, (len(Xf), 1))
        X[:, idx] = Xf
        return X

    def pred(Xf):
        Y = np.asarray(predict(full(Xf)), dtype=float)
        return Y.reshape(len(Xf), -1)

    m = int(2 ** math.ceil(math.log2(_N_SOBOL)))
    U0 = qmc.Sobol(d=len(free), scramble=True, seed=seed).random(m)
    Y0 = pred(lo + U0 * (hi - lo))
    out: dict[str, TargetReach] = {}
    warnings: list[str] = []
    cols = {r: responses.index(r) for r in targets}
    for r, t in targets.items():
        j, tol = cols[r], float(tolerances[r])
        x, d = _minimise(lambda Xf, j=j, t=t: np.abs(pred(Xf)[:, j] - t), lo, hi, seed, U0)
        point = dict(zip(free, map(float, x)))
        y_best = float(pred(x[None, :])[0, j])
        drange = None
        if data is not None and r in data.columns:
            col = data[r].to_numpy(dtype=float)
            col = col[np.isfinite(col)]
            if col.size:
                drange = (float(col.min()), float(col.max()))
        tr = TargetReach(response=r, target=float(t), tolerance=tol, reachable=bool(d <= tol),
                         best_distance=float(d), best_point=point, best_prediction=y_best,
                         predicted_range=(float(Y0[:, j].min()), float(Y0[:, j].max())),
                         design_range=drange,
                         on_bounds=_bound_hits(point, dict(zip(free, zip(lo, hi)))))
        out[r] = tr
        if not tr.reachable:
            side = "above" if t > y_best else "below"
            msg = (f"{r}: target {_fmt(t)} (tolerance {_fmt(tol)}) is not reachable in the box: "
                   f"the surrogate's closest prediction is {_fmt(y_best)}, {_fmt(d)} away")
            if drange is not None:
                msg += f"; the design's runs gave {_fmt(drange[0])} to {_fmt(drange[1])}"
            msg += f"; the target lies {side} what the box gives"
            if tr.on_bounds:
                msg += (f"; the closest point sits on {', '.join(tr.on_bounds)}: the target "
                        f"lies beyond that bound, or beyond what these parameters can move")
            else:
                msg += ("; the closest point is inside the box: these parameters cannot move "
                        f"{r} that far")
            warnings.append(msg)

    tol_vec = np.array([float(tolerances[r]) for r in targets])
    t_vec = np.array([float(targets[r]) for r in targets])
    jj = [cols[r] for r in targets]

    def score(Xf):
        return np.max(np.abs(pred(Xf)[:, jj] - t_vec) / tol_vec, axis=1)

    xj, sj = _minimise(score, lo, hi, seed, U0)
    yj = pred(xj[None, :])[0]
    joint_point = dict(zip(free, map(float, xj)))
    joint_pred = {r: float(yj[cols[r]]) for r in targets}
    all_ok = bool(sj <= 1.0)
    if not all_ok and len(targets) > 1 and all(t.reachable for t in out.values()):
        # each alone, not together: which one cannot follow which
        for r, tr in out.items():
            others = [o for o in targets if o != r]
            y_at = pred(np.array([[tr.best_point[f] for f in free]]))[0]
            miss = [f"{o} {_fmt(y_at[cols[o]])} against {_fmt(targets[o])} "
                    f"(tolerance {_fmt(tolerances[o])})" for o in others
                    if abs(y_at[cols[o]] - targets[o]) > tolerances[o]]
            if miss:
                warnings.append(
                    f"{r} and {', '.join(others)} are each reachable alone but not together: "
                    f"where {r} meets {_fmt(tr.target)} ({', '.join(f'{f} = {_fmt(v)}' for f, v in tr.best_point.items())}) "
                    f"the surrogate gives {'; '.join(miss)}")
        worst = max(targets, key=lambda r: abs(joint_pred[r] - targets[r]) / tolerances[r])
        warnings.append(
            f"the best point for all targets at once ({', '.join(f'{f} = {_fmt(v)}' for f, v in joint_point.items())}) "
            f"still misses {worst} by {_fmt(abs(joint_pred[worst] - targets[worst]))} "
            f"({_fmt(sj)} times its tolerance): {worst} cannot follow the other target(s) in this box")
    return Reachability(targets=out, all=all_ok, joint_point=joint_point,
                        joint_prediction=joint_pred, joint_score=float(sj),
                        bounds={f: (float(a), float(b)) for f, a, b in zip(free, lo, hi)},
                        warnings=warnings)
