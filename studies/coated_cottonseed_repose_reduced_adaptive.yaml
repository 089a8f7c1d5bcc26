# The reduced seed box's calibration (studies/coated_cottonseed_repose_reduced.yaml: X7 and X8
# against the repose and accumulation angles) with the adaptive stage in place of the central
# composite, the quadratic and NSGA-II: Gaussian processes choose the runs (6 space-filling,
# then rounds of 2, at most 10), then the same 3 verification runs.
#   calibrate run studies/coated_cottonseed_repose_reduced_adaptive.yaml
# The device cannot reach the lab's accumulation angle (see coated_cottonseed_repose_reduced.yaml); the
# stage says so from its models and, as that study, goes on to verify to show the whole workflow.
name: reduced seed box (adaptive) - two friction parameters against two angles (Study B, reduced)
description: >
  Reduced-fidelity calibration of the seed-seed static friction (X7) and rolling friction (X8)
  of coated cotton seed against the repose and accumulation angles of Study B's seed box.
seed: 1
output: results/coated_cottonseed_repose_reduced_adaptive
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
  adaptive: {ranges: {X7: [0.1, 0.3], X8: [0.01, 0.09]}, initial: 6, batch: 2, max_runs: 10,
             on_unreachable: continue}
  verification:
    replicates: 3
    alpha: 0.05
    test: welch
