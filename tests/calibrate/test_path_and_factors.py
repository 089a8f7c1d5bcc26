"""The screening's hand-over at its edges: a steepest-ascent path that walks out of a
parameter's physical range stops at its last step inside; a screening that finds fewer
significant factors than the response-surface design needs passes on the next largest
effects (the drop study, DEM runs)."""
import json
from pathlib import Path
from types import SimpleNamespace

import yaml

from calibrate.analysis import analyze_table
from calibrate.cli import main
from calibrate.design import plackett_burman
from calibrate.stages.response_surface import _enough_factors
from calibrate.study import load_study
from tests.calibrate.test_pipeline import full_study


def every_stage(tmp_path, steps, key_step) -> Path:
    """test_pipeline's drop study with every stage, its path ``steps`` long, ``key_step``
    coded units a step, a face-centred composite and short optimisation and verification."""
    path = full_study(tmp_path / "s.yaml", tmp_path / "out", runner={"workers": 1})
    doc = yaml.safe_load(path.read_text())
    st = doc["stages"]
    st["steepest_ascent"].update(steps=steps, key_step=key_step)
    st["response_surface"].update(alpha="face", center=2)
    st["optimization"].update(population=20, generations=20)
    st["verification"]["replicates"] = 2
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_a_path_that_leaves_the_physical_range_stops_inside_it(tmp_path):
    # the path goes down e_sw from the centre 0.475 (the lab's 0.46 lies below) one coded
    # unit (0.125) a step: 0.475, 0.35, 0.225, 0.1, then -0.025, below what a restitution takes
    path = every_stage(tmp_path, steps=7, key_step=1.0)
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    out = tmp_path / "out"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["runs"]["steepest_ascent"] == 4
    md = (out / "report.md").read_text()
    assert "the path stops after 4 of 7 steps: step 5 sets e_sw = -0.025" in md
    assert summ["verification"], "the study goes on to verify"


def test_one_significant_factor_is_joined_by_the_next_largest_effect(tmp_path):
    # a screening table built so that only A is significant, C's effect larger than B's
    study = load_study(every_stage(tmp_path, steps=3, key_step=0.5))
    design = plackett_burman({"e_sw": (0.35, 0.6), "mu_sw": (0.4, 0.6), "mur_sw": (0.1, 0.3)}, runs=12)
    noise = [0.01, -0.012, 0.004, 0.009, -0.006, -0.011, 0.013, -0.002, 0.007, -0.009, 0.001, -0.004]
    design["restitution"] = 0.47 + 0.1 * design["e_sw_coded"] + noise   # mur_sw: p 0.125
    res, _ = analyze_table(design, ["e_sw", "mu_sw", "mur_sw"], ["restitution"], model="linear")
    eff = res["restitution"]["effects"]
    assert eff["e_sw"]["p"] < 0.05 and eff["mu_sw"]["p"] > 0.05 and eff["mur_sw"]["p"] > 0.05
    assert abs(eff["mur_sw"]["effect"]) > abs(eff["mu_sw"]["effect"])
    out = SimpleNamespace(analysis={"screening": res}, notes=[])
    ctx = SimpleNamespace(study=study, out=out, prog=SimpleNamespace(message=lambda m: None))
    ccd = SimpleNamespace(design="ccd")
    assert _enough_factors(ctx, ccd, ["e_sw"]) == ["e_sw", "mur_sw"]
    assert "the next largest screening effect(s) join: mur_sw" in out.notes[0]
    assert _enough_factors(ctx, SimpleNamespace(design="bbd"), ["e_sw"]) == ["e_sw", "mu_sw", "mur_sw"]
    assert _enough_factors(ctx, ccd, ["e_sw", "mu_sw"]) == ["e_sw", "mu_sw"]   # enough already
