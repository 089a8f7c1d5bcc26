# docs/validation/seed-box-full-scale.md: 8 runs of Study B's full-scale seed box at one point
# (X7 = 0.3, X8 = 0.01, the other parameters at their screening centre), at full fidelity.
# The same study seed as its twin (x0.1): the same 8 run seeds, so the two stores pair run
# by run (benchmarks/compare_stores.py --stage verification).  The angle stop is recorded, not used.
# The verification stage only runs the replicates (the t-tests against the lab are not the point).
#   calibrate run docs/validation/seed_box_stiffness/point_c_full.yaml --workers 2
name: Study B seed box, X7 0.3, X8 0.01, 8 seeds (full)
description: >
  Eight full-scale seed-box runs at one parameter point, for the stiffness-reduction and
  angle-stop comparisons of docs/validation/seed-box-full-scale.md.
seed: 2024
output: results/seed_box_point_c_full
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
fidelity: {time_step_fraction: 0.4}   # 40 % of the Rayleigh time, the step these runs were made with (the 5-sphere seed's default is 80 % now)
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
  verification:
    params: {X7: 0.3, X8: 0.01}
    replicates: 8
    alpha: 0.05
    test: welch
