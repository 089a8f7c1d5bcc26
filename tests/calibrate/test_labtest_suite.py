"""Studies with several lab tests (``labtests:``): reading and its errors, one run making
every test with the same parameters and seed, and a study end to end on two real tests."""
import json
from pathlib import Path

import pytest
import yaml

from calibrate.cli import main
from calibrate.labtests import LabTestRef, LabTestSuite, LabTestSuiteRef
from calibrate.study import StudyError, load_study

ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = ROOT / "studies" / "quickstart.yaml"

# a cylinder lift of 10 g of one-sphere seeds, ten times softer: about a second a run
TINY_LIFT = {"seed_mass_g": 10, "n_spheres": 1, "shear_modulus_scale": 0.1,
             "time_step_fraction": 0.25, "pile_time_cap": 0.6, "threads": 1}


def two_test_doc(output: Path) -> dict:
    """The quickstart with the tiny cylinder lift and a short optimisation."""
    doc = yaml.safe_load(QUICKSTART.read_text())
    doc["output"] = str(output)
    doc["runner"] = {"workers": 1}
    doc["labtests"][1]["settings"] = dict(TINY_LIFT, rolling_model="constant_torque")
    doc["labtests"][1].pop("fidelity")
    doc["stages"]["optimization"].update(population=20, generations=20)
    doc["stages"]["verification"]["replicates"] = 2
    # this little pile stands 11-20 deg over the box (the quickstart's device: 18-28)
    doc["measurements"]["stacking_angle"] = {"mean": 17.0, "sd": 0.5, "n": 5}
    return doc


def write(tmp_path, doc, name="s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_the_quickstart_reads_two_lab_tests():
    s = load_study(QUICKSTART)
    assert [t.name for t in s.labtests] == ["drop", "cylinder_lift"]
    assert s.responses == ("restitution", "stacking_angle")
    assert s.labtests[1].fidelity["shear_modulus_scale"] == 0.02
    assert s.labtests[0].fidelity == {"time_step_fraction": 0.02}
    ref = s.labtest_ref()
    assert isinstance(ref, LabTestSuiteRef) and [p.name for p in ref.parts] == ["drop", "cylinder_lift"]
    # each test gets its own settings and the wall's context
    assert ref.parts[0].settings == {"drop_height_mm": 150, "release_height_sd_mm": 1.0,
                                     "time_step_fraction": 0.02}
    assert ref.parts[1].settings["mass_scale"] == 0.5 and ref.parts[1].settings["n_spheres"] == 5
    assert ref.parts[1].context["wall_shear_modulus"] == pytest.approx(79e9)
    # the base parameters hold what either test takes: the drop takes no seed-seed friction
    base = s.base_params()
    assert base["restitution_seed_seed"] == pytest.approx(0.2694)
    assert "restitution_seed_seed" not in ref.parts[0].build().parameters


def test_a_one_test_study_keeps_its_recipe():
    # the stage plans of stored one-test studies must not change: same LabTestRef as before
    s = load_study(ROOT / "studies" / "drop_restitution.yaml")
    ref = s.labtest_ref()
    assert isinstance(ref, LabTestRef) and "suite" not in ref.describe()
    assert s.labtest.name == "drop" and s.fidelity == {"time_step_fraction": 0.02}


@pytest.mark.parametrize("change, where, words", [
    (lambda d: d.update(labtest={"name": "drop"}), "labtest", ["beside 'labtests'"]),
    (lambda d: d.update(fidelity="reduced"), "fidelity", ["beside 'labtests'"]),
    (lambda d: d.update(labtests=[]), "labtests", ["the list is empty"]),
    (lambda d: d["labtests"].append(dict(d["labtests"][0])), "labtests",
     ["lab test 'drop' is named twice"]),
    (lambda d: d["labtests"][1].update(name="lift"), "labtests[1].name", ["cylinder_lift"]),
    (lambda d: d["labtests"][1].update(responses=["restitution"]), "labtests[1].responses[0]",
     ["not one of the responses", "stacking_angle"]),
    (lambda d: d["labtests"][1].pop("responses"), "labtests[1]", ["missing key 'responses'"]),
    (lambda d: d["labtests"][1].update(colour="red"), "labtests[1].colour", ["unknown key"]),
    (lambda d: d["labtests"][1].update(fidelity="coarse"), "labtests[1].fidelity.fidelity",
     ["'coarse' is not one of"]),
    (lambda d: d["labtests"][1]["settings"].update(seed_mass_g=-5), "labtests[1].settings.seed_mass_g",
     ["seed_mass"]),
    (lambda d: d["labtests"][0]["settings"].update(height=1), "labtests[0].settings.height",
     ["has no setting 'height'"]),
    (lambda d: d["labtests"][0]["fidelity"].update(time_step_fraction=3),
     "labtests[0].fidelity.time_step_fraction", ["(0, 1]"]),
    (lambda d: d["labtests"][0]["settings"].update(time_step_fraction=0.1),
     "labtests[0].fidelity.time_step_fraction", ["also in labtests[0].settings"]),
    (lambda d: d["parameters"][1].update(maps_to="bond_radius"), "parameters[1].maps_to",
     ["'bond_radius' is not allowed", "friction_seed_seed"]),
])
def test_errors_name_the_entry_and_key(tmp_path, change, where, words):
    doc = yaml.safe_load(QUICKSTART.read_text())
    change(doc)
    with pytest.raises(StudyError) as exc:
        load_study(write(tmp_path, doc))
    assert exc.value.key == where, str(exc.value)
    for w in words:
        assert w in str(exc.value)


def test_a_suite_run_is_each_test_run_alone(tmp_path):
    s = load_study(write(tmp_path, two_test_doc(tmp_path / "out")))
    suite = s.labtest_ref().build()
    assert isinstance(suite, LabTestSuite) and suite.name == "drop+cylinder_lift"
    params = s.lab_params({"e_sw": 0.5, "B": 0.4})
    res = suite.run(params, seed=5)
    drop, lift = suite.tests
    alone_drop = drop.run({k: v for k, v in params.items() if k in drop.parameters}, 5)
    alone_lift = lift.run({k: v for k, v in params.items() if k in lift.parameters}, 5)
    assert res.responses == {**alone_drop.responses, **alone_lift.responses}
    assert set(res.responses) >= {"restitution", "stacking_angle"}
    assert "stacking_angle" in res.images and res.failure == ""
    # the tests' arrays and facts keep their test's name, so neither hides the other's
    assert {"drop.positions", "cylinder_lift.positions"} <= set(res.snapshot)
    assert res.info["cylinder_lift.steps"] == alone_lift.info["steps"]
    with pytest.raises(Exception, match="do not take parameter 'bond_radius'"):
        suite.run({"bond_radius": 1e-3}, seed=1)


def test_a_two_test_study_runs_end_to_end_and_resumes(tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path, two_test_doc(out))
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert {r["response"] for r in summ["verification"]} == {"restitution", "stacking_angle"}
    assert set(summ["reachable"]) == {"restitution", "stacking_angle", "all"}
    runs = (out / "report.md").read_text()
    assert "Lab tests: drop, cylinder_lift" in runs and "Lab test: cylinder_lift" in runs
    assert main(["export", str(out), "--csv", str(tmp_path / "runs.csv")]) == 0
    import pandas as pd

    table = pd.read_csv(tmp_path / "runs.csv")
    ok = table[table["status"] == "ok"]
    assert len(ok) >= 11 and ok["restitution"].notna().all() and ok["stacking_angle"].notna().all()
    # the same command again repeats no run
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.h5")}
    assert len(before) == len(table)
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    summ2 = json.loads((out / "summary.json").read_text())
    assert summ2["chosen"] == summ["chosen"]
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.h5")} == before
