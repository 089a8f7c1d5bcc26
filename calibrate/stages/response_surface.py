"""Response surface: a Box-Behnken or central composite design on the (significant) factors,
over their ranges, the ranges the study gives, or those the steepest ascent found.

Passes on the runs the surrogates are fitted to.
"""
from __future__ import annotations

from dataclasses import dataclass

from calibrate.errors import UserError
from calibrate.stages.reading import DataSource, to_float

KEYS = {"skip": "", "design": "", "factors": "", "alpha": "", "center": "", "ranges": "",
        "replicates": "", "data": ""}
RUNS_LAB_TESTS = True
# its runs, a report section each: the surface before an extension (optimization.on_unreachable:
# extend) and the extension's path come before the surface the optimum comes from
REPORT_TABLES = ("response_surface_first", "extend_path", "response_surface")
DESIGN_KEY = "alpha"      # the key a design outside the physical ranges is reported under
DECIDES_REACHABILITY = True   # its surrogate is the one the optimisation searches


def design_known_at_load(st) -> bool:
    """Whether the design is known when the study is read (given factors and ranges, not
    the screening's or the steepest ascent's): then it is checked against the physical ranges."""
    return isinstance(st.factors, tuple) and st.ranges != "steepest_ascent"


@dataclass(frozen=True)
class ResponseSurfaceStage:
    """Box-Behnken (bbd) or central composite (ccd, axial ``alpha``) design on ``factors`` (or
    "significant"), ``center`` centre points; ``ranges`` name -> (low, high) in units typed,
    or "steepest_ascent" (set from the path), or None (the parameters' ranges)."""

    design: str
    factors: tuple[str, ...] | str
    alpha: str | float | None
    center: int
    ranges: dict | str | None
    replicates: int = 1
    data: DataSource | None = None
    name: str = "response_surface"


Stage = ResponseSurfaceStage


def parse(ctx, raw) -> ResponseSurfaceStage | None:
    """``stages.response_surface`` (None when skipped)."""
    rd = ctx.rd
    path, s, skip, reps = ctx.common("response_surface", raw, KEYS)
    if skip:
        return None
    screening_on = "screening" in ctx.read
    design = rd.text(f"{path}.design", s.get("design"), ("bbd", "ccd")) if "design" in s \
        else None
    if design is None:
        raise rd.error(path, "missing key 'design'", "bbd, ccd")
    if "factors" in s:
        factors = ctx.factor_list(f"{path}.factors", s["factors"], True)
    elif screening_on:
        factors = "significant"
    else:
        factors = tuple(ctx.names)
    if factors == "significant" and not screening_on:
        raise rd.error(f"{path}.factors", "'significant' needs the screening stage, which "
                       "is skipped", "a list of parameter names")
    if factors != "significant":
        need = 3 if design == "bbd" else 2
        if len(factors) < need:
            raise rd.error(f"{path}.factors" if "factors" in s else "parameters",
                           f"a {design} design needs at least {need} factors, got "
                           f"{len(factors)}", f"{need} or more parameters")
    alpha = None
    if "alpha" in s:
        if design != "ccd":
            raise rd.error(f"{path}.alpha", "alpha is the axial distance of a central "
                           "composite design (design: ccd)", "leave alpha out for bbd")
        a = s["alpha"]
        if isinstance(a, str) and to_float(a) is None:
            alpha = rd.text(f"{path}.alpha", a, ("rotatable", "face", "inscribed"))
        else:
            alpha = rd.number(f"{path}.alpha", a, 0.0, 10.0, True, False, "coded")
    elif design == "ccd":
        alpha = "rotatable"
    center = rd.integer(f"{path}.center", s.get("center", 3 if design == "bbd" else 5), 0, 100)
    ranges = None
    if "ranges" in s:
        if isinstance(s["ranges"], str):
            ranges = rd.text(f"{path}.ranges", s["ranges"], ("steepest_ascent",))
            if "steepest_ascent" not in ctx.read:
                raise rd.error(f"{path}.ranges", "'steepest_ascent' needs the steepest-ascent "
                               "stage, which is skipped", "a mapping name -> [low, high]")
        else:
            ranges = ctx.ranges_map(f"{path}.ranges", s["ranges"])
    data = ctx.data_source(f"{path}.data", s.get("data"))
    return ResponseSurfaceStage(design, factors, alpha, center, ranges, reps, data)


def design(study, st, given):
    """The Box-Behnken or central composite table over the factors' box: their ranges, the
    study's ``ranges`` or ``given.ranges`` (from the steepest ascent)."""
    from calibrate import design as D

    fs = given.resolve_factors(st.factors)
    box = study.factor_ranges(fs)
    if isinstance(st.ranges, dict):
        box.update({n: r for n, r in st.ranges.items() if n in box})
    if st.ranges == "steepest_ascent" or given.ranges is not None:
        if given.ranges is None:
            raise UserError(f"stage {given.stage}: the ranges come from the steepest ascent; pass "
                            "ranges={name: (low, high)}")
        box.update({study.parameter(n).name: tuple(r) for n, r in given.ranges.items()})
    if st.design == "bbd":
        return D.box_behnken(box, center=st.center, fixed=given.held(fs))
    return D.central_composite(box, alpha=st.alpha, center=st.center, fixed=given.held(fs))


def describe(study, st) -> str:
    fs = st.factors if isinstance(st.factors, str) else ", ".join(st.factors)
    a = f", alpha {st.alpha}" if st.design == "ccd" else ""
    rg = "" if st.ranges is None else (" ranges from steepest ascent" if isinstance(st.ranges, str)
                                        else ", ranges " + ", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi)
                                                                     in st.ranges.items()))
    return f"{st.design} on {fs}{a}, {st.center} centre points{rg}, {st.replicates} replicate(s)"


def planned_runs(study, st) -> int | str:
    from calibrate.study import stage_design

    unknown = "runs set by the earlier stages"
    if st.factors == "significant" or st.ranges == "steepest_ascent":
        return unknown
    try:
        return len(stage_design(study, "response_surface")) * st.replicates
    except UserError:
        return unknown


def run(ctx, rs) -> None:
    """Run the design on the significant (or given) factors over the path's ranges."""
    from calibrate.study import design_problems, stage_design

    study, out = ctx.study, ctx.out
    if rs.factors == "significant" and study.stages.screening is None:
        raise UserError("response_surface: factors 'significant' need the screening stage")
    fs = list(out.significant) if rs.factors == "significant" else [study.parameter(f).name for f in rs.factors]
    if rs.factors == "significant" and rs.data is None:
        fs = _enough_factors(ctx, rs, fs)
    design_table = None
    if rs.data is None:
        kw = {"factors": fs}
        if rs.ranges == "steepest_ascent":
            ranges = out.rsm_ranges
            if not ranges:
                raise UserError("response_surface: ranges come from the steepest ascent, which did not run")
            kw["ranges"] = {f: ranges[f] for f in fs if f in ranges}
        if rs.design == "bbd" and len(fs) < 3:
            raise UserError(f"response_surface: a Box-Behnken design needs 3 or more factors, "
                            f"got {len(fs)} ({', '.join(fs)}); use design: ccd")
        design_table = stage_design(study, "response_surface", **kw)
        bad = design_problems(study, design_table)
        if bad:
            raise UserError("response_surface: " + "; ".join(bad))
    ctx.stage_runs("response_surface", design_table)
    out.rsm_factors = fs


def _enough_factors(ctx, rs, fs):
    """The significant factors, and as many of the next largest screening effects as the
    design needs (a central composite 2 factors, a Box-Behnken 3): a surface over one factor
    is no design of this stage, and the next effect is the next best guess of what matters."""
    need = 3 if rs.design == "bbd" else 2
    screening = ctx.out.analysis.get("screening") or {}
    if len(fs) >= need or not screening:
        return fs
    effects = {}
    for res in screening.values():
        for f, e in (res.get("effects") or {}).items():
            effects[f] = max(effects.get(f, 0.0), abs(float(e["effect"])))
    more = [f for f in sorted(effects, key=lambda f: -effects[f]) if f not in fs][: need - len(fs)]
    if not more:
        return fs
    ctx.out.notes.append(
        f"response surface: {len(fs)} significant factor(s) ({', '.join(fs) or 'none'}); the "
        f"{'ccd' if need == 2 else 'bbd'} needs {need}, so the next largest screening "
        f"effect(s) join: {', '.join(more)}")
    ctx.prog.message(f"response_surface: {', '.join(fs)} significant; {', '.join(more)} (the next "
                     "largest screening effect) joins the design")
    names = [p.name for p in ctx.study.parameters]
    return sorted(fs + more, key=names.index)


def table_title(table, out) -> str:
    """The title of the report section of the runs in ``out.tables[table]``."""
    if table == "response_surface_first":
        return "Response surface before the extension"
    if table == "extend_path":
        return "Extension path (toward the targets)"
    if "response_surface_first" in out.tables:
        return "Response surface (after the extension)"
    return "Response surface"


def report(study, out, sec, df, tmp) -> None:
    """The response-surface section: the ANOVA of the quadratic, its contours with the
    chosen point and the lab values, predicted against observed, and the GP's leave-one-out."""
    if "response_surface" not in out.analysis:
        return
    from calibrate.analysis import format_report
    from calibrate.analysis import write_plots as ap
    from calibrate.report import Figure

    res = out.analysis["response_surface"]
    sec.blocks.append(format_report(res))
    fs = out.rsm_factors
    resp = out.surrogate_responses
    chosen = out.verified_points[0] if out.verified_points else None
    targets = {r: m.mean for r, m in study.measurements.items()}
    for p in ap(res, out.surrogates["quadratic"], df, fs, resp, tmp / "rsm",
                chosen=chosen, targets=targets):
        if "contour" in p.name:
            r_name = next((r for r in resp if p.stem.startswith(f"{r}_contour")), p.stem)
            sec.figures.append(Figure(
                f"rsm_{p.stem}", f"Quadratic response surface of {r_name}: the design "
                "runs (dots), the chosen point (star) and the lab value (red line)",
                p.read_bytes()))
        elif "predicted_vs_observed" in p.name:
            sec.figures.append(Figure(f"rsm_{p.stem}", f"Quadratic: predicted vs observed ({p.stem.split('_')[0]})", p.read_bytes()))
    sec.figures += _gp_figures(df, fs, resp)


def _gp_figures(df, fs, resp):
    """GP leave-one-out predicted vs observed (in-sample a GP interpolates: says nothing)."""
    import numpy as np

    from calibrate.report import Figure, plot_png
    from surrogates.gp import GaussianProcessSurrogate

    figs = []
    X = df[fs].to_numpy(dtype=float)
    for j, r in enumerate(resp):
        y = df[r].to_numpy(dtype=float)
        pred = np.empty_like(y)
        for i in range(len(y)):
            keep = np.arange(len(y)) != i
            gp = GaussianProcessSurrogate(n_restarts_optimizer=0, random_state=0).fit(X[keep], y[keep])
            pred[i] = float(np.ravel(gp.predict(X[i:i + 1]))[0])

        def plot(fig, y=y, pred=pred, r=r):
            ax = fig.add_subplot(111)
            ax.plot(y, pred, "o")
            lo, hi = min(y.min(), pred.min()), max(y.max(), pred.max())
            ax.plot([lo, hi], [lo, hi], "k--", lw=1)
            ax.set_xlabel(f"observed {r}")
            ax.set_ylabel(f"GP leave-one-out prediction of {r}")
        figs.append(Figure(f"gp_{r}_loo", f"Gaussian process: leave-one-out predicted vs observed ({r})", plot_png(plot)))
    return figs
