"""Surrogates fitted to the response-surface runs: the quadratic (full, or reduced by backward
elimination) with its ANOVA, and a Gaussian process; ``kind`` names the one optimized."""
from __future__ import annotations

from dataclasses import dataclass

from calibrate.errors import UserError

KEYS = {"skip": "", "kind": "", "model": "", "responses": ""}
RUNS_LAB_TESTS = False


@dataclass(frozen=True)
class SurrogateStage:
    """Surrogate fitted to the response-surface runs: ``kind`` quadratic | gp, ``model``
    full | reduced (backward elimination), for ``responses`` (default: all)."""

    kind: str
    model: str
    responses: tuple[str, ...]
    name: str = "surrogate"


Stage = SurrogateStage


def parse(ctx, raw) -> SurrogateStage | None:
    """``stages.surrogate`` (None when skipped)."""
    rd = ctx.rd
    path, s, skip, _ = ctx.common("surrogate", raw, KEYS)
    if skip:
        return None
    kind = rd.text(f"{path}.kind", s.get("kind", "quadratic"), ("quadratic", "gp"))
    model = rd.text(f"{path}.model", s.get("model", "full"), ("full", "reduced"))
    resp = rd.name_list(f"{path}.responses", s["responses"], ctx.responses, "responses") \
        if "responses" in s else tuple(ctx.responses)
    if "response_surface" not in ctx.read:
        raise rd.error(path, "a surrogate is fitted to the response-surface runs, and that "
                       "stage is skipped", "skip: true, or a response_surface stage")
    return SurrogateStage(kind, model, resp)


def describe(study, st) -> str:
    return f"{st.kind} ({st.model}) for {', '.join(st.responses)}"


def run(ctx, st) -> None:
    """Fit the quadratic (with its ANOVA and quality warnings) and the GP."""

    study, out = ctx.study, ctx.out
    df = out.tables.get("response_surface")
    if df is None:
        raise UserError("surrogate: needs the response-surface runs (stage response_surface)")
    fs = out.rsm_factors
    resp = list(st.responses) or list(study.responses)
    res, rsm = ctx.fit_or_say_failures("response_surface", lambda: fit_quadratic(
        study, st, df, fs, resp, "response surface: "))
    out.analysis["response_surface"] = res
    out.surrogates["quadratic"] = rsm
    for r_ in resp:
        a = res[r_]
        out.warnings += [f"quadratic surrogate: {w}" for w in a.get("warnings", [])]
        if a.get("r2_pred") is not None and a["r2_pred"] < 0:
            out.warnings.append(
                f"quadratic surrogate: response '{r_}': predicted R^2 = "
                f"{a['r2_pred']:.2f} < 0: it predicts a left-out run worse than the "
                "mean of the others does (noise larger than the effects, or the "
                "wrong model)")
    out.surrogates["gp"] = fit_gp(study, df, fs, resp)
    out.surrogate_responses = resp


def fit_quadratic(study, st, df, fs, resp, where):
    """(ANOVA per response, the fitted quadratic) of the table ``df``."""
    from calibrate.analysis import analyze_table

    model = "reduced" if st.model == "reduced" else "quadratic"
    return analyze_table(df, fs, resp, model=model, surrogate="gp", where=where,
                         seed=study.stage_seed("surrogate") % (2 ** 31))


def fit_gp(study, df, fs, resp):
    """The Gaussian process of the table ``df``, its seed from the study."""
    from calibrate.objectives import fit_surrogate

    return fit_surrogate(df, fs, resp, surrogate="gp", seed=study.stage_seed("surrogate") % (2 ** 31))
