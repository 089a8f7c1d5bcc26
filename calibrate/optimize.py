"""NSGA-II on fitted surrogates: the Pareto set of DEM parameters, a compromise, plots.

:func:`optimize` runs pymoo's NSGA-II on a vectorised pymoo ``Problem`` (the whole
population is predicted in one call of the surrogate) over the bounds of the free factors,
with fixed factors and optional constraints on predicted responses.

- Two or more objectives: the Pareto set (factors) and front (objectives) of the final
  population, and one compromise chosen by a named rule (:func:`choose_compromise`).
- One objective, e.g. matching Study A's stacking angle of 24.92 deg with two free
  factors: the optimum is not one point but every combination that meets the target (SPEC:
  "the target 24.92 deg is met along a whole curve").  The same NSGA-II then returns that
  whole set.  The tolerance becomes a constraint, ``distance <= best + tolerance``
  (response units), and the objectives become the position in the unit cube of the free
  factors, ``u_1 .. u_k`` and ``-sum(u)``, each plus the scaled excess distance: distinct
  points that meet the target equally well never dominate each other under these, so the set
  is one Pareto front that NSGA-II's crowding distance spreads evenly (along the curve)
  instead of letting the population collapse on one point; see :func:`_tolerance_set`.
  For a target the best distance is 0 (a second pass is made at the nearest distance found
  when the target cannot be met in the bounds); for minimize/maximize a first NSGA-II pass
  finds the optimum.

Results are tables (:class:`OptimizationResult`): factors (actual units, fixed ones
included), predicted responses (response units), ``sd:<response>`` (Gaussian process only:
predictive standard deviation, response units) and ``objective:<response>`` (relative
error % for a target, the response itself for minimize/maximize).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from calibrate.errors import UserError
from calibrate.objectives import Constraint, Objective, SurrogateObjectives

RULES = ("minimax", "utopia", "knee", "weights")
DEFAULT_POP = 200  # SPEC Study B: population 200, 600 generations
DEFAULT_GEN = 600
DEFAULT_REL_TOL = 1e-4  # default tolerance of a one-objective set: 0.01 % of |target| or |y*|


# --------------------------------------------------------------------------------------
# the pymoo problem

LAMBDA = 10.0  # weight of the unit-cube coordinates in the tolerance-set objectives


def _problem_class():
    # pymoo imported lazily: ``calibrate --help`` should not pay for it
    from pymoo.core.problem import Problem

    class SurrogateProblem(Problem):
        """Free factors scaled to the unit cube [0, 1]^k (SBX and polynomial mutation then
        act alike on factors of any unit: 0.2 friction or 5e6 Pa); the whole population is
        evaluated by one call of the surrogate.

        ``threshold`` None: the objectives are those of ``so`` (minimised form).  Else the
        tolerance-set problem (one objective, distance ``d`` in response units, see
        :func:`_tolerance_set`): with the excess ``e = (d - best) / threshold``, objectives
        ``e + LAMBDA * u_j`` (j = 1..k) and ``e - LAMBDA * sum(u)``, and the extra
        constraint ``d - best - threshold <= 0``.
        """

        def __init__(self, so: SurrogateObjectives, free_idx, base, lo, hi, threshold=None,
                     best=0.0):
            self.so, self.free_idx, self.base = so, np.asarray(free_idx), np.asarray(base, float)
            self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
            self.threshold, self.best = threshold, best
            k = len(free_idx)
            n_obj = len(so.objectives) if threshold is None else k + 1
            n_con = len(so.constraints) + (threshold is not None)
            super().__init__(n_var=k, n_obj=n_obj, n_ieq_constr=n_con, xl=0.0, xu=1.0)

        def actual(self, u):
            """Actual-unit points (n, n_factors) of unit-cube points ``u`` (n, k)."""
            u = np.atleast_2d(u)
            x = np.tile(self.base, (len(u), 1))
            x[:, self.free_idx] = self.lo + u * (self.hi - self.lo)
            return x

        def _evaluate(self, u, out, *args, **kwargs):
            Y = self.so.predict(self.actual(u))
            G = self.so.violations(Y)
            if self.threshold is None:
                out["F"] = self.so.minimised(Y)
            else:
                excess = self.so.distances(Y)[:, 0] - self.best
                e = excess / self.threshold
                out["F"] = np.column_stack([e[:, None] + LAMBDA * u,
                                            e - LAMBDA * u.sum(axis=1)])
                G = np.column_stack([G, excess - self.threshold])
            if G.shape[1]:
                out["G"] = G

    return SurrogateProblem


def _nsga2(problem, pop: int, gen: int, seed: int, sampling=None):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.operators.sampling.rnd import FloatRandomSampling
    from pymoo.optimize import minimize as pymoo_minimize
    from threadpoolctl import threadpool_limits  # a scikit-learn dependency

    algorithm = NSGA2(pop_size=pop,
                      sampling=FloatRandomSampling() if sampling is None else sampling)
    # one BLAS thread: the surrogate's matrices are small (population x training runs), and
    # waking a second BLAS thread for each costs more than it gains
    with threadpool_limits(limits=1, user_api="blas"):
        return pymoo_minimize(problem, algorithm, ("n_gen", gen), seed=int(seed),
                              verbose=False)


def _tolerance_set(make_problem, k: int, best: float, tolerance: float, pop: int, gen: int,
                   seed: int):
    """NSGA-II for the set of points whose distance is within ``tolerance`` of ``best``.

    Why this formulation (module doc): with ``e`` the excess distance scaled by the band
    ``threshold``, a point P is dominated by Q only if ``e_P - e_Q`` exceeds ``LAMBDA``
    times how far P lies beyond Q along the coordinates.  Points off the centre of the band
    are thus dominated by centred neighbours (pressure towards ``d = best``), centred points
    never dominate each other (the whole set is one front, spread by crowding distance), and
    a point beyond the ends of the set survives unless it is much worse (the set grows to
    its ends).  The band is shrunk in stages, from 5 % of the spread of the distance over
    the first random population down to ``tolerance`` (at most a factor 10 per stage, the
    generations shared between stages, each stage starting from the last population): a
    band of 1e-3 deg is too thin for crossover children to land in it often, a wide one
    gathers the population along the set first.

    Returns (last problem, last population in the unit cube, number of evaluations).
    """
    rng = np.random.default_rng(seed)
    # the first population drawn here (uniform, as pymoo's FloatRandomSampling) so that the
    # first band can be sized from its distances
    U = rng.random((pop, k))
    plain = make_problem(None)
    d = plain.so.distances(plain.so.predict(plain.actual(U)))[:, 0] - best
    th0 = max(tolerance, 0.05 * float(np.ptp(d)))
    n_stage = 1 + int(math.ceil(math.log10(th0 / tolerance))) if th0 > tolerance else 1
    n_stage = max(1, min(n_stage, gen))
    thresholds = th0 * (tolerance / th0) ** (np.arange(n_stage) / max(n_stage - 1, 1))
    thresholds[-1] = tolerance
    gens = [gen // n_stage] * n_stage
    gens[-1] += gen - sum(gens)
    seeds = np.random.SeedSequence(seed).generate_state(n_stage)
    n_eval = 0
    for th, g, s in zip(thresholds, gens, seeds):
        problem = make_problem(float(th))
        res = _nsga2(problem, pop, g, int(s), sampling=U)
        n_eval += res.algorithm.evaluator.n_eval
        U = res.pop.get("X")
    return problem, U, n_eval


# --------------------------------------------------------------------------------------
# choosing a compromise

def _normalise(F: np.ndarray) -> np.ndarray:
    """Objectives scaled to [0, 1] over the front: ideal 0, nadir 1 (a flat column is 0)."""
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    span = np.where(nadir > ideal, nadir - ideal, 1.0)
    return (F - ideal) / span


def shared_unit(objectives, units: dict[str, str] | None = None) -> str | None:
    """The unit every objective is stated in, or None when they differ or one is unknown.

    A target's objective is its relative error (%); a minimised or maximised response is in
    its own unit, ``units[response]`` (unknown when not given).  Maximised and minimised
    objectives together share none: the worst of ``y`` and ``-y`` compares nothing.
    """
    units = dict(units or {})
    senses = {o.sense for o in objectives}
    if "maximize" in senses and len(senses) > 1:
        return None
    found = {"%" if o.sense == "target" else units.get(o.response) for o in objectives}
    if len(found) != 1 or None in found:
        return None
    return found.pop()


def choose_compromise(F, rule: str = "minimax", weights=None, raw_minimax: bool = False) -> int:
    """Index of the compromise point of a front ``F`` (n, m) of minimised objectives.

    rule
        ``minimax``: smallest worst objective.  With ``raw_minimax`` (the objectives share a
        unit: relative errors in %, or responses minimised in one unit; :func:`shared_unit`)
        on the values themselves: no response misses its target by more than the result;
        otherwise after normalising each objective to [0, 1] over the front (ideal 0,
        nadir 1), as values in different units cannot be compared.
        ``utopia``: closest (Euclidean) to the utopia point after that normalisation.
        ``knee``: farthest from the hyperplane through the extreme points of the normalised
        front, on the side of the ideal (the knee of Das, 1999); two or more objectives.
        ``weights``: pymoo's pseudo-weights (Deb): the point whose pseudo-weight vector is
        closest to ``weights`` (one number >= 0 per objective; normalised to sum 1).
    A single objective: every rule but ``knee`` returns its best point.
    """
    F = np.atleast_2d(np.asarray(F, dtype=float))
    n, m = F.shape
    if rule not in RULES:
        raise UserError(f"compromise rule {rule!r}: choose {', '.join(RULES)}")
    if rule == "weights":
        w = np.asarray(weights if weights is not None else [], dtype=float).ravel()
        if w.shape != (m,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
            raise UserError(f"weights: give {m} numbers >= 0 (one per objective), not all 0; "
                            f"got {list(np.atleast_1d(weights)) if weights is not None else None}")
    elif weights is not None:
        raise UserError(f"weights go with the rule 'weights', not {rule!r}")
    if m == 1:
        if rule == "knee":
            raise UserError("the knee rule needs two or more objectives; with one, the "
                            "rules minimax, utopia and weights pick its best point")
        return int(np.argmin(F[:, 0]))
    if n == 1:
        return 0
    Fn = _normalise(F)
    if rule == "minimax":
        return int(np.argmin((F if raw_minimax else Fn).max(axis=1)))
    if rule == "utopia":
        return int(np.argmin(np.linalg.norm(Fn, axis=1)))
    if rule == "knee":
        # written here: pymoo's HighTradeoffPoints returns a set of outliers (possibly empty),
        # not one point.  Hyperplane n . f = 1 through the m extreme points (each objective's
        # best); the knee bulges farthest from it towards the ideal.
        E = Fn[np.argmin(Fn, axis=0)]
        try:
            normal = np.linalg.solve(E, np.ones(m))
        except np.linalg.LinAlgError:
            normal = np.ones(m)
        if not np.all(np.isfinite(normal)):
            normal = np.ones(m)
        dist = (1.0 - Fn @ normal) / np.linalg.norm(normal)
        return int(np.argmax(dist))
    from pymoo.mcdm.pseudo_weights import PseudoWeights

    w = np.asarray(weights, dtype=float)
    keep = np.ptp(F, axis=0) > 0  # a flat objective has no pseudo-weight (0 / 0)
    if not keep.any():
        return 0
    wk = w[keep] / w[keep].sum() if w[keep].sum() > 0 else np.full(keep.sum(), 1 / keep.sum())
    return int(PseudoWeights(wk).do(F[:, keep]))


# --------------------------------------------------------------------------------------
# the result

@dataclass
class OptimizationResult:
    """What :func:`optimize` found.

    pareto : DataFrame, one row per point of the Pareto set (one objective: of the set that
        meets the optimum within ``tolerance``): factors (actual units, fixed ones too),
        predicted responses, ``sd:<response>`` (GP), ``objective:<response>``.
    chosen : the compromise row (a Series); ``chosen_index`` its row in ``pareto``.
    minima : response -> the row of ``pareto`` best in that response's objective alone.
    mode : "pareto" (2+ objectives) or "set" (one objective).
    tolerance : the set's tolerance, response units (one objective), else None.
    best : the best distance found (response units: |y - t| for a target), one objective.
    """

    factors: list[str]
    free: list[str]
    fixed: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    responses: list[str]
    objectives: list[Objective]
    constraints: list[Constraint]
    pareto: pd.DataFrame
    rule: str
    chosen_index: int
    mode: str
    tolerance: float | None
    best: float | None
    pop: int
    gen: int
    seed: int
    n_eval: int
    seconds: float
    surrogate: SurrogateObjectives = field(repr=False)
    warnings: list[str] = field(default_factory=list)
    compromise_unit: str | None = None

    @property
    def compromise_scale(self) -> str:
        """What the minimax compromise compared: "values" (the objectives share
        :attr:`compromise_unit`) or "normalised" (each scaled to [0, 1] over the front).
        The other rules always compare normalised objectives."""
        if self.rule == "minimax" and (self.compromise_unit is not None or
                                       len(self.objectives) == 1):
            return "values"
        return "normalised"

    def compromise_text(self) -> str:
        """The rule and what it compared, for tables and reports."""
        if len(self.objectives) == 1:
            return self.rule
        if self.compromise_scale == "values":
            return f"{self.rule} of the objectives' values ({self.compromise_unit})"
        return f"{self.rule} of the normalised objectives"

    @property
    def objective_columns(self) -> list[str]:
        return [o.column for o in self.objectives]

    @property
    def chosen(self) -> pd.Series:
        return self.pareto.iloc[self.chosen_index]

    @property
    def minima(self) -> dict[str, pd.Series]:
        out = {}
        for o in self.objectives:
            best = self.pareto[o.column]
            i = best.idxmax() if o.sense == "maximize" else best.idxmin()
            out[o.response] = self.pareto.loc[i]
        return out

    @property
    def has_std(self) -> bool:
        return any(c.startswith("sd:") for c in self.pareto.columns)

    def to_json(self) -> dict:
        """The JSON layout of ``calibrate optimize --json`` (NaN becomes null)."""
        def row(r, cols):
            return {c: _clean(r[c]) for c in cols}

        cols = list(self.pareto.columns)
        minima = {resp: row(r, self.factors + [f"objective:{resp}"])
                  for resp, r in self.minima.items()}
        return {"objectives": [o.name for o in self.objectives],
                "pareto": [row(r, cols) for _, r in self.pareto.iterrows()],
                "chosen": {"rule": self.rule, "compared": self.compromise_scale,
                           "unit": self.compromise_unit, **row(self.chosen, cols)},
                "minima": minima}


def _clean(v):
    v = float(v)
    return v if math.isfinite(v) else None


# --------------------------------------------------------------------------------------
# the optimizer

def _check_inputs(so, bounds, fixed, pop, gen):
    factors = so.factors
    for name in list(bounds) + list(fixed):
        if name not in factors:
            raise UserError(f"factor '{name}' is not a factor of the model "
                            f"({', '.join(factors)})")
    both = sorted(set(bounds) & set(fixed))
    if both:
        raise UserError(f"factor '{both[0]}' is named twice: it has bounds and is fixed")
    free = [f for f in factors if f not in fixed]
    if not free:
        raise UserError("every factor is fixed: nothing to optimize")
    for f in free:
        if f not in bounds:
            raise UserError(f"factor '{f}' has neither bounds nor a fixed value")
        lo, hi = (float(v) for v in bounds[f])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise UserError(f"bounds of '{f}': {lo:g}:{hi:g} must be finite")
        if not lo < hi:
            raise UserError(f"bounds of '{f}': LOW {lo:g} must be below HIGH {hi:g}")
    for f, v in fixed.items():
        if not math.isfinite(float(v)):
            raise UserError(f"fixed value of '{f}': {v!r} must be finite")
    if not (isinstance(pop, (int, np.integer)) and pop >= 4):
        raise UserError(f"population {pop!r}: give an integer >= 4")
    if not (isinstance(gen, (int, np.integer)) and gen >= 1):
        raise UserError(f"generations {gen!r}: give an integer >= 1")
    return free


def _table(so: SurrogateObjectives, X: np.ndarray) -> pd.DataFrame:
    Y = so.predict(X)
    df = pd.DataFrame(X, columns=so.factors)
    for j, r in enumerate(so.responses):
        df[r] = Y[:, j]
    sd = so.predict_std(X)
    if sd is not None:
        for j, r in enumerate(so.responses):
            df[f"sd:{r}"] = sd[:, j]
    V = so.values(Y)
    for j, o in enumerate(so.objectives):
        df[o.column] = V[:, j]
    return df


def optimize(model, factors: list[str], responses: list[str], objectives: list[Objective],
             bounds: dict[str, tuple[float, float]], fixed: dict[str, float] | None = None,
             constraints: list[Constraint] = (), population: int = DEFAULT_POP,
             generations: int = DEFAULT_GEN, seed: int = 0, compromise: str = "minimax",
             weights: dict[str, float] | None = None,
             tolerance: float | None = None,
             units: dict[str, str] | None = None) -> OptimizationResult:
    """NSGA-II on a fitted surrogate; see the module doc.

    model : fitted estimator, ``predict(X)`` (n, len(factors)) -> (n, len(responses)).
    factors, responses : the model's input and output names, in order.
    objectives : :class:`Objective` list (:func:`calibrate.objectives.target`, ...).
    bounds : free factor -> (low, high), actual units; every factor not in ``fixed``.
    fixed : factor -> value, actual units.
    constraints : :class:`Constraint` list on predicted responses.
    population, generations, seed : NSGA-II population size, generations and seed (the
        study file's keys; repeatable).
    compromise, weights : compromise rule (:data:`RULES`); ``weights`` response -> weight for
        the rule ``weights`` (omitted objectives weigh 0).
    tolerance : one objective only: the set holds every point whose distance (|y - t| for a
        target, y - y* or y* - y for minimize/maximize; response units) is within
        ``tolerance`` of the best; default 0.01 % of |target| (or of |y*|).
    units : response -> unit, for minimised or maximised responses: the minimax compromise
        compares the objectives' own values when they share a unit (:func:`shared_unit`).
    """
    fixed = {k: float(v) for k, v in dict(fixed or {}).items()}
    so = SurrogateObjectives(model, factors, responses, objectives, constraints)
    pop, gen, choose = population, generations, compromise
    free = _check_inputs(so, dict(bounds), fixed, pop, gen)
    bounds = {f: (float(bounds[f][0]), float(bounds[f][1])) for f in free}
    w = None
    if weights is not None:
        unknown = [k for k in weights if k not in [o.name for o in so.objectives]]
        if unknown:
            raise UserError(f"weight of '{unknown[0]}': not an objective "
                            f"({', '.join(o.name for o in so.objectives)})")
        w = [float(weights.get(o.name, 0.0)) for o in so.objectives]
        if choose == "minimax":
            choose = "weights"
    if choose == "weights" and w is None:
        raise UserError("the rule 'weights' needs a weight per objective")
    if choose not in RULES:
        raise UserError(f"compromise rule {choose!r}: choose {', '.join(RULES)}")
    if choose == "knee" and len(so.objectives) == 1:
        raise UserError("the knee rule needs two or more objectives; with one, the rules "
                        "minimax, utopia and weights pick its best point")
    if tolerance is not None and len(so.objectives) > 1:
        raise UserError("a tolerance goes with one objective (the set meeting it); with "
                        "several, the result is the Pareto set")
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise UserError(f"tolerance {tolerance!r}: give a number > 0 (response units)")

    free_idx = [so.factors.index(f) for f in free]
    base = np.array([fixed.get(f, np.nan) for f in so.factors])
    lo = np.array([bounds[f][0] for f in free])
    hi = np.array([bounds[f][1] for f in free])
    Problem = _problem_class()
    t0 = time.perf_counter()
    warnings: list[str] = []
    n_eval = 0
    best = None
    if len(so.objectives) > 1:
        mode = "pareto"
        problem = Problem(so, free_idx, base, lo, hi)
        res = _nsga2(problem, pop, gen, seed)
        n_eval += res.algorithm.evaluator.n_eval
        if res.X is None:
            raise UserError("no point in the bounds meets the constraints "
                            f"({'; '.join(str(c) for c in so.constraints)})")
        X = problem.actual(np.atleast_2d(res.X))
        order_by = None
    else:
        mode = "set"
        obj = so.objectives[0]
        k = len(free)
        gen_set = gen
        if obj.sense == "target":
            best = 0.0  # a target is met exactly somewhere, or the pass below says not
        else:
            # first pass: the optimum itself (one-objective NSGA-II), a quarter of the budget
            gen_opt = max(1, gen // 4)
            gen_set = max(1, gen - gen_opt)
            problem = Problem(so, free_idx, base, lo, hi)
            res = _nsga2(problem, pop, gen_opt, seed)
            n_eval += res.algorithm.evaluator.n_eval
            if res.X is None:
                raise UserError("no point in the bounds meets the constraints "
                                f"({'; '.join(str(c) for c in so.constraints)})")
            Y = so.predict(problem.actual(np.atleast_2d(res.X)))
            best = float(so.distances(Y)[:, 0].min())
        if tolerance is None:
            scale = abs(obj.target) if obj.sense == "target" else abs(best)
            tolerance = DEFAULT_REL_TOL * scale if scale > 0 else DEFAULT_REL_TOL

        def make(threshold):  # reads ``best`` when called: the second pass moves it
            return Problem(so, free_idx, base, lo, hi, threshold=threshold, best=best)

        problem, U, n = _tolerance_set(make, k, best, tolerance, pop, gen_set, seed)
        n_eval += n
        X, feas = _feasible(problem, U)
        if not feas.any():
            Y = so.predict(X)
            ok = np.all(so.violations(Y) <= 0, axis=1)
            if not ok.any():
                raise UserError("no point in the bounds meets the constraints "
                                f"({'; '.join(str(c) for c in so.constraints)})")
            nearest = float(so.distances(Y)[ok, 0].min())
            what = f"the target {obj.target:g}" if obj.sense == "target" else "the optimum"
            warnings.append(
                f"{obj.response}: {what} is not met within {tolerance:g} in the bounds; the "
                f"nearest prediction found is {nearest - best:g} away, and the set holds the "
                f"points within {tolerance:g} of that")
            best = nearest
            problem, U, n = _tolerance_set(make, k, best, tolerance, pop, gen_set, seed + 1)
            n_eval += n
            X, feas = _feasible(problem, U)
            if not feas.any():
                raise UserError(f"{obj.response}: no point found within {tolerance:g} of the "
                                f"best distance {best:g}; raise the tolerance or --gen")
        X = X[feas]
        best = float(so.distances(so.predict(X))[:, 0].min())
        order_by = free[0]
    X = np.unique(X, axis=0)
    pareto = _table(so, X)
    sort_col = order_by or so.objectives[0].column
    pareto = pareto.sort_values(sort_col, kind="stable").reset_index(drop=True)
    unit = shared_unit(so.objectives, units)
    Fmin = so.minimised(pareto[so.responses].to_numpy())
    idx = choose_compromise(Fmin, choose, w, raw_minimax=unit is not None)
    seconds = time.perf_counter() - t0
    for f in free:
        at = pareto[f].to_numpy()
        lo_f, hi_f = bounds[f]
        tol = 1e-6 * (hi_f - lo_f)
        if mode == "pareto" and (np.any(at <= lo_f + tol) or np.any(at >= hi_f - tol)):
            warnings.append(f"factor '{f}': Pareto points lie on its bound "
                            f"({lo_f:g}..{hi_f:g}); the optimum may lie beyond it")
    return OptimizationResult(
        factors=list(so.factors), free=free, fixed=fixed, bounds=bounds,
        responses=list(so.responses), objectives=list(so.objectives),
        constraints=list(so.constraints), pareto=pareto, rule=choose, chosen_index=idx,
        mode=mode, tolerance=tolerance if mode == "set" else None, best=best, pop=int(pop),
        gen=int(gen), seed=int(seed), n_eval=int(n_eval), seconds=seconds, surrogate=so,
        warnings=warnings, compromise_unit=unit)


def _feasible(problem, U):
    """Actual-unit points of ``U`` and whether each meets every constraint of ``problem``
    (re-evaluated here: pymoo's stored CV of the survivors is the same numbers)."""
    U = np.atleast_2d(U)
    out = {}
    problem._evaluate(U, out)
    G = out.get("G")
    feas = np.ones(len(U), bool) if G is None else np.all(G <= 0, axis=1)
    return problem.actual(U), feas


# --------------------------------------------------------------------------------------
# plots

def write_plots(result: OptimizationResult, directory: str | Path, n: int = 81) -> list[Path]:
    """PNG files in ``directory``: ``pareto_front.png`` (the front, compromise marked) and
    ``<response>_objective_<X>_<Y>.png`` per objective (its surface over two free factors,
    the others at the compromise, with the Pareto set drawn on it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plots {directory}: cannot create the folder ({exc.strerror})") from None
    P, chosen = result.pareto, result.chosen
    cols = result.objective_columns
    labels = [f"{o.column} ({o.unit})" for o in result.objectives]
    paths = []

    # the front
    m = len(cols)
    if m == 1:
        fig, ax = plt.subplots(figsize=(6, 4.5))
        x = result.free[0]
        ax.scatter(P[x], P[cols[0]], s=10, label="set within tolerance")
        ax.scatter([chosen[x]], [chosen[cols[0]]], marker="*", s=200, c="red",
                   label=f"chosen ({result.rule})")
        ax.set_xlabel(x)
        ax.set_ylabel(labels[0])
    else:
        pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
        fig, axes = plt.subplots(1, len(pairs), figsize=(5.5 * len(pairs), 4.5), squeeze=False)
        for ax, (i, j) in zip(axes[0], pairs):
            ax.scatter(P[cols[i]], P[cols[j]], s=10, label="Pareto front")
            ax.scatter([chosen[cols[i]]], [chosen[cols[j]]], marker="*", s=200, c="red",
                       label=f"chosen ({result.rule})")
            ax.set_xlabel(labels[i])
            ax.set_ylabel(labels[j])
        ax = axes[0][0]
    ax.legend(loc="best")
    fig.suptitle(f"NSGA-II: population {result.pop}, {result.gen} generations, "
                 f"seed {result.seed}")
    fig.tight_layout()
    path = directory / "pareto_front.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    paths.append(path)

    # each objective's surface with the set on it
    so = result.surrogate
    free = result.free
    base = np.array([float(chosen[f]) for f in result.factors])
    for k, o in enumerate(result.objectives):
        fig, ax = plt.subplots(figsize=(6, 4.8))
        if len(free) == 1:
            f = free[0]
            j = result.factors.index(f)
            g = np.linspace(*result.bounds[f], n)
            X = np.tile(base, (n, 1))
            X[:, j] = g
            ax.plot(g, so.values(so.predict(X))[:, k], "k-", lw=1, label="surrogate")
            ax.scatter(P[f], P[o.column], s=12, label="Pareto set")
            ax.scatter([chosen[f]], [chosen[o.column]], marker="*", s=200, c="red",
                       label=f"chosen ({result.rule})")
            ax.set_xlabel(f)
            ax.set_ylabel(labels[k])
            ax.legend(loc="best")
            name = f"{o.response}_objective_{f}.png"
        else:
            fi, fj = free[0], free[1]
            i, j = result.factors.index(fi), result.factors.index(fj)
            gi, gj = np.linspace(*result.bounds[fi], n), np.linspace(*result.bounds[fj], n)
            xi, xj = np.meshgrid(gi, gj)
            X = np.tile(base, (xi.size, 1))
            X[:, i], X[:, j] = xi.ravel(), xj.ravel()
            z = so.values(so.predict(X))[:, k].reshape(xi.shape)
            cs = ax.contourf(xi, xj, z, levels=20, cmap="viridis")
            ax.contour(xi, xj, z, levels=20, colors="k", linewidths=0.3)
            fig.colorbar(cs, ax=ax, label=labels[k])
            ax.scatter(P[fi], P[fj], s=8, c="white", edgecolors="k", linewidths=0.3,
                       label="Pareto set")
            ax.scatter([chosen[fi]], [chosen[fj]], marker="*", s=200, c="red",
                       label=f"chosen ({result.rule})")
            ax.set_xlabel(fi)
            ax.set_ylabel(fj)
            ax.legend(loc="best", fontsize=8)
            others = [f"{f} = {base[result.factors.index(f)]:g}" for f in result.factors
                      if f not in (fi, fj)]
            if others:
                ax.set_title(", ".join(others), fontsize=9)
            name = f"{o.response}_objective_{fi}_{fj}.png"
        fig.suptitle(o.describe())
        fig.tight_layout()
        path = directory / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths
