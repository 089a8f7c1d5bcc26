"""Virtual lab tests and the measurements taken on them (pile angles, ...).

Each lab test is a class that satisfies :class:`LabTest` (``name``, ``parameters``,
``responses``, ``settings_table()``, ``run(params, seed) -> LabResult``; see
:mod:`dem.labtests.base`), with its settings and named presets (``fidelity``) on the framework
of :mod:`dem.labtests.settings` and its defaults from the source studies' tables of
:mod:`dem.labtests.sources`:

* :class:`CylinderLift` (``"cylinder_lift"``): Study A's stacking angle;
* :class:`SeedBox` (``"seed_box"``): Study B's repose angle in the box and accumulation angle
  on the disk;
* :class:`CompressionTest` (``"compression"``): Study A's single-seed crushing force of a
  bonded seed;
* :class:`DropTest` (``"drop"``): free-drop restitution of a seed on a plate.
"""
from dem.labtests.base import PARAMETERS, LabResult, LabTest
from dem.labtests.compression import CompressionTest
from dem.labtests.cylinder_lift import CylinderLift
from dem.labtests.drop import DropTest
from dem.labtests.measure import (
    FlankFit,
    PileAngle,
    ViewFit,
    angle_figure_png,
    fit_flanks,
    measure_pile_angle,
    measure_pile_angle_image,
    save_angle_figure,
)
from dem.labtests.seed_box import SeedBox

__all__ = [
    "CompressionTest",
    "CylinderLift",
    "DropTest",
    "SeedBox",
    "LabResult",
    "LabTest",
    "PARAMETERS",
    "FlankFit",
    "PileAngle",
    "ViewFit",
    "angle_figure_png",
    "fit_flanks",
    "measure_pile_angle",
    "measure_pile_angle_image",
    "save_angle_figure",
]
