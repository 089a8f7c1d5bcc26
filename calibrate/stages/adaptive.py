"""The adaptive stage: Gaussian processes choose the runs (the algorithm:
:func:`calibrate.adaptive.calibrate_adaptive`), in place of screening, steepest ascent,
response surface, surrogate and optimization.  Passes on its predicted compromise to verify."""
from __future__ import annotations

from dataclasses import dataclass

from calibrate.adaptive import COMPROMISES

KEYS = {"skip": "", "factors": "", "initial": "", "batch": "", "max_runs": "",
        "tolerance_pct": "", "on_unreachable": "", "ranges": "", "compromise": ""}
RUNS_LAB_TESTS = True
CHOOSES_ITS_RUNS = True          # its points are chosen while it runs: no design beforehand
DECIDES_REACHABILITY = True      # its surrogate is the one its compromise comes from
REPLACES = ("screening", "steepest_ascent", "response_surface", "surrogate", "optimization")


@dataclass(frozen=True)
class AdaptiveStage:
    """Gaussian processes choose the runs (:func:`calibrate.adaptive.calibrate_adaptive`):
    ``initial`` space-filling runs, then rounds of ``batch``, at most ``max_runs``, over
    ``factors`` in their low..high; the stop within ``tolerance_pct`` of every target."""

    factors: tuple[str, ...]
    initial: int | None
    batch: int
    max_runs: int
    tolerance_pct: float
    on_unreachable: str = "stop"
    ranges: dict | None = None       # factor -> (low, high), units typed; default low..high
    compromise: str = "expected"     # calibrate.adaptive.COMPROMISES
    data: None = None
    replicates: int = 1
    name: str = "adaptive"


Stage = AdaptiveStage


def parse(ctx, raw) -> AdaptiveStage | None:
    """``stages.adaptive`` (None when skipped); read after the stages it replaces, so that a
    study naming both is told."""
    rd = ctx.rd
    path, s, skip, _ = ctx.common("adaptive", raw, KEYS)
    if skip:
        return None
    for other in REPLACES:
        if other in ctx.read:
            raise rd.error(path, f"the adaptive stage replaces stage {other}; a study "
                           "runs one or the other", f"skip: true for stage {other}, or "
                           "no adaptive stage")
    fs = ctx.factor_list(f"{path}.factors", s["factors"], False) if "factors" in s \
        else tuple(ctx.names)
    if not fs:
        raise rd.error(f"{path}.factors", "no factor to calibrate", "parameter names")
    targets = [r for r in ctx.responses if r in ctx.measurements]
    if not targets:
        raise rd.error(path, "no response has a measurement to calibrate against",
                       "a measurements entry")
    batch = rd.integer(f"{path}.batch", s.get("batch", 2), 1, 100)
    max_runs = rd.integer(f"{path}.max_runs", s.get("max_runs", 12), len(fs) + 1, 10000)
    initial = rd.integer(f"{path}.initial", s["initial"], len(fs) + 1, max_runs) \
        if "initial" in s else None
    tol = rd.number(f"{path}.tolerance_pct", s.get("tolerance_pct", 3.0), 0.0, 100.0,
                    True, True)
    on_unreach = rd.text(f"{path}.on_unreachable", s.get("on_unreachable", "stop"),
                         ("stop", "continue"))
    rg = ctx.ranges_map(f"{path}.ranges", s["ranges"]) if "ranges" in s else None
    comp = rd.text(f"{path}.compromise", s.get("compromise", "expected"), COMPROMISES)
    return AdaptiveStage(tuple(fs), initial, batch, max_runs, tol, on_unreach, rg, comp)


def describe(study, st) -> str:
    init = st.initial if st.initial is not None else "2 x factors + 2"
    return (f"Gaussian processes choose the runs on {', '.join(st.factors)}: {init} "
            f"space-filling, then rounds of {st.batch}, at most {st.max_runs}; the compromise: "
            f"{_compromise_words(st.compromise)}")


def _compromise_words(compromise: str) -> str:
    """What the compromise minimises, in the words of the report."""
    return ("the smallest worst relative error expected over the models' uncertainty of the "
            "mean responses" if compromise == "expected"
            else "the smallest worst relative error of the predicted means")


def _stop_words(res, st) -> str:
    """Why the sequence ended, in the words of the report."""
    if res.stopped == "converged":
        return (f"the models' compromise met every target within {st.tolerance_pct:g} % with "
                "a small enough uncertainty")
    if res.stopped == "unreachable":
        margin = float(res.rounds["unreachable_margin"].iloc[-1])
        return ("out of reach: at no point of the box did the models' 95 % bands of the mean "
                "responses reach every target within its tolerance (at the best point the "
                f"worst target lay {margin:.2f} tolerances beyond its band), so more runs would "
                "only have narrowed bands that already exclude the targets (on_unreachable: "
                "stop)")
    return f"at max_runs = {st.max_runs}"


def planned_runs(study, st) -> int | str:
    return f"{st.max_runs} runs at most, chosen as it goes"


def run(ctx, st) -> None:
    """The adaptive stage: each round's runs go through the runner into the store.  A resumed
    study replays the sequence: every point it chooses again has the same key, so the store
    hands back the stored run instead of running it (only runs in flight are lost)."""
    from calibrate.adaptive import calibrate_adaptive
    from calibrate.stages.running import point_spec
    from calibrate.study import RunSpec

    study, out, store, prog = ctx.study, ctx.out, ctx.store, ctx.prog
    bounds = {f: tuple((st.ranges or {}).get(f, study.parameter(f).range)) for f in st.factors}
    targets = {r: (m.mean, m.sd, m.n) for r, m in study.measurements.items()
               if r in study.responses}
    old = store.plan("adaptive") or {}
    specs = [RunSpec("adaptive", r["row"], r["replicate"], r["seed"], r["params"], {}, r["key"],
                     tuple(study.responses)) for r in old.get("runs", [])
             if old.get("master_seed") == study.seed]
    by_key = {sp.key: sp for sp in specs}

    def run_batch(jobs):
        wanted = []
        for p, seed in jobs:
            sp = point_spec(study, "adaptive", len(specs), seed, p)
            if sp.key not in by_key:
                specs.append(sp)
                by_key[sp.key] = sp
            wanted.append(by_key[sp.key])
        res = ctx.runner.run(specs, ctx.ref, store, master_seed=study.seed,
                             on_failure=study.on_failure, progress=prog)
        out.failures["adaptive"] = res.failures()
        ctx.check_builds()
        results = []
        for sp in wanted:
            run = store.read("adaptive", sp.key, arrays=False)
            if run.status != "ok":
                # not data: the sequence goes on without it and keeps away from its point
                prog.message(f"adaptive: run {sp.row + 1} failed ({run.reason}): left out of "
                             "the models; no later run or compromise is chosen nearer to it "
                             "than to a run that is data")
                results.append(None)
            else:
                results.append(run.responses)
        return results

    res = calibrate_adaptive(None, bounds, targets, max_runs=st.max_runs, batch=st.batch,
                             seed=study.stage_seed("adaptive") % (2 ** 32),
                             initial=st.initial, tolerance_pct=st.tolerance_pct,
                             run_batch=run_batch, compromise=st.compromise,
                             stop_unreachable=st.on_unreachable == "stop")
    out.adaptive = res
    out.tables["adaptive"] = res.history
    out.rsm_factors = list(st.factors)
    out.verified_points = [dict(res.chosen)]
    prog.message(f"adaptive: {res.n_runs} runs ({res.stopped}); predicted compromise "
                 + ", ".join(f"{f} = {v:.4g}" for f, v in res.chosen.items()))
    reach = res.reachability
    out.reachability["adaptive"] = reach
    prog.message(f"adaptive: reachability: {reach.summary()}")
    for w in reach.warnings:
        prog.message(f"adaptive: warning: {w}")
    for f, v in res.chosen.items():
        lo, hi = bounds[f]
        if v <= lo + 1e-3 * (hi - lo) or v >= hi - 1e-3 * (hi - lo):
            out.warnings.append(f"the chosen {f} = {v:.4g} sits on a bound of the search "
                                f"({lo:.4g}..{hi:.4g}): the optimum may lie beyond it")
    if not reach.all and st.on_unreachable == "stop":
        ctx.stop_unreachable(reach, "Gaussian processes", "adaptive")


def report_section(study, out, tmp):
    """The adaptive stage's rounds: the runs on the parameter plane, the models' predicted
    responses with the targets, and the convergence of the predicted error."""
    if out.adaptive is None:
        return None
    import numpy as np

    from calibrate.report import Figure, Section, Table, plot_png

    res = out.adaptive
    fs = list(res.bounds)
    sec = Section("Adaptive design (Gaussian processes choose the runs)", paragraphs=[
        f"{res.n_runs} DEM runs in {int(res.history['round'].max()) + 1} rounds "
        f"({int((res.history['round'] == 0).sum())} space-filling, then up to "
        f"{study.stages.adaptive.batch} a round); stopped: "
        + _stop_words(res, study.stages.adaptive)
        + f". Predicted compromise ({_compromise_words(res.compromise)}): "
        + ", ".join(f"{f} = {v:.4g}" for f, v in res.chosen.items())
        + "; predicted there: " + ", ".join(f"{r} {m:.4g} +/- {sd:.2g}"
                                            for r, (m, sd) in res.predicted.items()) + "."])
    cols = ["run", "round"] + fs + list(res.targets) + ["seed", "status"]
    sec.tables.append(Table("Runs of the adaptive design", res.history[cols]))
    fails = out.failures.get("adaptive") or []
    if fails:
        import pandas as pd

        sec.tables.append(Table("Failed runs (left out of the models; no run or compromise "
                                "chosen nearer to them than to a run that is data)",
                                pd.DataFrame(fails, columns=["run", "reason"])))
    sec.tables.append(Table("Rounds: the best predicted worst relative error and its 95 % "
                            "half-width", res.rounds))
    H_all = res.history
    failed = H_all["status"] == "failed"
    H = H_all[~failed]

    def convergence(fig):
        ax = fig.add_subplot(111)
        R = res.rounds
        ax.errorbar(R["runs"], R["best_predicted_error_pct"], yerr=R["half_width_pct"], fmt="o-",
                    capsize=3, label="best predicted worst relative error (95 % half-width)")
        ax.axhline(study.stages.adaptive.tolerance_pct, color="red", ls="--", lw=1,
                   label=f"tolerance {study.stages.adaptive.tolerance_pct:g} %")
        ax.set_xlabel("DEM runs")
        ax.set_ylabel("relative error (%)")
        ax.legend(fontsize=8)
    sec.figures.append(Figure("adaptive_convergence", "Convergence: the models' best predicted "
                              "worst relative error against the runs made", plot_png(convergence)))
    if len(fs) >= 2:
        fi, fj = fs[0], fs[1]
        lo, hi = np.array([res.bounds[f][0] for f in fs]), np.array([res.bounds[f][1] for f in fs])
        gi, gj = np.linspace(lo[0], hi[0], 61), np.linspace(lo[1], hi[1], 61)
        xi, xj = np.meshgrid(gi, gj)
        X = np.tile([res.chosen[f] for f in fs], (xi.size, 1))
        X[:, 0], X[:, 1] = xi.ravel(), xj.ravel()
        mu, _ = res.predict(X)
        for k, r in enumerate(res.targets):
            z = mu[:, k].reshape(xi.shape)
            t = res.targets[r][0]

            def plane(fig, z=z, t=t, r=r):
                ax = fig.add_subplot(111)
                cs = ax.contourf(xi, xj, z, levels=15, cmap="viridis")
                fig.colorbar(cs, ax=ax, label=f"predicted {r}")
                if z.min() <= t <= z.max():
                    ax.contour(xi, xj, z, levels=[t], colors="red", linewidths=1.5)
                    ax.plot([], [], "r-", label=f"lab {t:g}")
                ax.scatter(H[fi], H[fj], c=H["round"], cmap="autumn", edgecolors="k", s=30,
                           zorder=3, label="runs (colour: round)")
                if failed.any():
                    ax.scatter(H_all.loc[failed, fi], H_all.loc[failed, fj], marker="x", s=50,
                               c="k", zorder=3, label="failed runs (not data)")
                ax.scatter([res.chosen[fi]], [res.chosen[fj]], marker="*", s=220, c="white",
                           edgecolors="k", zorder=4, label="predicted compromise")
                ax.set_xlabel(fi)
                ax.set_ylabel(fj)
                ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
            sec.figures.append(Figure(f"adaptive_{r}", f"Gaussian process of {r} over {fi} and "
                                      f"{fj}: the runs by round, the lab value (red) and the "
                                      "predicted compromise (star)", plot_png(plane)))
    return sec
