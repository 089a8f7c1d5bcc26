"""Adaptive calibration: Gaussian processes choose the next runs of any simulator.

:func:`calibrate_adaptive` calibrates ``simulate(params, seed) -> {response: value}`` against
lab targets in few runs:

1. a space-filling start: ``initial`` points of a scrambled Latin hypercube of the bounds
   (optimized for centred discrepancy, seeded);
2. rounds of ``batch`` points (one per worker).  Each response gets a Gaussian process over
   the unit cube of the bounds (scikit-learn, anisotropic Matern 5/2 plus a white-noise term:
   DEM runs at one point scatter by a degree or more, so the models smooth rather than
   interpolate).  The objective is the one the optimization stage minimises with the minimax
   rule, ``f(x) = max_i |y_i(x) - t_i| / |t_i|`` (the worst relative error).  A candidate's
   worth is its expected improvement of ``f`` over the best predicted value among the runs so
   far, estimated by Monte Carlo over the GPs' posteriors (fixed normal draws, so the
   choice is repeatable): it balances refinement near the predicted optimum (low mean)
   against exploration (large posterior sd).  The candidates are a Sobol sample of the box,
   local refinements of the predicted optimum and the points already run (a replicate is
   chosen where the noise makes it worth more than a new point).  A batch is filled
   greedily: after each pick the models are told that the pick returned their mean there
   (the "kriging believer"), which lowers the worth of its neighbourhood, so the batch spreads;
3. the stop: when the predicted compromise meets every target within its tolerance and the
   models' 95 % half-width there is within it too, after at least one round, or at
   ``max_runs``.  Models fitted to the space-filling start alone have not been run where they
   place the optimum: on Study A's cylinder lift the start's 8 runs gave a compromise
   predicted within 3 % that re-ran 4.3 % off.  With ``stop_unreachable``, also the mirror
   of that rule: when at no point of the box do the models' 95 % bands of the mean responses
   reach every target within its tolerance (the tolerance of the reachability judgement,
   below), after at least one round: the targets cannot be met together, and more runs
   would only narrow the bands that already exclude them.  Each round logs the margin,
   ``unreachable_margin``: the least, over the box, of the worst target's distance from its
   band in tolerances (above 1: out of reach everywhere).

The compromise (``compromise="expected"``, the default) is the point of the smallest worst
relative error *expected over the models' uncertainty* of the mean responses: the mean over
the fixed normal draws of ``f(mu + sd_mean z)``, with ``sd_mean`` the models' sd without their
white noise (the scatter of one run, which a verification's mean of replicates averages
out).  Where the targets are met on a whole surface of points, as Study A's one stacking
angle is by many (A, B, C), the means alone (``compromise="mean"``, the choice until
2026-12-24) take whichever point of it the optimizer finds first, which may lie where the
runs are few and the models wrong; the expected error takes the point the runs pin down
(``benchmarks/bench_adaptive.py --case one``: docs/validation/adaptive.md).

The acquisition is written here: the libraries that have batch expected improvement
(BoTorch, Ax) need PyTorch, a dependency of several GB for a few dozen lines; scikit-learn,
already used, provides the models.

Reachability (:mod:`calibrate.reachability`) is judged from the final models; after every
round the out-of-reach margin of item 3 is, so that with ``stop_unreachable`` a study learns
early when the targets lie outside what the box gives.

A run that fails (the simulator returns None: a DEM run that diverged, a seed box whose
funnel arched) is recorded with ``status`` "failed" and is not data: the models are fitted to
the runs that are, and the part of the box nearer to a failed run than to any run that is data
(the nearest-neighbour guess of where runs fail) is neither chosen for a run nor for the
compromise.  A failed run counts against ``max_runs``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from calibrate.errors import UserError

N_MC = 128              # posterior draws per candidate for the expected improvement
N_CANDIDATES = 1024     # Sobol candidates of the unit cube per pick
COMPROMISES = ("expected", "mean")   # what the compromise minimises (module doc)


@dataclass
class AdaptiveResult:
    """What :func:`calibrate_adaptive` found.

    chosen : factor -> value (the predicted compromise, actual units).
    n_runs : simulator calls made (never more than ``max_runs``).
    history : one row per run: ``run``, ``round`` (0 = the space-filling start), the factors,
        the responses (NaN for a failed run), ``seed`` and ``status`` ("ok" or "failed").
    predicted : response -> (mean, sd) of the models at ``chosen``.
    rounds : one row per round: runs so far, the best predicted worst relative error (%),
        its 95 % half-width, whether the stopping rule held, and the unreachable margin
        (module doc, item 3).
    stopped : why the loop ended ("converged", "unreachable" or "max_runs").
    reachability : :class:`calibrate.reachability.Reachability` from the final models.
    models : response -> the fitted ``GaussianProcessRegressor`` (inputs in the unit cube).
    compromise : what the compromise minimised ("expected" or "mean", module doc).
    """

    chosen: dict[str, float]
    n_runs: int
    history: pd.DataFrame
    predicted: dict[str, tuple[float, float]]
    rounds: pd.DataFrame
    stopped: str
    reachability: object = None
    models: dict = field(default_factory=dict, repr=False)
    bounds: dict = field(default_factory=dict)
    targets: dict = field(default_factory=dict)
    compromise: str = "expected"

    def predict(self, X):
        """Mean and sd (n, n_responses) of the final models at actual-unit points ``X``."""
        lo, hi = _box(self.bounds)
        U = (np.atleast_2d(np.asarray(X, float)) - lo) / (hi - lo)
        out = [m.predict(U, return_std=True) for m in self.models.values()]
        return np.column_stack([o[0] for o in out]), np.column_stack([o[1] for o in out])


def _box(bounds):
    lo = np.array([float(b[0]) for b in bounds.values()])
    hi = np.array([float(b[1]) for b in bounds.values()])
    return lo, hi


def _targets(targets: dict) -> dict[str, tuple[float, float | None, int | None]]:
    out = {}
    for name, t in targets.items():
        if np.ndim(t) == 0:
            t = (float(t), None, None)
        t = tuple(t)
        if len(t) != 3:
            raise UserError(f"target '{name}': give MEAN or (MEAN, SD, N), got {t!r}")
        mean = float(t[0])
        if not math.isfinite(mean) or mean == 0:
            raise UserError(f"target '{name}': the mean {mean!r} must be finite and nonzero "
                            "(relative errors)")
        out[name] = (mean, None if t[1] is None else float(t[1]), None if t[2] is None else int(t[2]))
    return out


def _fit(U: np.ndarray, y: np.ndarray, seed: int, kernel=None):
    """One GP on unit-cube inputs; ``kernel`` given: its hyperparameters are kept (no
    optimization), as the kriging believer's refits need."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    if kernel is None:
        k = U.shape[1]
        kernel = (ConstantKernel(1.0, (1e-3, 1e3))
                  * Matern(length_scale=np.full(k, 0.5), length_scale_bounds=(5e-2, 2e1), nu=2.5)
                  + WhiteKernel(0.05, (1e-6, 1.0)))
        gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=3,
                                      random_state=seed)
    else:
        gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, optimizer=None)
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(U, y)
    # the white-noise variance in the response's units: the kernel's noise level is in the
    # units of y scaled to sd 1 (normalize_y divides by np.std(y), by 1 where that is below
    # 10 eps); the predicted sd includes it, the sd of the mean response does not
    scale = float(np.std(y))
    scale = scale if scale >= 10 * np.finfo(float).eps else 1.0
    gp.noise_var_ = float(gp.kernel_.k2.noise_level) * scale * scale
    return gp


def _worst_rel(mu: np.ndarray, t: np.ndarray) -> np.ndarray:
    """max_i |mu_i - t_i| / |t_i| over the last axis."""
    return np.max(np.abs(mu - t) / np.abs(t), axis=-1)


class _Models:
    """The GPs of every response, with the vectorised objective, its expected value over the
    models' uncertainty and its expected improvement."""

    def __init__(self, gps, t, z, compromise="expected"):
        self.gps, self.t, self.z, self.compromise = gps, t, z, compromise

    def mean_sd(self, U, latent=False):
        """Predicted mean and sd (n, responses); ``latent``: the sd of the mean response,
        the white noise (one run's scatter) taken out."""
        out = [g.predict(U, return_std=True) for g in self.gps]
        mu = np.column_stack([o[0] for o in out])
        sd = np.column_stack([o[1] for o in out])
        if latent:
            noise = np.array([g.noise_var_ for g in self.gps])
            sd = np.sqrt(np.maximum(sd * sd - noise, 0.0))
        return mu, sd

    def f(self, U):
        return _worst_rel(self.mean_sd(U)[0], self.t)

    def expected_f(self, U):
        """The worst relative error expected over the models' posterior of the mean
        responses (the fixed normal draws of :meth:`ei`): the error of the mean plus what
        the models do not know there."""
        mu, sd = self.mean_sd(U, latent=True)
        Y = mu[None] + sd[None] * self.z[:, None, :]
        return _worst_rel(Y, self.t).mean(axis=0)

    def objective(self, U):
        """What the compromise minimises."""
        return self.expected_f(U) if self.compromise == "expected" else self.f(U)

    def ei(self, U, f_best):
        mu, sd = self.mean_sd(U)
        # draws (n_mc, n, m) of every response, the same normal draws for every candidate
        Y = mu[None] + sd[None] * self.z[:, None, :]
        return np.maximum(f_best - _worst_rel(Y, self.t), 0.0).mean(axis=0)


FAILED = object()       # a run that failed, as the sequence records it


def _unreachable_margin(models: _Models, t: np.ndarray, tol: np.ndarray, cand: np.ndarray,
                        seed: int) -> float:
    """min over the box of max_i (|mu_i - t_i| - 1.96 sd_i) / tol_i, sd_i the sd of the
    mean response (the white noise out): above 1, no point of the box has every target
    within its tolerance of its 95 % band.  The minimum over the Sobol candidates, then over
    clouds of points around the best of them, twice, each time closer (vectorised: one
    prediction per pass, where L-BFGS-B from each would take hundreds); the clouds' points
    drawn from the sequence's ``seed``."""
    def worst(U):
        mu, sd = models.mean_sd(U, latent=True)
        return np.max((np.abs(mu - t) - 1.96 * sd) / tol, axis=-1)

    rng = np.random.default_rng([int(seed), 3])
    U, v = cand, worst(cand)
    radius = 1.0 / len(cand) ** (1.0 / cand.shape[1])     # about the candidates' spacing
    for _ in range(2):
        best = U[np.argsort(v)[:8]]
        cloud = best[:, None, :] + radius * rng.uniform(-1.0, 1.0, (8, 64, cand.shape[1]))
        U = np.vstack([best, np.clip(cloud.reshape(-1, cand.shape[1]), 0.0, 1.0)])
        v = worst(U)
        radius /= 4.0
    return float(v.min())


def _runs_here(U: np.ndarray, U_ok: np.ndarray, U_failed: np.ndarray) -> np.ndarray:
    """For each point of ``U``: is its nearest run one that is data (ties count as data)?  The
    nearest-neighbour guess of where runs fail; every point when none has failed."""
    U = np.atleast_2d(U)
    if len(U_failed) == 0:
        return np.ones(len(U), bool)
    d_ok = np.min(((U[:, None, :] - U_ok[None]) ** 2).sum(-1), axis=1)
    d_failed = np.min(((U[:, None, :] - U_failed[None]) ** 2).sum(-1), axis=1)
    return d_ok <= d_failed


def _refine(fun, U0: np.ndarray, k: int = 4) -> np.ndarray:
    """L-BFGS-B from the ``k`` best of ``U0`` on a scalar function of the unit cube."""
    from scipy.optimize import minimize

    v = fun(U0)
    best = []
    for i in np.argsort(v)[:k]:
        r = minimize(lambda u: float(fun(u[None, :])[0]), U0[i], method="L-BFGS-B",
                     bounds=[(0.0, 1.0)] * U0.shape[1], options={"maxiter": 100})
        best.append(np.clip(r.x, 0.0, 1.0))
    return np.array(best)


def _draws(seed, n_resp: int):
    """The seed of the space-filling start and of the Sobol candidates, and the fixed normal
    draws of the expected improvement, all from the sequence's seed."""
    rng_design = int(np.random.SeedSequence([int(seed), 1]).generate_state(1)[0])
    return rng_design, np.random.default_rng([int(seed), 2]).standard_normal((N_MC, n_resp))


def _candidates(d: int, rng_design: int) -> np.ndarray:
    from scipy.stats import qmc

    return qmc.Sobol(d=d, scramble=True, seed=rng_design).random(N_CANDIDATES)


def _compromise(H_all, names, lo, hi, resp, t, z, seed, cand_sobol, compromise):
    """The models fitted to the runs of ``H_all`` that are data, and their compromise: the
    minimum of the worst relative error (``compromise`` "expected": expected over the models'
    posterior of the mean responses; "mean": of the predicted means) over the candidates,
    L-BFGS-B refinements of the best of them and the points run, away from the runs that
    failed.  Returns (U, U_failed, gps, models, candidates, u_best) in the unit cube of the
    bounds."""
    good = (H_all["status"] == "ok").to_numpy()
    H = H_all[good]
    U = (H[names].to_numpy(float) - lo) / (hi - lo)
    U_failed = (H_all[names].to_numpy(float)[~good] - lo) / (hi - lo)
    gps = [_fit(U, H[r].to_numpy(float), int(seed)) for r in resp]
    models = _Models(gps, t, z, compromise)
    start = np.vstack([cand_sobol[_runs_here(cand_sobol, U, U_failed)], U])
    Uc = np.vstack([_refine(models.objective, start), U])
    fc = np.where(_runs_here(Uc, U, U_failed), models.objective(Uc), np.inf)
    return U, U_failed, gps, models, Uc, Uc[int(np.argmin(fc))]


def choose_again(result: AdaptiveResult, runs: pd.DataFrame, seed) -> AdaptiveResult:
    """The compromise chosen again with more runs as data: the sequence's runs
    (``result.history``) and ``runs`` (the factors and every target response, e.g. the
    replicates of a verification that failed at ``result.chosen``), the Gaussian processes
    fitted anew (hyperparameters too), the compromise found as the sequence finds it, with
    the same candidates and draws (``seed``: the sequence's).  Returns a copy of ``result``
    with ``chosen``, ``predicted`` and ``models`` of the new fit; the history and rounds are
    the sequence's."""
    import dataclasses

    names, resp = list(result.bounds), list(result.targets)
    missing = [c for c in names + resp if c not in runs.columns]
    if missing:
        raise UserError(f"adaptive: the runs to add have no column {missing[0]!r}")
    lo, hi = _box(result.bounds)
    t = np.array([result.targets[r][0] for r in resp])
    rng_design, z = _draws(seed, len(resp))
    extra = runs[names + resp].astype(float).assign(status="ok")
    H_all = pd.concat([result.history[names + resp + ["status"]], extra], ignore_index=True)
    _, _, gps, models, _, u_best = _compromise(H_all, names, lo, hi, resp, t, z, int(seed),
                                               _candidates(len(names), rng_design),
                                               result.compromise)
    mu, sd = models.mean_sd(u_best[None, :])
    return dataclasses.replace(
        result, chosen={f: float(v) for f, v in zip(names, lo + u_best * (hi - lo))},
        predicted={r: (float(mu[0, j]), float(sd[0, j])) for j, r in enumerate(resp)},
        models=dict(zip(resp, gps)))


def calibrate_adaptive(simulate, bounds: dict[str, tuple[float, float]], targets: dict,
                       max_runs: int = 12, batch: int = 2, seed: int = 0,
                       initial: int | None = None, tolerance_pct: float = 3.0,
                       run_batch=None, history: pd.DataFrame | None = None,
                       compromise: str = "expected",
                       stop_unreachable: bool = False) -> AdaptiveResult:
    """Calibrate ``simulate`` against ``targets`` in at most ``max_runs`` runs (module doc).

    simulate : ``simulate(params: dict, seed: int) -> dict`` of responses, or None for a run
        that failed (module doc); called once per run.
    bounds : factor -> (low, high), the units ``simulate`` takes.
    targets : response -> lab ``(mean, sd, n)`` (or a mean alone).
    batch : points per round (one per worker).
    initial : runs of the space-filling start (default ``2 * factors + 2``, at most
        ``max_runs - batch``).
    tolerance_pct : the stop: every target met within this relative error by the models'
        compromise, and their 95 % half-width there within it too.
    run_batch : optional ``run_batch([(params, seed), ...]) -> [responses or None, ...]``
        replacing the serial loop (a parallel runner, or a results store that resumes).
    history : runs already made (the layout of :attr:`AdaptiveResult.history`), e.g. of an
        interrupted call: the sequence is replayed and each of them is reused where it comes
        again, so none is repeated and the sequence is the uninterrupted one.
    compromise : "expected" (default): the compromise minimises the worst relative error
        expected over the models' uncertainty of the mean responses; "mean": that of the
        predicted means (the choice before 2026-12-24; module doc).
    stop_unreachable : stop as soon as the models' 95 % bands put every point of the box out
        of reach of some target (module doc, item 3), after at least one round.
    """
    names = list(bounds)
    if not names:
        raise UserError("adaptive: no factor to calibrate (bounds is empty)")
    for f, b in bounds.items():
        lo_, hi_ = (float(v) for v in b)
        if not (math.isfinite(lo_) and math.isfinite(hi_) and lo_ < hi_):
            raise UserError(f"adaptive: bounds of '{f}': give LOW < HIGH, finite; got {b!r}")
    tg = _targets(targets)
    if not tg:
        raise UserError("adaptive: no target to calibrate against")
    d = len(names)
    if not (isinstance(batch, (int, np.integer)) and batch >= 1):
        raise UserError(f"adaptive: batch {batch!r}: give an integer >= 1")
    if initial is None:
        initial = max(d + 1, min(2 * d + 2, max_runs - batch))
    if not (isinstance(initial, (int, np.integer)) and initial >= d + 1):
        raise UserError(f"adaptive: initial {initial!r}: give at least factors + 1 = {d + 1} runs")
    if not (isinstance(max_runs, (int, np.integer)) and max_runs >= initial):
        raise UserError(f"adaptive: max_runs {max_runs!r} must be >= initial ({initial})")
    if not (math.isfinite(tolerance_pct) and tolerance_pct > 0):
        raise UserError(f"adaptive: tolerance_pct {tolerance_pct!r}: give a number > 0")
    if compromise not in COMPROMISES:
        raise UserError(f"adaptive: compromise {compromise!r}: give one of "
                        f"{', '.join(COMPROMISES)}")
    lo, hi = _box(bounds)
    resp = list(tg)
    t = np.array([tg[r][0] for r in resp])
    tol = tolerance_pct / 100.0
    # the reachability judgement's tolerances (the lab sd where it is larger than tol)
    reach_tol = {r: max(tg[r][1] or 0.0, tol * abs(tg[r][0])) for r in resp}
    tol_reach = np.array([reach_tol[r] for r in resp])
    ss = np.random.SeedSequence(int(seed))
    run_seeds = [int(c.generate_state(1)[0]) for c in ss.spawn(int(max_runs))]
    rng_design, z = _draws(seed, len(resp))

    # runs made before (a resumed sequence): the sequence is replayed, and each run it asks
    # for again is taken from here instead of being made
    done = [] if history is None or history.empty else history.to_dict("records")
    rows = []

    def run(points, rnd):
        jobs = []
        for x in points:
            k = len(rows) + len(jobs)
            jobs.append(({f: float(v) for f, v in zip(names, x)}, run_seeds[k]))
        results = [None] * len(jobs)
        for i, (p, s) in enumerate(jobs):
            k = len(rows) + i
            if k < len(done):
                old = done[k]
                if int(old["seed"]) != s or any(not np.isclose(float(old[f]), p[f], rtol=1e-12,
                                                               atol=0.0) for f in names):
                    raise UserError(f"adaptive: run {k} of the history is not the run this "
                                    "sequence makes there (another seed, bounds or targets); "
                                    "start again without it")
                results[i] = FAILED if old.get("status", "ok") == "failed" else \
                    {r: old[r] for r in resp}
        todo = [i for i, r in enumerate(results) if r is None]
        if todo:
            sub = [jobs[i] for i in todo]
            got = list(run_batch(sub)) if run_batch is not None else [simulate(p, s) for p, s in sub]
            if len(got) != len(sub):
                raise UserError(f"adaptive: the runner returned {len(got)} results for {len(sub)} runs")
            for i, g in zip(todo, got):
                results[i] = FAILED if g is None else g
        for (p, s), res in zip(jobs, results):
            if res is FAILED:
                rows.append({"run": len(rows), "round": rnd, **p, **{r: np.nan for r in resp},
                             "seed": s, "status": "failed"})
                continue
            miss = [r for r in resp if r not in res]
            if miss:
                raise UserError(f"adaptive: the simulator gave no response '{miss[0]}'; it gave "
                                f"{', '.join(res) or 'none'}")
            rows.append({"run": len(rows), "round": rnd, **p,
                         **{r: float(res[r]) for r in resp}, "seed": s, "status": "ok"})

    from scipy.stats import qmc

    U0 = qmc.LatinHypercube(d=d, seed=rng_design, optimization="random-cd").random(initial)
    run(lo + U0 * (hi - lo), 0)
    log = []
    stopped = "max_runs"
    rnd = 0
    cand_sobol = _candidates(d, rng_design)
    while True:
        H_all = pd.DataFrame(rows)
        good = (H_all["status"] == "ok").to_numpy()
        if good.sum() < d + 1:
            raise UserError(f"adaptive: {int((~good).sum())} of the {len(H_all)} runs failed "
                            f"(runs {', '.join(str(int(k) + 1) for k in H_all['run'][~good])}); "
                            f"the models need at least factors + 1 = {d + 1} runs that are data. "
                            "Fix the cause of the failures or narrow the bounds")
        H = H_all[good]
        U, U_failed, gps, models, Uc, u_best = _compromise(H_all, names, lo, hi, resp, t, z,
                                                           int(seed), cand_sobol, compromise)
        mu, sd = models.mean_sd(u_best[None, :])
        err = np.abs(mu[0] - t) / np.abs(t)
        half = 1.96 * sd[0] / np.abs(t)
        ok = bool(np.all(err <= tol) and np.all(half <= tol)) and rnd >= 1
        margin = _unreachable_margin(models, t, tol_reach, cand_sobol, int(seed))
        log.append({"round": rnd, "runs": len(rows), "best_predicted_error_pct": 100 * float(err.max()),
                    "half_width_pct": 100 * float(half.max()), "converged": ok,
                    "unreachable_margin": margin})
        if ok:
            stopped = "converged"
            break
        if stop_unreachable and rnd >= 1 and margin > 1.0:
            stopped = "unreachable"
            break
        left = max_runs - len(rows)
        if left <= 0:
            break
        # a batch by expected improvement with the kriging believer
        rnd += 1
        picks = []
        Ub, gp_b = U.copy(), gps
        yb = {r: H[r].to_numpy(float) for r in resp}
        cands = np.vstack([cand_sobol, Uc, U])
        allowed = _runs_here(cands, U, U_failed)
        for _ in range(min(batch, left)):
            mb = _Models(gp_b, t, z)
            f_best = float(mb.f(Ub).min())
            e = np.where(allowed, mb.ei(cands, f_best), -1.0)
            u = cands[int(np.argmax(e))]
            picks.append(u)
            m_u = mb.mean_sd(u[None, :])[0][0]
            Ub = np.vstack([Ub, u])
            for j, r in enumerate(resp):
                yb[r] = np.append(yb[r], m_u[j])
            gp_b = [_fit(Ub, yb[r], int(seed), kernel=g.kernel_) for r, g in zip(resp, gps)]
        run(lo + np.array(picks) * (hi - lo), rnd)

    from calibrate.reachability import assess

    def predict_actual(X):
        return models.mean_sd((np.atleast_2d(X) - lo) / (hi - lo))[0]

    reach = assess(predict_actual, names, dict(bounds), {r: tg[r][0] for r in resp},
                   reach_tol, responses=resp, data=H.reset_index(drop=True), seed=int(seed))
    chosen = {f: float(v) for f, v in zip(names, lo + u_best * (hi - lo))}
    return AdaptiveResult(chosen=chosen, n_runs=len(rows), history=pd.DataFrame(rows),
                          predicted={r: (float(mu[0, j]), float(sd[0, j])) for j, r in enumerate(resp)},
                          rounds=pd.DataFrame(log), stopped=stopped, reachability=reach,
                          models=dict(zip(resp, gps)), bounds=dict(bounds),
                          targets={r: tg[r] for r in resp}, compromise=compromise)
