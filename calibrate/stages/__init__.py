"""The stages of a study, one module each, registered in :data:`STAGES` (in the order they run).

A stage module holds everything about its stage:

- ``Stage``: its frozen dataclass (the study's ``stages.<name>`` block, validated), and
  ``KEYS``, the keys that block may have;
- ``parse(ctx, raw)``: reads the block (``ctx``: a :class:`~calibrate.stages.reading.StageReader`
  that holds the stages read before it); None when the stage is skipped;
- ``RUNS_LAB_TESTS``: whether its points are lab-test runs (or rows of its ``data:`` file);
  ``CHOOSES_ITS_RUNS`` where those points are chosen while it runs;
- ``design(study, st, given)``, for a stage with a design known before it runs:
  the design table (:func:`calibrate.study.stage_design` adds the columns every design has);
  ``design_known_at_load(st)`` and ``DESIGN_KEY`` where that design can be known when the study
  is read (it is then checked against the physical ranges, and a bad one reported under
  ``stages.<name>.<DESIGN_KEY>``);
- ``responses(study, st)`` where its runs measure other responses than the study's, and
  ``data_factors(study, st, columns)`` where its data file's parameter columns are not its
  ``factors``; ``DECIDES_REACHABILITY`` where its surrogate is the one the optimisation uses;
- ``run(ctx, st)``: its execution (``ctx``: a :class:`~calibrate.stages.running.StageContext`),
  keeping what it passes on in the study's outcome;
- ``describe(study, st)``, its line in ``calibrate check``, and for a stage that runs lab tests
  ``planned_runs(study, st)``: the number of its runs, or a text saying why it is not known
  before the study runs;
- ``REPORT_TABLES``: the tables of runs it shows in the report, a section each (titled by
  ``table_title(table, out)`` where it has one); ``report(study, out, sec, df, tmp)``: what it
  adds to the section of its own runs; ``report_section(study, out, tmp)``: a report section of
  its own.

A new stage is a new module, its line in :data:`STAGES` and its place in :data:`READ_ORDER`.
"""
from __future__ import annotations

import dataclasses

from calibrate.stages import (adaptive, optimization, response_surface, screening,
                              steepest_ascent, surrogate, verification)
from calibrate.stages.adaptive import AdaptiveStage
from calibrate.stages.optimization import Objective, OptimizationStage
from calibrate.stages.response_surface import ResponseSurfaceStage
from calibrate.stages.screening import PB_SIZES, ScreeningStage
from calibrate.stages.steepest_ascent import SteepestAscentStage
from calibrate.stages.surrogate import SurrogateStage
from calibrate.stages.verification import VerificationStage

__all__ = [
    "STAGES", "STAGE_ORDER", "DESIGN_STAGES", "READ_ORDER", "Stages", "read_stages",
    "ScreeningStage", "SteepestAscentStage", "ResponseSurfaceStage", "AdaptiveStage",
    "SurrogateStage", "Objective", "OptimizationStage", "VerificationStage", "PB_SIZES",
]

# name -> stage module, in the order the stages run
STAGES = {
    "screening": screening,
    "steepest_ascent": steepest_ascent,
    "response_surface": response_surface,
    "adaptive": adaptive,
    "surrogate": surrogate,
    "optimization": optimization,
    "verification": verification,
}
STAGE_ORDER = tuple(STAGES)
# stages whose points are lab-test runs (or rows of a data file): those with a design first,
# then those that choose their points while they run (the adaptive stage)
DESIGN_STAGES = tuple(sorted((n for n, m in STAGES.items() if m.RUNS_LAB_TESTS),
                            key=lambda n: getattr(STAGES[n], "CHOOSES_ITS_RUNS", False)))
# the order a study file's stages are read in: each checks the stages read before it (the
# adaptive stage, that none of the stages it replaces is there)
READ_ORDER = ("screening", "steepest_ascent", "response_surface", "surrogate", "optimization",
              "adaptive", "verification")


def _enabled(self) -> list[str]:
    return [s for s in STAGE_ORDER if getattr(self, s) is not None]


Stages = dataclasses.make_dataclass(
    "Stages", [(name, f"{module.Stage.__name__} | None", dataclasses.field(default=None))
               for name, module in STAGES.items()],
    frozen=True, namespace={"enabled": _enabled,
                            "__doc__": "The stages of a study; a stage left out or skipped is None."})
Stages.__module__ = __name__


def read_stages(rd, raw, parameters, responses, measurements, replicates, seed, file) -> Stages:
    """The ``stages:`` block of a study file, each stage read by its module."""
    from calibrate.stages.reading import StageReader

    st = rd.mapping("stages", raw, {name: module.KEYS for name, module in STAGES.items()},
                    what="a mapping of stage names")
    ctx = StageReader(rd, parameters, responses, measurements, replicates, seed, file)
    for name in READ_ORDER:
        if name in st:
            stage = STAGES[name].parse(ctx, st[name])
            if stage is not None:
                ctx.read[name] = stage
    return Stages(**ctx.read)
