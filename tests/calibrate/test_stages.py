"""The stage registry: every stage module holds the whole of its stage, and the study's
``Stages`` is built from the table."""
import dataclasses
import pickle
from pathlib import Path

import pytest

from calibrate.stages import DESIGN_STAGES, READ_ORDER, STAGE_ORDER, STAGES, Stages
from calibrate.study import load_study

ROOT = Path(__file__).resolve().parents[2]


def test_the_table_orders_the_stages_as_they_run():
    assert STAGE_ORDER == ("screening", "steepest_ascent", "response_surface", "adaptive",
                           "surrogate", "optimization", "verification")
    assert sorted(READ_ORDER) == sorted(STAGE_ORDER)
    # the adaptive stage is read after the stages it replaces
    assert all(READ_ORDER.index(s) < READ_ORDER.index("adaptive")
               for s in STAGES["adaptive"].REPLACES)
    # stages with a design first, then the one that chooses its runs
    assert DESIGN_STAGES == ("screening", "steepest_ascent", "response_surface", "verification",
                             "adaptive")


@pytest.mark.parametrize("name", STAGE_ORDER)
def test_each_module_holds_its_stage(name):
    module = STAGES[name]
    for attr in ("Stage", "KEYS", "parse", "run", "describe", "RUNS_LAB_TESTS"):
        assert hasattr(module, attr), f"stage {name}: no {attr}"
    assert module.Stage.__dataclass_params__.frozen
    assert "skip" in module.KEYS
    if name in DESIGN_STAGES:
        assert hasattr(module, "planned_runs")
    # a stage with a design known beforehand builds it; the adaptive stage chooses its runs
    assert hasattr(module, "design") == (name in DESIGN_STAGES and name != "adaptive")


def test_stages_has_a_field_per_stage_and_travels():
    assert [f.name for f in dataclasses.fields(Stages)] == list(STAGE_ORDER)
    study = load_study(ROOT / "studies" / "drop_restitution.yaml")
    assert study.stages.enabled() == [s for s in STAGE_ORDER if getattr(study.stages, s)]
    assert pickle.loads(pickle.dumps(study.stages)) == study.stages
    with pytest.raises(dataclasses.FrozenInstanceError):
        study.stages.screening = None
