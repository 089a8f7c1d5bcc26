# Study B's seed box at reduced fidelity (README's first command until 2026-12-24):
#   calibrate run studies/coated_cottonseed_repose_reduced.yaml
# A real calibration at reduced fidelity: Study B's seed box (coated cotton seed), the
# seed-seed static friction X7 and rolling friction X8 against the repose angle in the box and
# the accumulation angle on the disk, both at once: a rotatable central composite (11 DEM
# runs), a full quadratic with ANOVA and a Gaussian process, NSGA-II on the two relative
# errors, 3 verification runs at the compromise, t-tests, report.  Its result: NOT calibrated
# (the device cannot reach the lab's accumulation angle; said before verification).
#
# REDUCED FIDELITY (stated here and in the report): 2-sphere seeds instead of 5; a box 100 mm
# long and 20 mm wide filled to 80 mm (929 seeds instead of 5,272); a disk of 50 mm
# with a 5 mm rim instead of 62 mm / 20 mm (so that the few seeds that run out pile up above
# the rim); seed shear modulus x 0.02 and 30 % of the Rayleigh time as the step; the flow is
# cut at 1.5 s.  Its angles are those of this small device, not Study B's: the study shows
# the method end to end in minutes.  studies/coated_cottonseed_repose.yaml is the full one.
# These settings are also the seed_box preset `fidelity: reduced` (dem/labtests/seed_box.py).
name: reduced seed box - two friction parameters against two angles (Study B, reduced)
description: >
  Reduced-fidelity calibration of the seed-seed static friction (X7) and rolling friction (X8)
  of coated cotton seed against the repose and accumulation angles of Study B's seed box.
seed: 1
output: results/coated_cottonseed_repose_reduced
runner: {workers: 2}
material:
  name: coated cotton seed (Zhongmian-96A)
  length_mm: 9.04
  width_mm: 4.66
  thickness_mm: 4.06
  volume_mm3: {mean: 59.15, sd: 7.69, truncate_sd: 3}
  density_kg_m3: 979.3
  shear_modulus_mpa: 9.0
  poisson: 0.30
walls:
  plexiglass: {density_kg_m3: 1180, shear_modulus_mpa: 177, poisson: 0.499}
labtest:
  name: seed_box
  wall: plexiglass
  responses: [repose_angle, accumulation_angle]
fidelity:
  n_spheres: 2
  box_length_mm: 100
  count_scale: 0.4
  fill_height_mm: 80
  disk_diameter_mm: 50
  rim_height_mm: 5
  shear_modulus_scale: 0.02
  time_step_fraction: 0.3
  flow_time_cap: 1.5
  fill_time_cap: 0.4
measurements:
  repose_angle: {mean: 34.70, sd: 0.49, n: 10}
  accumulation_angle: {mean: 29.05, sd: 0.32, n: 10}
parameters:
  - {name: X7, description: static friction seed-seed, maps_to: friction_seed_seed, unit: "-", low: 0.13, high: 0.27}
  - {name: X8, description: rolling friction seed-seed, maps_to: rolling_friction_seed_seed, unit: "-", low: 0.02, high: 0.08}
fixed:
  restitution_seed_seed: 0.40
  restitution_seed_wall: 0.40
  friction_seed_wall: 0.50
  rolling_friction_seed_wall: 0.25
stages:
  response_surface:
    design: ccd
    factors: [X7, X8]
    alpha: rotatable
    center: 3
  surrogate: {kind: quadratic, model: full}
  optimization:
    objectives:
      - {response: repose_angle, kind: relative_error}
      - {response: accumulation_angle, kind: relative_error}
    population: 200
    generations: 600
    compromise: minimax
    bounds: {X7: [0.1, 0.3], X8: [0.01, 0.09]}
    allow_extrapolation: true
    # This small device cannot give the lab's pair of angles in this box (its accumulation
    # angle stays 9-24 deg over the machines it ran on, below the lab's 29.05; docs/validation/quickstart-device.md says
    # why): the reachability report says so after the response surface.  The study goes on to verify anyway, to show the whole workflow
    # and a verification that confirms the finding; a study of your own should keep the
    # default, stop.
    on_unreachable: continue
  verification:
    replicates: 3
    alpha: 0.05
    test: welch
