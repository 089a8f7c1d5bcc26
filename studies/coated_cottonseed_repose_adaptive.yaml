# coated_cottonseed_repose.yaml with the adaptive stage in place of its designs, surrogates and NSGA-II:
# Gaussian processes choose the runs on X7, X8 over the source's box (0.1..0.3, 0.01..0.09), then the same verification.
#   calibrate run studies/coated_cottonseed_repose_adaptive.yaml
# The material, device, measurements and parameters are those of coated_cottonseed_repose.yaml (see its notes).
# Run at full scale (docs/validation/seed-box-full-scale.md, the last section): 8 runs, 47-51 min on 2 workers,
# then it stops before verification: each angle is reachable alone in this box, not both (where the repose
# angle meets 34.7 deg the accumulation angle is 19.8, lab 29.05).
name: coated cotton seed, repose and accumulation angles (Study B) (adaptive design)
description: >
  Study B's calibration of the seed-seed static and rolling friction of coated cotton seed
  against the repose angle in the box (34.70 deg) and the accumulation angle on the disk
  (29.05 deg); seed-plexiglass parameters screened alongside.
seed: 2023
output: results/coated_cottonseed_repose_adaptive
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
  settings: {n_seeds: 5272}
  responses: [repose_angle, accumulation_angle]
fidelity: full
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
  adaptive: {factors: [X7, X8], ranges: {X7: [0.1, 0.3], X8: [0.01, 0.09]},
             initial: 6, batch: 2, max_runs: 14}
  verification:
    replicates: 5
    alpha: 0.05
    test: welch
