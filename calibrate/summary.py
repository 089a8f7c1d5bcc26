"""What a study hands to a script: ``summary.json`` and ``calibrated.yaml`` in its output folder.

``summary.json``: the verdict (``verified``: true, false, or null when no verification ran),
the sentence the report opens with, the chosen parameters in the units typed, one row per
verified response (:meth:`calibrate.verify.VerificationResult.rows`: ``response``,
``dem_mean``, ``dem_sd``, ``n``, ``lab_mean``, ``lab_sd``, ``lab_n``, ``p``,
``relative_error_pct``, ``pass`` and the equivalence test beside them), the pass rule, the
reachability of the targets (``reachable``: response -> bool and ``all``), the DEM runs and
seconds per stage (``seconds`` this invocation's; ``seconds_all_invocations`` and
``invocations`` over every invocation of a resumed study, from the store), the warnings,
why the study stopped early (``stopped``), and what the runs' numbers depend on (``build``).

``calibrated.yaml``: the calibrated parameters as a ``fixed:`` block (lab-test parameter
names, values in the units typed) that another study can paste, with the study's own fixed
parameters beside them.
"""
from __future__ import annotations

import json
from pathlib import Path


def _clean(v):
    """JSON-ready: NumPy scalars as Python ones, NaN as None, through dicts and lists."""
    from calibrate.verify import _clean as scalar

    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return scalar(v)


def final_reachability(out):
    """The reachability that decides: of the stage whose surrogate the optimisation uses (the
    response surface, or the adaptive stage), None before it."""
    from calibrate.stages import STAGES

    for name, mod in STAGES.items():
        if getattr(mod, "DECIDES_REACHABILITY", False) and out.reachability.get(name):
            return out.reachability[name]
    return None


def latest_reachability(out):
    """The reachability of the last stage (in running order) that reported one."""
    from calibrate.stages import STAGES

    found = [out.reachability[n] for n in STAGES if out.reachability.get(n)]
    return found[-1] if found else None


def chosen_parameters(study, out) -> dict[str, dict]:
    """name -> {value, unit, maps_to}: the verified point (the compromise, or the
    verification's given params), in the units typed."""
    point = {}
    if out.verified_points:
        point = dict(out.verified_points[0])
    elif study.stages.verification is not None and study.stages.verification.params:
        point = dict(study.stages.verification.params)
    res = {}
    for name, v in point.items():
        p = study.parameter(name)
        res[p.name] = {"value": float(v), "unit": p.unit, "maps_to": p.maps_to,
                       "symbol": p.symbol}
    return res


def verdict(study, out) -> tuple[bool | None, str]:
    """(verified, one sentence) of a study outcome: what the report and the console open with."""
    chosen = chosen_parameters(study, out)
    point = ", ".join(f"{n} = {c['value']:.4g}" + ("" if c["unit"] == "-" else f" {c['unit']}")
                      for n, c in chosen.items())
    if out.stopped:
        return False, f"Not calibrated: the study stopped before verification: {out.stopped}."
    if not out.verification:
        if chosen:
            return None, (f"Not verified: no verification stage ran; the optimization chose "
                          f"{point}.")
        return None, "Not verified: no verification stage ran."
    v = out.verification[0]
    rounds = len(out.verification_rounds)
    turn = (f" (the point chosen again after {rounds - 1} that did not verify; see the "
            "verification section)") if rounds > 1 else ""
    if v.passed:
        return True, (f"Calibrated and verified: at {point or 'the given point'} every response "
                      f"is within {v.tolerance_pct:g} % of the lab and not significantly "
                      f"different from it (p > {v.alpha:g}){turn}.")
    bad = [f"{name} {r['verdict']} ({r['rel_error_pct']:.1f} % off, p = {r['p']:.3g})"
           for name, r in v.table.iterrows() if not r["passed"]]
    why = ""
    reach = final_reachability(out)
    if reach is not None and not reach.all:
        missing = [r for r, t in reach.targets.items() if not t.reachable]
        why = (" The fitted models said so before verification: "
               + (f"{', '.join(missing)} cannot reach the lab value in the bounds."
                  if missing else "the targets cannot be met together in the bounds."))
    return False, (f"Not calibrated: at {point or 'the given point'}{turn} the DEM re-runs do "
                   f"not match the lab: {'; '.join(bad)}.{why}")


def next_steps(study, out) -> list[str]:
    """What to try next, from what the outcome shows (empty when it verified)."""
    ok, _ = verdict(study, out)
    if ok:
        return []
    tips = []
    reach = final_reachability(out)
    if reach is not None and not reach.all:
        tips.append("The surrogate cannot meet the targets inside the bounds: " + reach.summary()
                    + ". Widen the ranges of the parameters that move the missing response, add "
                      "one that does, or check that the device can produce the lab's values.")
    if any("predicted R^2" in w or "not significant" in w for w in out.warnings):
        tips.append("A surrogate does not fit its runs (see the warnings): add replicates or "
                    "centre points, narrow the ranges, or use the Gaussian process.")
    if any("outside the design" in w or "on a bound" in w for w in out.warnings):
        tips.append("The chosen point lies outside the design or on a bound: move the design's "
                    "ranges there and run the response surface again.")
    if out.verification and not tips:
        v = out.verification[0]
        if any(not r["within_tolerance"] and r["not_rejected"] for _, r in v.table.iterrows()):
            tips.append("The replicates scatter too much to tell: add verification replicates "
                        "or reduce the run-to-run spread of the lab test (larger device, more "
                        "seeds).")
        else:
            tips.append("The surrogate's prediction at the chosen point and the DEM re-runs "
                        "disagree: add the verification runs to the design and fit again, or "
                        "refine the design around the chosen point.")
    return tips


def summary_document(study, out, build: dict | None = None) -> dict:
    """The content of ``summary.json``."""
    from calibrate.verify import pass_rule

    ok, sentence = verdict(study, out)
    doc = {"study": study.name, "study_file": str(study.path), "master_seed": int(study.seed),
           "output": str(study.output), "verified": ok, "verdict": sentence,
           "next_steps": next_steps(study, out),
           "chosen": chosen_parameters(study, out), "verification": [], "pass_rule": None}
    if out.verification:
        v = out.verification[0]
        doc["verification"] = v.rows()
        doc["pass_rule"] = pass_rule(v.tolerance_pct, v.alpha, v.test)
        if out.verification_rounds:
            doc["verification_rounds"] = [
                {"stage": r["stage"], "point": _clean(r["point"]), "passed": r["result"].passed,
                 "rows": r["result"].rows()} for r in out.verification_rounds]
        if len(out.verification) > 1:
            doc["more_points"] = [{"point": _clean(out.verified_points[k]) if k < len(out.verified_points) else None,
                                   "passed": x.passed, "rows": x.rows()}
                                  for k, x in enumerate(out.verification[1:], start=1)]
    reach = final_reachability(out) or latest_reachability(out)
    doc["reachable"] = reach.flags if reach is not None else None
    doc["reachability"] = {st: r.to_json() for st, r in out.reachability.items()}
    doc["runs"] = {st: int(len(df)) for st, df in out.tables.items()}
    doc["failed_runs"] = {st: len(f) for st, f in out.failures.items()}
    doc["seconds"] = {st: round(float(s), 3) for st, s in out.timings.items()}
    # a study resumed over several invocations: what every invocation took, stage by stage
    # (the store's ledger; "seconds" is this invocation's)
    doc["seconds_all_invocations"] = {
        st: round(float(out.timings_all.get(st, (s, 1))[0]), 3) for st, s in out.timings.items()}
    doc["invocations"] = max([n for _, n in out.timings_all.values()] or [1])
    doc["warnings"] = list(out.warnings) + [f"{st}: {w}" for st, r in out.reachability.items()
                                            for w in r.warnings]
    doc["stopped"] = out.stopped
    if out.optimization is not None:
        # the compromise's rule, and whether the minimax compared the objectives' own values
        # (they share a unit) or their normalised ones
        doc["compromise"] = {"rule": out.optimization.rule,
                             "compared": out.optimization.compromise_scale}
    if build is not None:
        doc["build"] = build
    return _clean(doc)


def _yaml_value(value: float, unit: str):
    return float(f"{value:.6g}") if unit == "-" else f"{value:.6g} {unit}"


def calibrated_yaml(study, out) -> str:
    """A ``fixed:`` block of the calibrated parameters (and the study's own fixed ones)."""
    import yaml

    ok, sentence = verdict(study, out)
    chosen = chosen_parameters(study, out)
    fixed = {}
    notes = []
    for name, c in chosen.items():
        if c["maps_to"]:
            fixed[c["maps_to"]] = _yaml_value(c["value"], c["unit"])
            notes.append(f"#   {c['maps_to']}: parameter {name} ({c['symbol']})")
    if chosen:
        # a parameter that no stage varied ran at its hold value in every run, the verified
        # ones included: the block must carry it, or a study pasting it takes the test's default
        for p in study.parameters:
            if p.maps_to and p.name not in chosen:
                fixed[p.maps_to] = _yaml_value(p.hold, p.unit)
                notes.append(f"#   {p.maps_to}: parameter {p.name} ({p.symbol}), held at {p.hold:g} in every run")
    for lab, f in study.fixed.items():
        typed = f.typed
        v = _clean(float(typed)) if _is_number(typed) else typed
        fixed.setdefault(lab, v)
    head = [f"# Calibrated parameters of study {study.name!r} ({study.path}), master seed "
            f"{study.seed}.", "# " + sentence, "# Paste the block into another study's file "
            "(lab-test parameter names; units as the study typed them)."] + notes
    body = yaml.safe_dump({"fixed": fixed}, sort_keys=False, default_flow_style=False)
    return "\n".join(head) + "\n" + body


def _is_number(text) -> bool:
    try:
        float(text)
        return True
    except (TypeError, ValueError):
        return False


def write_summary(study, out, build: dict | None = None) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``calibrated.yaml`` into the study's output folder."""
    folder = Path(study.output)
    folder.mkdir(parents=True, exist_ok=True)
    s_path, y_path = folder / "summary.json", folder / "calibrated.yaml"
    tmp = s_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary_document(study, out, build), indent=1, allow_nan=False) + "\n")
    tmp.replace(s_path)
    y_path.write_text(calibrated_yaml(study, out))
    return s_path, y_path
