# cottonseed_stacking.yaml with the adaptive stage in place of its designs, surrogates and NSGA-II:
# Gaussian processes choose the runs on A, B, C, then the same verification.
#   calibrate run studies/cottonseed_stacking_adaptive.yaml
# The material, device, measurements and parameters are those of cottonseed_stacking.yaml (see its notes).
name: bare cotton seed, stacking angle (Study A) (adaptive design)
description: >
  Study A's calibration of seed-seed restitution, sliding and rolling friction against the
  cylinder-lift stacking angle (24.92 deg); seed-steel parameters from the lab.
seed: 84
output: results/cottonseed_stacking_adaptive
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
  # 16 runs ended at max_runs with a compromise that re-ran 5.7 % low (23.51 +/- 0.91 deg,
  # n 5): one run scatters by about 1 deg, a third of the tolerance's width, so the models
  # need more runs near the optimum (docs/validation/cottonseed_stacking/)
  adaptive: {initial: 8, batch: 2, max_runs: 24}
  verification:
    # as the stacking study's: 8 replicates, and a point that does not verify gives its runs
    # to the Gaussian processes, which choose once more (one run scatters by about 1 deg)
    replicates: 8
    refine: 1
    alpha: 0.05
    test: welch
