"""``verification.refine``: a point that does not verify gives its runs to the surrogates,
NSGA-II chooses again (or the adaptive stage's Gaussian processes, fitted again, choose their
compromise again) and new replicates verify the new point (the drop study)."""
import json
from pathlib import Path

import pytest
import yaml

from calibrate.cli import main
from calibrate.store import ResultStore
from calibrate.study import StudyError, load_study

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "drop_restitution.yaml"


@pytest.fixture(scope="module")
def warm():
    from dem.labtests.drop import DropTest
    DropTest().run({}, seed=0)


def drop_study(tmp_path, verification, **changes) -> Path:
    doc = yaml.safe_load(EXAMPLE.read_text())
    doc["output"] = str(tmp_path / "out")
    doc["runner"] = {"workers": 1}
    doc["stages"]["optimization"].update(population=20, generations=20)
    doc["stages"]["verification"].update(verification)
    doc.update(changes)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("extra, words", [
    ({"params": {"e_sw": 0.46}}, "a given point (params)"),
    ({"points": 2}, "more than one point"),
])
def test_refine_needs_one_point_from_the_optimization(tmp_path, extra, words):
    with pytest.raises(StudyError) as exc:
        load_study(drop_study(tmp_path, {"refine": 1, **extra}))
    assert exc.value.key == "stages.verification.refine" and words in str(exc.value)


def failing_study(tmp_path, kind) -> Path:
    """A tolerance no replicate mean meets: every point fails, so both rounds of refine run;
    after NSGA-II on the design's quadratic, or after the adaptive stage."""
    path = drop_study(tmp_path, {"replicates": 3, "tolerance_pct": 1e-6, "refine": 2})
    if kind == "adaptive":
        doc = yaml.safe_load(path.read_text())
        doc["stages"] = {"adaptive": {"initial": 4, "max_runs": 6},
                         "verification": {"replicates": 3, "tolerance_pct": 1e-6, "refine": 2}}
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("kind, refit", [
    ("nsga", "The search below is the last of 3"),
    ("adaptive", "its Gaussian processes were fitted again and chose their compromise again"),
])
def test_each_failed_point_gives_its_runs_to_the_next_choice(tmp_path, warm, kind, refit):
    path = failing_study(tmp_path, kind)
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    out = tmp_path / "out"
    summ = json.loads((out / "summary.json").read_text())
    rounds = summ["verification_rounds"]
    assert [r["stage"] for r in rounds] == ["verification", "verification_refine_1",
                                            "verification_refine_2"]
    assert not any(r["passed"] for r in rounds) and summ["verified"] is False
    assert summ["runs"]["verification_refine_1"] == summ["runs"]["verification_refine_2"] == 3
    if kind == "adaptive":
        assert summ["runs"]["adaptive"] == 6
    # each choice differs from the last: the runs at the last point moved the models
    pts = [r["point"] for r in rounds]
    assert pts[0] != pts[1] != pts[2]
    # the study's verdict, its chosen parameters and calibrated.yaml are the last point's
    assert {k: v["value"] for k, v in summ["chosen"].items()} == pytest.approx(pts[2])
    assert summ["verification"] == rounds[2]["rows"]
    assert "after 2 that did not verify" in summ["verdict"]
    with ResultStore(out, mode="r") as store:
        seeds = {r.seed for st in ("verification", "verification_refine_1", "verification_refine_2")
                 for r in store.runs(st)}
    assert len(seeds) == 9                                   # new seeds every round
    md = (out / "report.md").read_text()
    assert "point 1 of 3 (did not verify)" in md and "point 2 of 3 (did not verify)" in md
    assert refit in md
    # the same command again runs nothing and chooses the same points
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.h5")}
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert [r["point"] for r in again["verification_rounds"]] == pts
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.h5")} == before


def test_a_point_that_verifies_is_not_refined(tmp_path, warm):
    # a third parameter that no stage varies: it ran at its hold value in every run
    doc = yaml.safe_load(EXAMPLE.read_text())
    params = doc["parameters"] + [{"name": "mur_sw", "maps_to": "rolling_friction_seed_wall",
                                   "unit": "-", "low": 0.1, "high": 0.3, "hold": 0.25}]
    path = drop_study(tmp_path, {"replicates": 3, "refine": 2}, parameters=params, fixed={})
    assert main(["run", str(path), "--progress", "quiet"]) == 0
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["verified"] is True and "verification_rounds" not in summ
    assert "verification_refine_1" not in summ["runs"]
    # calibrated.yaml carries it, or a study pasting the block would run the test's default
    cal = yaml.safe_load((tmp_path / "out" / "calibrated.yaml").read_text())["fixed"]
    assert cal["rolling_friction_seed_wall"] == 0.25
    assert cal["restitution_seed_wall"] == pytest.approx(summ["chosen"]["e_sw"]["value"], rel=1e-5)
