"""From raw lab measurements to DEM material inputs and calibration targets (``calibrate lab``).

Every calibration starts by reducing raw lab data: seed axes to volumes, drop and rebound
heights to a restitution coefficient, tilt angles to friction coefficients, a plate
compression record to an elastic modulus, photos to pile angles.  This package does those
reductions with their uncertainty, and :func:`run_lab` writes the ``material:`` and
``targets:`` sections a study file takes.

Modules: :mod:`~calibrate.lab.reading` (CSV tables, the raw-data YAML and its checks),
:mod:`~calibrate.lab.estimates` (mean, sd, 95 % interval), :mod:`~calibrate.lab.seed` (axes
to volumes and shape, density), :mod:`~calibrate.lab.coefficients` (restitution, friction),
:mod:`~calibrate.lab.contours` (seed sections to ellipses and curvature radii),
:mod:`~calibrate.lab.modulus` (ASAE S368.4 elastic modulus, shear modulus),
:mod:`~calibrate.lab.run` (:func:`run_lab`, section by section),
:mod:`~calibrate.lab.printout` (the printed table) and :mod:`~calibrate.lab.plots`.

Raw-data file (RAW.yaml)
------------------------
Paths are relative to the YAML file; every section is optional; unknown keys are rejected.
CSV files have one header row; lines starting with ``#`` and blank lines are skipped (so a
file can say where its data came from)::

    name: cotton seed, lot 12
    poisson_ratio: 0.19              # typed in, not derived here
    axes: axes.csv                   # columns length_mm, width_mm, thickness_mm; one row per seed
    density:
      displacement: density.csv      # columns mass_g, displaced_volume_ml; one row per sample
      thousand_seed_mass_g: [71.4, 71.9, 71.2]   # repeats (or a CSV with column mass_g)
      model_void_fraction: 0.1025    # voids of the multi-sphere model -> compensated density
    restitution: drop.csv            # columns pair, drop_height_mm, rebound_height_mm
    friction: tilt.csv               # columns pair, motion (sliding|rolling), angle_deg
    compression:
      file: compression.csv          # columns seed, deformation_mm, force_N (D = total deformation)
      fit_range_mm: [0.05, 0.5]      # deformations used in the Hertz fit F = C D^1.5
      at_deformation_mm: 0.5         # where the printed (exponent-less) form is evaluated
      contours:                      # the two principal sections through the contact point,
        - contour_LT.csv             #   loaded along their minor axis: columns x_mm, y_mm,
        - {file: contour_WT.png, pixel_size_mm: 0.01}   # or a photo of the section
      lower_contours: [...]          # only if the lower contact differs from the upper one
    piles:
      stacking_angle:                # the target name; written as stacking_angle_deg
        kind: cone                   # cone (two flanks) or slope (one flank)
        photos: [pile_1.png, pile_2.png]
        pixel_size_mm: 0.1           # optional: report lines in mm
        dark_pile: null              # true / false / null (decided from the image)
        apex_exclude: 0.15           # fractions of each flank's width left out of the fit
        toe_exclude: 0.15
        slope_limits_mm: [10, 60]    # slope only, needs pixel_size_mm (else pixels)
        floor_row: null              # image row of the floor, counted from the top

Output (the file :func:`run_lab` writes)
----------------------------------------
Keys carry the unit users type (mm, mm3, kg_m3, mpa, deg; none for ratios).  A measured
quantity is a mapping ``{mean, sd, n}`` (plus ``ci95: [lo, hi]`` for the means of repeated
tests); a typed-in or derived single value is ``{value}``::

    material:
      name: ...
      length_mm: {mean: 9.32, sd: 0.45, n: 100}        # width_mm, thickness_mm alike
      volume_mm3: {mean, sd, n, distribution: normal, shapiro_w, shapiro_p,
                   volume_of_mean_axes}
      equivalent_diameter_mm, geometric_mean_diameter_mm, sphericity,
      aspect_ratio_w_l, aspect_ratio_t_l: {mean, sd, n}
      density_kg_m3: {mean, sd, n, ci95}
      thousand_seed_mass_g: {mean, sd, n, ci95}
      model_density_kg_m3: {value, void_fraction}
      poisson_ratio: {value}
      elastic_modulus_mpa: {mean, sd, n, ci95, method}
      elastic_modulus_printed_form_mpa: {mean, sd, n}  # for comparison only, do not use
      shear_modulus_mpa: {mean, sd, n, ci95}
      contact_radii_mm: {upper: [R, R'], lower: [R, R'], cos_theta, K}
      restitution: {<pair>: {mean, sd, n, ci95}}
      sliding_friction: {<pair>: {mean, sd, n, ci95}}
      rolling_friction: {<pair>: {mean, sd, n, ci95}}
    targets:
      <name>_deg: {mean, sd, n, kind, photos: [...], angles: [...]}

Inside, the arithmetic is SI; mm, g, ml, MPa and deg only at the edges.
"""
from __future__ import annotations

from calibrate.lab.coefficients import friction_from_angles, restitution_from_heights
from calibrate.lab.contours import Ellipse, contour_from_image, fit_ellipse
from calibrate.lab.estimates import Estimate, summarize
from calibrate.lab.modulus import (
    ASAE_CONSTANT,
    CompressionResult,
    asae_K,
    compression_modulus,
    elastic_modulus_asae,
    elastic_modulus_printed_form,
    hertz_contact_cos_theta,
    shear_modulus,
)
from calibrate.lab.printout import format_table
from calibrate.lab.reading import Table, read_table
from calibrate.lab.run import LabResult, run_lab
from calibrate.lab.seed import AxesResult, compensated_density, density_from_displacement, reduce_axes

__all__ = [
    "Estimate",
    "Table",
    "read_table",
    "summarize",
    "AxesResult",
    "reduce_axes",
    "restitution_from_heights",
    "friction_from_angles",
    "density_from_displacement",
    "compensated_density",
    "Ellipse",
    "fit_ellipse",
    "contour_from_image",
    "ASAE_CONSTANT",
    "hertz_contact_cos_theta",
    "asae_K",
    "elastic_modulus_asae",
    "elastic_modulus_printed_form",
    "CompressionResult",
    "compression_modulus",
    "shear_modulus",
    "LabResult",
    "run_lab",
    "format_table",
]
