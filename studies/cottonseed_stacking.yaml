# Study A's stacking protocol (docs/sources.md): bare cotton seed (Xinluzao 84), cylinder lift.
#   calibrate check studies/cottonseed_stacking.yaml
#   calibrate run studies/cottonseed_stacking.yaml --workers 2
# Run end to end at full scale on 2026-12-24: verified in 35 DEM runs, 59 min on 2 workers
# (docs/validation/cottonseed_stacking/).
# Plackett-Burman on the seed-seed contact parameters A, B, C (12 runs, 8 dummy columns),
# steepest ascent toward the lab angle, central composite on the significant factors over the
# path's bracketing steps, NSGA-II target matching, 8 verification runs (and 8 more at a
# point chosen again if the first does not verify).
# Differences from the source: the seeds are rigid 5-sphere clumps (the source bonded
# 440-sphere seeds, hence its bond factors D..H among the stacking factors; bonds do not
# change a rigid seed's shape, so they are left out here), and a central composite replaces
# the Box-Behnken because steepest ascent may pass on fewer than three factors.
name: bare cotton seed, stacking angle (Study A)
description: >
  Study A's calibration of seed-seed restitution, sliding and rolling friction against the
  cylinder-lift stacking angle (24.92 deg); seed-steel parameters from the lab.
seed: 84
output: results/cottonseed_stacking
material:
  name: bare cotton seed (Xinluzao 84)
  length_mm: 9.32
  width_mm: 5.00
  thickness_mm: 4.57
  volume_mm3: {mean: 75.13, sd: 9.56, truncate_sd: 3}
  density_kg_m3: 954
  shear_modulus_mpa: 13.2        # SPEC: taken as the DEM shear modulus
  poisson: 0.19
walls:
  steel: {density_kg_m3: 7800, shear_modulus_mpa: 79000, poisson: 0.3}
labtest:
  name: cylinder_lift
  wall: steel
  # type-A rolling friction with the lever of Study A's DEM seed: its elements of 0.35 mm
  # (docs/validation/seed-models.md: the clump's centre-of-mass lever gave 40.6-41.1 deg at
  # the source's optimum where the source's DEM gave 25.1)
  # 5 spheres per seed, the affordable model (about half a 10-sphere run); it stands about
  # 6 deg above the 10-sphere seed (docs/validation/seed-models.md), so its A, B, C are
  # parameters of this seed model
  settings: {seed_mass_g: 100, lift_speed: 0.05, n_spheres: 5,
             rolling_model: constant_torque_fixed, rolling_lever_mm: 0.35}
  responses: [stacking_angle]
fidelity: full
measurements:
  stacking_angle: {mean: 24.92, sd: 0.5, n: 5}    # SPEC: mean of 5; the source gives no sd (0.5 assumed)
parameters:
  - {name: A, description: seed-seed restitution, maps_to: restitution_seed_seed, unit: "-", low: 0.19, high: 0.38}
  - {name: B, description: seed-seed sliding friction, maps_to: friction_seed_seed, unit: "-", low: 0.23, high: 0.46}
  - {name: C, description: seed-seed rolling friction, maps_to: rolling_friction_seed_seed, unit: "-", low: 0.13, high: 0.26}
fixed:
  restitution_seed_wall: 0.46      # lab: free drop on steel
  friction_seed_wall: 0.51         # lab
  rolling_friction_seed_wall: 0.21 # lab
stages:
  screening:
    runs: 12
    factors: [A, B, C]
    alpha: 0.05
  steepest_ascent:
    factors: significant
    direction: screening
    steps: 5
    response: stacking_angle
    sense: toward_target
  response_surface:
    design: ccd
    factors: significant
    alpha: rotatable
    center: 3
    ranges: steepest_ascent
  surrogate: {kind: quadratic, model: full}
  optimization:
    objectives:
      - {response: stacking_angle, kind: relative_error}
    population: 200
    generations: 600
    compromise: minimax
  verification:
    # one full-scale run scatters by about 1.1 deg and 3 % is 0.75 deg: 8 replicates put the
    # mean's standard error near 0.4 deg (docs/validation/cottonseed_stacking/)
    replicates: 8
    alpha: 0.05
    test: welch
    refine: 1        # a point that does not verify gives its runs to the surrogate; one more
