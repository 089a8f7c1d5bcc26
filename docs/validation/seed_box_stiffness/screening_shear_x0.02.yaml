# docs/validation/seed-box-full-scale.md: Study B's Plackett-Burman screening
# (studies/coated_cottonseed_repose.yaml, the same 12 points, the same seeds: the same study
# seed and stage) run again with the seed shear modulus x 0.02, to measure whether the
# stiffness reduction moves the two angles beyond their run-to-run spread.  The angle stop is
# recorded (not used): each run also says where the stop on the angles would have ended it.
#   calibrate run docs/validation/seed_box_stiffness/screening_shear_x0.02.yaml --workers 2
name: Study B screening, seed shear modulus x 0.02 (stiffness reduction check)
description: >
  Study B's 12-run Plackett-Burman screening of X1..X8 at full scale with the seeds fifty times
  softer: the comparison run for the stiffness reduction of the seed box.
seed: 2023
output: results/seed_box_stiffness_x0.02
replicates: 1
on_failure: continue
material:
  name: coated cotton seed (Zhongmian-96A)
  length_mm: 9.04
  width_mm: 4.66
  thickness_mm: 4.06
  volume_mm3: {mean: 59.15, sd: 7.69, truncate_sd: 3}
  density_kg_m3: 979.3
walls:
  plexiglass: {density_kg_m3: 1180, shear_modulus_mpa: 177, poisson: 0.499}   # SPEC: 0.5; the engine needs < 0.5
labtest:
  name: seed_box
  wall: plexiglass
  settings: {n_seeds: 5272, angle_stop: record}
  responses: [repose_angle, accumulation_angle]
fidelity: {shear_modulus_scale: 0.02, time_step_fraction: 0.4}   # the step of their full-stiffness twins; the one change: seeds 50 times softer, steps 7.07 times longer
measurements:
  repose_angle: {mean: 34.70, sd: 0.49, n: 10}
  accumulation_angle: {mean: 29.05, sd: 0.32, n: 10}
parameters:
  - {name: X1, description: seed Poisson's ratio, maps_to: seed_poisson, unit: "-", low: 0.10, high: 0.49, hold: 0.30}   # SPEC 0.1..0.5; the engine needs nu < 0.5
  - {name: X2, description: seed shear modulus, maps_to: seed_shear_modulus, unit: MPa, low: 5, high: 14, hold: 9}
  - {name: X3, description: restitution seed-plexiglass, maps_to: restitution_seed_wall, unit: "-", low: 0.10, high: 0.70, hold: 0.40}
  - {name: X4, description: static friction seed-plexiglass, maps_to: friction_seed_wall, unit: "-", low: 0.30, high: 0.70, hold: 0.50}
  - {name: X5, description: rolling friction seed-plexiglass, maps_to: rolling_friction_seed_wall, unit: "-", low: 0.15, high: 0.35, hold: 0.25}
  - {name: X6, description: restitution seed-seed, maps_to: restitution_seed_seed, unit: "-", low: 0.20, high: 0.60, hold: 0.40}
  - {name: X7, description: static friction seed-seed (SFCC), maps_to: friction_seed_seed, unit: "-", low: 0.10, high: 0.50, hold: 0.30}
  - {name: X8, description: rolling friction seed-seed (DFCC), maps_to: rolling_friction_seed_seed, unit: "-", low: 0.01, high: 0.17, hold: 0.09}
stages:
  screening:
    runs: 12
    factors: [X1, X2, X3, X4, X5, X6, X7, X8]
    alpha: 0.05
