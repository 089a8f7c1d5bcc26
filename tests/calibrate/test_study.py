"""Study files: loading into dataclasses, units, every kind of error, designs, runs, seeds,
and ``calibrate check``."""
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from calibrate.cli import main as cli_main
from calibrate.errors import UserError
from calibrate.study import (
    StudyError,
    derive_seed,
    expand_runs,
    load_stage_data,
    load_study,
    run_key,
    stage_design,
    summarize,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "drop_restitution.yaml"
STUDY_A_BBD = ROOT / "studies" / "data" / "studyA_bbd_angle.csv"


def base():
    return yaml.safe_load(EXAMPLE.read_text())


def write(tmp_path, doc, name="study.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def load(tmp_path, doc):
    return load_study(write(tmp_path, doc))


def set_path(doc, path, value):
    """doc['a']['b'][0]['c'] = value for path 'a.b[0].c' (value DELETE removes it)."""
    keys = []
    for part in path.split("."):
        while "[" in part:
            head, rest = part.split("[", 1)
            if head:
                keys.append(head)
            idx, part = rest.split("]", 1)
            keys.append(int(idx))
        if part:
            keys.append(part)
    node = doc
    for k in keys[:-1]:
        if isinstance(k, str) and k not in node:
            node[k] = {}
        node = node[k]
    if value is DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


DELETE = object()


# ------------------------------------------------------------------------------ the example


def test_example_loads_into_si_dataclasses():
    s = load_study(EXAMPLE)
    assert s.seed == 20240501
    assert s.material.length == pytest.approx(9.32e-3)
    assert s.material.volume.mean == pytest.approx(75.13e-9)
    assert s.material.volume.sd == pytest.approx(9.56e-9)
    assert s.material.shear_modulus == pytest.approx(13.2e6)
    assert s.material.dem_density == 954       # the drop takes the measured density (dem/labtests/sources.py)
    assert s.walls["steel"].shear_modulus == pytest.approx(7.9e10)
    assert s.labtest.name == "drop" and s.labtest.wall == "steel"
    assert s.responses == ("restitution",)
    m = s.measurements["restitution"]
    assert (m.mean, m.sd, m.n) == (0.46, 0.037, 10)
    assert [p.maps_to for p in s.parameters] == ["restitution_seed_wall", "friction_seed_wall"]
    assert s.parameters[0].hold == pytest.approx(0.475)
    assert s.fixed["rolling_friction_seed_wall"].value == 0.21
    assert s.stages.enabled() == ["response_surface", "surrogate", "optimization", "verification"]
    rs = s.stages.response_surface
    assert (rs.design, rs.factors, rs.alpha, rs.center) == ("ccd", ("e_sw", "mu_sw"), "rotatable", 5)
    assert s.stages.optimization.objectives[0].target == 0.46      # from the measurement
    assert s.stages.verification.responses == ("restitution",)
    ref = s.labtest_ref()
    assert ref.settings == {"drop_height_mm": 150, "release_height_sd_mm": 1.0,
                            "time_step_fraction": 0.02}
    # the material reaches the lab test: only what the drop test takes
    assert set(ref.context) == {"seed_length", "seed_width", "seed_thickness", "wall_density",
                                "wall_shear_modulus", "wall_poisson"}
    test = ref.build()
    assert test.drop_height == pytest.approx(0.15) and test.release_height_sd == pytest.approx(1e-3)
    assert test.seed_length == pytest.approx(9.32e-3)


def test_fidelity_is_a_preset_name_or_a_dict_for_the_drop_test(tmp_path):
    """`fidelity: full` means the same preset in every lab test, the drop test's too."""
    doc = base()
    doc["fidelity"] = "full"
    test = load(tmp_path, doc).labtest_ref().build()
    assert test.fidelity == "full" and test.time_step_fraction == pytest.approx(0.02)
    doc["fidelity"] = "reduced"       # the drop has nothing to reduce: the same settings
    reduced = load(tmp_path, doc).labtest_ref().build()
    assert reduced.fidelity == "reduced" and reduced.settings == test.settings
    doc["fidelity"] = {"time_step_fraction": 0.01}
    assert load(tmp_path, doc).labtest_ref().build().time_step_fraction == pytest.approx(0.01)


def test_units_convert_to_si(tmp_path):
    doc = base()
    doc["material"].pop("shear_modulus_mpa")
    doc["parameters"].append({"name": "G", "maps_to": "seed_shear_modulus", "unit": "MPa",
                              "low": 5, "high": 14})
    doc["fixed"]["seed_poisson"] = 0.3
    doc["material"].pop("poisson")
    s = load(tmp_path, doc)
    g = s.parameter("G")
    assert (g.low, g.high, g.unit) == (5, 14, "MPa")
    params = s.lab_params({"G": 9.0})
    assert params["seed_shear_modulus"] == pytest.approx(9.0e6)
    assert params["seed_poisson"] == 0.3
    doc["fixed"]["seed_shear_modulus"] = "0.0132 GPa"
    doc["parameters"].pop()
    s = load(tmp_path, doc)
    assert s.fixed["seed_shear_modulus"].value == pytest.approx(13.2e6)
    doc["fixed"]["seed_shear_modulus"] = {"value": 13200, "unit": "kPa"}
    assert load(tmp_path, doc).fixed["seed_shear_modulus"].value == pytest.approx(13.2e6)


def test_lab_style_material_mappings_are_read_as_their_mean(tmp_path):
    """``calibrate lab`` writes {mean, sd, n}: a study takes them as they are."""
    doc = base()
    doc["material"]["length_mm"] = {"mean": 9.32, "sd": 0.45, "n": 100}
    doc["material"]["shear_modulus_mpa"] = {"mean": 13.2, "sd": 1.1, "n": 20, "ci95": [12.7, 13.7]}
    s = load(tmp_path, doc)
    assert s.material.length == pytest.approx(9.32e-3)
    assert s.material.shear_modulus == pytest.approx(13.2e6)


# ------------------------------------------------------------------------------ errors

CASES = [
    # (path, value, key named in the message, words the message must hold)
    ("seeed", 1, "seeed", ["unknown key", "did you mean 'seed'", "allowed: keys"]),
    ("seed", DELETE, "", ["missing key 'seed'", "required keys"]),
    ("seed", -3, "seed", ["out of range", "whole number >= 0"]),
    ("seed", "abc", "seed", ["not a whole number"]),
    ("replicates", 0, "replicates", ["out of range", "[1, 1000]"]),
    ("replicates", 1.5, "replicates", ["not a whole number"]),
    ("on_failure", "ignore", "on_failure", ["'ignore' is not allowed", "continue, stop"]),
    ("runner.workers", 0, "runner.workers", ["out of range"]),
    ("runner.scheduler", "tcp://h:1", "runner", ["not both", "workers: N | scheduler: ADDRESS"]),
    ("material.shear_modulus_mpa", DELETE, None, None),      # placeholder, replaced below
    ("material.shear_modulus_gpa", 0.0132, "material.shear_modulus_gpa",
     ["shear modulus is typed in mpa", "allowed: keys"]),
    ("material.poisson", 0.5, "material.poisson", ["out of range", "[0, 0.5)"]),
    ("material.width_mm", 12.0, "material.length_mm", ["longest axis"]),
    ("material.volume_mm3.truncate_sd", 9, "material.volume_mm3.truncate_sd", ["non-positive volumes"]),
    ("walls.steel.poisson", DELETE, "walls.steel", ["missing key 'poisson'"]),
    ("labtest.name", "drip", "labtest.name", ["did you mean 'drop'", "drop"]),
    ("labtest.wall", "glass", "labtest.wall", ["'glass' is not allowed", "steel"]),
    ("labtest.responses", ["restitution", "bounce"], "labtest.responses[1]",
     ["not one of the responses", "restitution, rebound_height_mm"]),
    ("labtest.settings.drop_height_mm", -5, "labtest.settings.drop_height_mm",
     ["drop_height = -0.005 is outside the allowed range (0, inf) m"]),
    ("labtest.settings.height", 0.1, "labtest.settings.height",
     ["has no setting 'height'", "drop_height (default 0.15)"]),
    ("labtest.settings.drop_height", 0.1, "labtest.settings.drop_height",
     ["set the same setting", "one of them"]),
    # the drop test has one preset: a name it does not have is refused with the ones it has
    ("fidelity", "coarse", "fidelity.fidelity", ["fidelity = 'coarse' is not one of: 'full', 'reduced'"]),
    ("fidelity.time_step_fraction", 3, "fidelity.time_step_fraction", ["(0, 1]"]),
    ("measurements.angle", {"mean": 1, "sd": 0, "n": 2}, "measurements.angle",
     ["unknown key 'angle'", "keys restitution"]),
    ("measurements.restitution.n", 0, "measurements.restitution.n", ["out of range"]),
    ("measurements.restitution.sd", DELETE, "measurements.restitution", ["missing key 'sd'"]),
    ("measurements.restitution.unit", "deg", "measurements.restitution.unit", ["allowed: -"]),
    ("parameters[0].unit", "mm", "parameters[0].unit", ["'mm' is not allowed", "allowed: -"]),
    ("parameters[0].low", 0.0, "parameters[0].low", ["out of range", "(0, 1]"]),
    ("parameters[0].high", 1.2, "parameters[0].high", ["out of range", "(0, 1]"]),
    ("parameters[0].high", 0.2, "parameters[0].high", ["must exceed low"]),
    ("parameters[0].maps_to", DELETE, "parameters[0]", ["missing key 'maps_to'"]),
    ("parameters[0].maps_to", "bond_radius", "parameters[0].maps_to",
     ["'bond_radius' is not allowed", "restitution_seed_wall"]),
    ("parameters[1].maps_to", "restitution_seed_wall", "parameters[1].maps_to",
     ["already calibrated by parameters[0]"]),
    ("parameters[1].name", "e_sw", "parameters[1].name", ["already used"]),
    ("parameters[0].name", "restitution", "parameters[0].name", ["also a response"]),
    ("parameters[0].name", "3x", "parameters[0].name", ["not a usable column name"]),
    ("parameters[0].hold", 0.9, "parameters[0].hold", ["out of range", "[0.35, 0.6]"]),
    ("parameters[0].colour", "red", "parameters[0].colour", ["unknown key", "maps_to"]),
    ("fixed.friction_seed_wall", 0.3, "fixed.friction_seed_wall", ["calibrated by parameters[1]"]),
    ("fixed.restitution_seed_seed", 0.3, "fixed.restitution_seed_seed",
     ["unknown key", "rolling_friction_seed_wall"]),
    ("fixed.seed_density", "1000 kg/m^3", "fixed.seed_density", ["already given by material.density_kg_m3"]),
    ("fixed.rolling_friction_seed_wall", -0.1, "fixed.rolling_friction_seed_wall", [">= 0"]),
    ("stages.response_surface.alpha", "wide", "stages.response_surface.alpha",
     ["'wide' is not allowed", "rotatable, face, inscribed"]),
    ("stages.response_surface.alpha", -1, "stages.response_surface.alpha", ["(0, 10]"]),
    ("stages.response_surface.design", "bbd", "stages.response_surface.factors",
     ["bbd design needs at least 3 factors"]),
    ("stages.response_surface.design", "lhs", "stages.response_surface.design", ["bbd, ccd"]),
    ("stages.response_surface.factors", ["e_sw", "nu"], "stages.response_surface.factors[1]",
     ["not one of the parameters", "e_sw, mu_sw"]),
    ("stages.response_surface.factors", "significant", "stages.response_surface.factors",
     ["needs the screening stage"]),
    ("stages.response_surface.center", -1, "stages.response_surface.center", ["out of range"]),
    ("stages.response_surface.ranges", {"e_sw": [0.5, 0.4]}, "stages.response_surface.ranges.e_sw",
     ["must exceed low"]),
    ("stages.response_surface.data", "nowhere.csv", "stages.response_surface.data",
     ["nowhere.csv not found"]),
    ("stages.screening", {"runs": 16}, "stages.screening.runs", ["12, 20, 24"]),
    ("stages.screening", {"runs": 12, "dummies": 3}, "stages.screening.dummies",
     ["leaves 9", "allowed: 9"]),
    ("stages.steepest_ascent", {"steps": 5}, "stages.steepest_ascent",
     ["missing key 'direction'"]),
    ("stages.steepest_ascent", {"direction": {"e_sw": 0.0}}, "stages.steepest_ascent.direction",
     ["every step is zero"]),
    ("parameters[1].low", 0.01, "stages.response_surface.alpha",
     ["design row 7 sets mu_sw = -0.112193", "outside the range of friction_seed_wall >= 0",
      "alpha: face or inscribed"]),
    ("stages.steepest_ascent", {"direction": {"e_sw": 0.2}, "steps": 5},
     "stages.steepest_ascent.steps", ["design row 4 sets e_sw = 1.075", "(0, 1]"]),
    ("stages.surrogate.kind", "kriging", "stages.surrogate.kind", ["quadratic, gp"]),
    ("stages.optimization.objectives[0].kind", "match", "stages.optimization.objectives[0].kind",
     ["relative_error, minimize, maximize"]),
    ("stages.optimization.objectives[0]", {"response": "restitution", "kind": "minimize", "target": 1},
     "stages.optimization.objectives[0].target", ["has no target"]),
    ("stages.optimization.population", 2, "stages.optimization.population", ["out of range"]),
    ("stages.optimization.compromise", "weights", "stages.optimization", ["missing key 'weights'"]),
    ("stages.optimisation", {}, "stages.optimisation", ["did you mean 'optimization'"]),
    ("stages.verification.replicates", 1, "stages.verification.replicates", ["out of range"]),
    ("stages.verification.test", "z", "stages.verification.test", ["welch, one_sample"]),
    ("stages.verification.alpha", 1.0, "stages.verification.alpha", ["(0, 1)"]),
]
CASES = [c for c in CASES if c[2] is not None]


@pytest.mark.parametrize("path, value, key, words", CASES, ids=[c[0] for c in CASES])
def test_each_error_names_file_key_and_allowed(tmp_path, path, value, key, words):
    doc = set_path(base(), path, value)
    f = write(tmp_path, doc)
    with pytest.raises(StudyError) as info:
        load_study(f)
    err = info.value
    msg = str(err)
    assert isinstance(err, UserError)
    assert msg.startswith(f"file {f}")
    assert err.key == key, msg
    if key:
        assert f"key {key}:" in msg
    for w in words:
        assert w in msg, msg
    assert err.allowed or "allowed" in msg, msg
    assert "\n" not in msg and "Traceback" not in msg


def test_error_names_the_line(tmp_path):
    text = EXAMPLE.read_text().replace("alpha: rotatable", "alpha: wide")
    f = tmp_path / "s.yaml"
    f.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "alpha: wide" in t)
    with pytest.raises(StudyError, match=rf"line {line}, key stages.response_surface.alpha"):
        load_study(f)


def test_duplicate_key_and_bad_yaml(tmp_path):
    f = tmp_path / "dup.yaml"
    f.write_text(EXAMPLE.read_text() + "\nseed: 3\n")
    with pytest.raises(StudyError, match=r"key seed: given twice \(lines \d+ and \d+\)"):
        load_study(f)
    f.write_text("seed: 1\nmaterial: [unclosed\n")
    with pytest.raises(StudyError, match=r"line \d+: not valid YAML"):
        load_study(f)
    f.write_text("")
    with pytest.raises(StudyError, match="empty"):
        load_study(f)
    f.write_text("- just\n- a list\n")
    with pytest.raises(StudyError, match="expected a mapping of study keys"):
        load_study(f)
    with pytest.raises(StudyError, match="not found"):
        load_study(tmp_path / "missing.yaml")
    f.write_text("seed: 2001-02-30\n")          # PyYAML's date constructor raises ValueError
    with pytest.raises(StudyError, match="not valid YAML"):
        load_study(f)


def test_dimensional_fixed_parameter_needs_a_unit(tmp_path):
    doc = base()
    doc["material"].pop("shear_modulus_mpa")
    doc["fixed"]["seed_shear_modulus"] = 13.2e6
    with pytest.raises(StudyError, match=r"key fixed.seed_shear_modulus: seed_shear_modulus is in "
                                         r"Pa: give the unit.*allowed: Pa, kPa, MPa, GPa"):
        load(tmp_path, doc)
    doc["fixed"]["seed_shear_modulus"] = "13.2 mm"
    with pytest.raises(StudyError, match="unit 'mm' does not suit seed_shear_modulus"):
        load(tmp_path, doc)


def test_a_parameter_in_mpa_must_say_so(tmp_path):
    doc = base()
    doc["parameters"].append({"name": "G", "maps_to": "seed_shear_modulus", "low": 5, "high": 14})
    with pytest.raises(StudyError, match=r"parameters\[2\]: missing key 'unit'.*allowed: Pa, kPa, MPa"):
        load(tmp_path, doc)
    doc["parameters"][-1]["unit"] = "deg"
    with pytest.raises(StudyError, match=r"parameters\[2\].unit: 'deg' is not allowed"):
        load(tmp_path, doc)


def test_stages_need_what_they_build_on(tmp_path):
    doc = base()
    doc["stages"]["response_surface"] = {"skip": True}
    with pytest.raises(StudyError, match="key stages.surrogate: a surrogate is fitted to the "
                                         "response-surface runs"):
        load(tmp_path, doc)
    doc = base()
    doc["stages"]["optimization"] = {"skip": True}
    with pytest.raises(StudyError, match="key stages.verification: nothing to verify"):
        load(tmp_path, doc)
    doc["stages"]["verification"]["params"] = {"e_sw": 0.46}
    assert load(tmp_path, doc).stages.verification.params == {"e_sw": 0.46}


# ------------------------------------------------------------------------------ data-only study


def studyA_doc(tmp_path):
    return {
        "name": "Study A stacking angle from the published table",
        "seed": 1,
        "labtest": {"responses": ["angle"]},
        "measurements": {"angle": {"mean": 24.92, "sd": 0.5, "n": 5}},
        "parameters": [
            {"name": "A", "maps_to": "restitution_seed_seed", "low": 0.2, "high": 0.3},
            {"name": "B", "maps_to": "friction_seed_seed", "low": 0.3, "high": 0.4},
            {"name": "F", "maps_to": "bond_normal_strength", "unit": "Pa", "low": 4e6, "high": 6e6},
        ],
        "stages": {"response_surface": {"design": "bbd", "factors": ["A", "B", "F"],
                                        "data": str(STUDY_A_BBD)},
                   "surrogate": {"kind": "quadratic"},
                   "optimization": {"objectives": [{"response": "angle"}],
                                    "bounds": {"A": [0.2, 0.25], "B": [0.35, 0.4]}}},
    }


def test_data_only_study(tmp_path):
    s = load(tmp_path, studyA_doc(tmp_path))
    assert s.labtest.name is None and not s.runs_dem
    df = load_stage_data(s, "response_surface")
    assert list(df.columns) == ["run_id", "A", "B", "F", "angle"]
    assert len(df) == 15 and df["angle"].iloc[0] == 23.64
    assert s.stages.optimization.bounds == {"A": (0.2, 0.25), "B": (0.35, 0.4)}
    assert any("responses from" in line for line in summarize(s))


def test_data_file_problems_name_the_column(tmp_path):
    doc = studyA_doc(tmp_path)
    doc["labtest"]["responses"] = ["stacking_angle"]
    doc["measurements"] = {"stacking_angle": {"mean": 24.92, "sd": 0.5, "n": 5}}
    doc["stages"]["optimization"]["objectives"] = [{"response": "stacking_angle"}]
    with pytest.raises(StudyError, match=r"key stages.response_surface.data: data file .* has no "
                                         r"response column 'stacking_angle'; "
                                         r"allowed: columns run, A, B, F, angle"):
        load(tmp_path, doc)
    doc["stages"]["response_surface"]["data"] = {"file": str(STUDY_A_BBD),
                                                 "columns": {"angle": "stacking_angle"}}
    s = load(tmp_path, doc)
    assert "stacking_angle" in load_stage_data(s, "response_surface").columns
    bad = tmp_path / "bad.csv"
    bad.write_text("A,B,F,angle\n0.2,0.3,4e6,twenty\n")
    doc["stages"]["response_surface"]["data"] = {"file": "bad.csv", "columns": {"angle": "stacking_angle"}}
    with pytest.raises(StudyError, match=r"column 'stacking_angle': data row 1 is 'twenty', not a number"):
        load(tmp_path, doc)


def test_dem_stage_without_a_lab_test_is_refused(tmp_path):
    doc = studyA_doc(tmp_path)
    del doc["stages"]["response_surface"]["data"]
    with pytest.raises(StudyError, match="key stages.response_surface: this stage runs the lab test, "
                                         "and no lab test is named"):
        load(tmp_path, doc)


# ------------------------------------------------------------------------------ designs and runs


def test_response_surface_runs(tmp_path):
    s = load_study(EXAMPLE)
    d = stage_design(s, "response_surface")
    assert len(d) == 13                                  # 4 factorial + 4 axial + 5 centre
    assert list(d.columns) == ["run_id", "e_sw", "mu_sw", "e_sw_coded", "mu_sw_coded"]
    assert d["e_sw"].max() == pytest.approx(0.475 + 0.125 * math.sqrt(2))
    specs = expand_runs(s, "response_surface", d, replicates=2)
    assert len(specs) == 26
    assert len({sp.key for sp in specs}) == 26 and len({sp.seed for sp in specs}) == 26
    sp = specs[2]                                        # row 1, replicate 0
    assert (sp.row, sp.replicate) == (1, 0)
    assert sp.params["restitution_seed_wall"] == d["e_sw"][1]
    assert sp.params["rolling_friction_seed_wall"] == 0.21
    assert sp.params["seed_density"] == 954.0 and sp.params["seed_shear_modulus"] == pytest.approx(13.2e6)
    assert sp.factors == {"e_sw": d["e_sw"][1], "mu_sw": d["mu_sw"][1]}
    assert sp.responses == ("restitution",)
    # deterministic: the same study gives the same runs
    again = expand_runs(load_study(EXAMPLE), "response_surface", d, replicates=2)
    assert [(a.key, a.seed) for a in again] == [(b.key, b.seed) for b in specs]
    # replicates added later keep the seeds and keys of the first ones
    one = expand_runs(s, "response_surface", d, replicates=1)
    assert [x.key for x in one] == [x.key for x in specs if x.replicate == 0]


def test_seed_and_key_derivation():
    a = derive_seed(7, "response_surface", 3, 1)
    assert a == derive_seed(7, "response_surface", 3, 1)
    assert 0 <= a < 2 ** 63
    others = {derive_seed(8, "response_surface", 3, 1), derive_seed(7, "screening", 3, 1),
              derive_seed(7, "response_surface", 4, 1), derive_seed(7, "response_surface", 3, 0)}
    assert a not in others and len(others) == 4
    p = {"x": 0.1, "y": 2.0}
    k = run_key("s", p, 0, a)
    assert k == run_key("s", dict(reversed(list(p.items()))), 0, a)
    assert k != run_key("s", {"x": 0.1 + 1e-16, "y": 2.0}, 0, a)   # exact floats
    assert k != run_key("t", p, 0, a) and k != run_key("s", p, 1, a) and k != run_key("s", p, 0, a + 1)


def test_screening_and_steepest_ascent_designs(tmp_path):
    doc = base()
    doc["parameters"].append({"name": "mur", "maps_to": "rolling_friction_seed_wall",
                              "low": 0.1, "high": 0.3})
    del doc["fixed"]["rolling_friction_seed_wall"]
    doc["stages"]["screening"] = {"runs": 12}
    doc["stages"]["steepest_ascent"] = {"steps": 4}
    doc["stages"]["response_surface"] = {"design": "bbd", "factors": "significant"}
    s = load(tmp_path, doc)
    assert s.stages.screening.dummies == 8
    pb = stage_design(s, "screening")
    assert pb.shape[0] == 12 and sum(c.startswith("dummy") for c in pb.columns) == 8
    assert set(pb["e_sw"]) == {0.35, 0.6}
    with pytest.raises(UserError, match="coefficients"):
        stage_design(s, "steepest_ascent", factors=["e_sw", "mu_sw"])
    path = stage_design(s, "steepest_ascent", factors=["e_sw", "mu_sw"],
                        coefficients={"e_sw": 0.1, "mu_sw": 0.01}, ascent=False)
    assert len(path) == 4 and path["e_sw"].iloc[1] < path["e_sw"].iloc[0]
    assert (path["mur"] == 0.2).all()                     # not a factor: held mid-range
    with pytest.raises(UserError, match="factors"):
        stage_design(s, "response_surface")
    bbd = stage_design(s, "response_surface", factors=["e_sw", "mu_sw", "mur"],
                       ranges={"e_sw": (0.4, 0.5)})
    assert len(bbd) == 15 and bbd["e_sw"].min() == 0.4
    # a given direction, from a given start
    doc["stages"]["steepest_ascent"] = {"steps": 3, "direction": {"e_sw": 0.05}, "start": {"e_sw": 0.3}}
    s = load(tmp_path, doc)
    path = stage_design(s, "steepest_ascent")
    assert list(path["e_sw"]) == pytest.approx([0.3, 0.35, 0.4])


def test_verification_runs_have_new_seeds():
    s = load_study(EXAMPLE)
    rs = expand_runs(s, "response_surface", stage_design(s, "response_surface"))
    d = stage_design(s, "verification", points=[{"e_sw": 0.46, "mu_sw": 0.5}])
    specs = expand_runs(s, "verification", d)
    assert len(specs) == 5 and {x.seed for x in specs}.isdisjoint({x.seed for x in rs})
    assert all(x.params["restitution_seed_wall"] == 0.46 for x in specs)


# ------------------------------------------------------------------------------ calibrate check


def test_check_command_good_and_bad(tmp_path, capsys):
    assert cli_main(["check", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "stage response_surface: ccd on e_sw, mu_sw" in out and "13 runs" in out
    assert out.strip().endswith("OK")
    assert cli_main(["check", "--json", str(EXAMPLE)]) == 0
    import json
    data = json.loads(capsys.readouterr().out)
    assert data["material"]["shear_modulus"] == pytest.approx(13.2e6)
    bad = write(tmp_path, set_path(base(), "stages.response_surface.alpha", "wide"))
    assert cli_main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"calibrate check: error: file {bad}, line ")
    assert "key stages.response_surface.alpha" in err and "allowed: rotatable, face, inscribed" in err


def test_check_command_in_a_fresh_process(tmp_path):
    """As a user runs it: one line, exit status 2, no traceback."""
    bad = write(tmp_path, set_path(base(), "parameters[0].unit", "MPa"))
    exe = Path(sys.executable).with_name("calibrate")
    r = subprocess.run([str(exe), "check", str(bad)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "key parameters[0].unit: 'MPa' is not allowed; allowed: -" in r.stderr
