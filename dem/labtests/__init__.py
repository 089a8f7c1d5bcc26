"""Virtual lab tests and the measurements taken on them (pile angles, ...)."""
from dem.labtests.measure import (
    FlankFit,
    PileAngle,
    ViewFit,
    fit_flanks,
    measure_pile_angle,
    measure_pile_angle_image,
    save_angle_figure,
)

__all__ = [
    "FlankFit",
    "PileAngle",
    "ViewFit",
    "fit_flanks",
    "measure_pile_angle",
    "measure_pile_angle_image",
    "save_angle_figure",
]
