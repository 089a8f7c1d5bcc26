# docs/validation/quickstart-device.md, "A calibration on the medium device":
#   calibrate run docs/validation/quickstart-device/medium_x7_x4.yaml
name: candidate - medium seed box, X7 and X4 against two angles
description: >
  The try of docs/validation/quickstart-device.md: the medium seed box (2-sphere seeds, a box
  100 x 50 mm filled to 80 mm, 2,323 seeds, the source's 62 mm disk with its 20 mm rim), the
  seed-seed static friction (X7) and the seed-plexiglass static friction (X4) against the
  repose and accumulation angles; rolling friction seed-seed fixed at the screening centre.
seed: 1
output: results/quickstart_medium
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
  count_scale: 1.0
  fill_height_mm: 80
  shear_modulus_scale: 0.02
  time_step_fraction: 0.3
  flow_time_cap: 4.0
  fill_time_cap: 0.4
  skin_factor: 1.5
measurements:
  repose_angle: {mean: 34.70, sd: 0.49, n: 10}
  accumulation_angle: {mean: 29.05, sd: 0.32, n: 10}
parameters:
  - {name: X7, description: static friction seed-seed, maps_to: friction_seed_seed, unit: "-", low: 0.25, high: 0.35}
  - {name: X4, description: static friction seed-plexiglass, maps_to: friction_seed_wall, unit: "-", low: 0.08, high: 0.22}
fixed:
  restitution_seed_seed: 0.40
  restitution_seed_wall: 0.40
  rolling_friction_seed_seed: 0.09
  rolling_friction_seed_wall: 0.25
stages:
  response_surface:
    design: ccd
    factors: [X7, X4]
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
    bounds: {X7: [0.229, 0.371], X4: [0.051, 0.249]}
    allow_extrapolation: true
    # verify even when a target is out of reach (this try was reachable)
    on_unreachable: continue
  verification:
    replicates: 6
    alpha: 0.05
    test: welch
