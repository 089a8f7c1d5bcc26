# The quickstart (studies/quickstart.yaml: Study A's drop and cylinder lift, e_sw and B against
# the restitution and the stacking angle) with the adaptive stage in place of the central
# composite, the quadratic and NSGA-II: Gaussian processes choose the runs (6 space-filling,
# then rounds of 2, at most 12), then the same 10 verification runs.
#   calibrate run studies/quickstart_adaptive.yaml
#
# The quickstart's own description:
# A real two-response calibration at reduced fidelity, on Study A (bare cotton seed) and two
# of its lab tests, each DEM run making both: the free drop on steel (restitution, lab 0.46)
# and the cylinder lift (stacking angle, lab 24.92 deg).  Two parameters: the seed-steel
# restitution e_sw (the drop's rebound, and the pile's seeds hitting the plate) and the
# seed-seed sliding friction B (the pile).  A rotatable central composite (12 DEM runs),
# a full quadratic with ANOVA and a Gaussian process, NSGA-II on the two relative errors,
# 10 verification runs at the compromise (and 10 more at a point chosen again, if the first
# does not verify), t-tests, report.
#
# REDUCED FIDELITY of the cylinder lift (stated here and in the report): 50 g of seed instead
# of 100 g, the seed 50 times softer, 25 % of the Rayleigh time as the step, with the 5-sphere
# seed and the rolling law of the full study (studies/cottonseed_stacking.yaml).  Half the
# seed stands about 2 deg below the full device at the same parameters; the softer seed moves
# the angle by less than its spread (docs/validation/quickstart-device.md).  So its B is this
# device's, not Study A's: the study shows the method end to end in minutes.  The drop runs
# as in studies/drop_restitution.yaml.  The seed-seed restitution and rolling friction are
# held at the full-scale stacking calibration's values (docs/validation/cottonseed_stacking/).
#
# The reduced seed box of Study B, whose angles cannot reach that lab's pair (said before its
# verification), is studies/coated_cottonseed_repose_reduced.yaml.
name: quickstart (adaptive) - drop and cylinder lift, two parameters against two lab tests (reduced)
description: >
  Reduced-fidelity calibration of the seed-steel restitution (e_sw) and the seed-seed sliding
  friction (B) of bare cotton seed against Study A's drop restitution and stacking angle.
seed: 1
output: results/quickstart_adaptive
runner: {workers: 2}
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
labtests:
  - name: drop
    settings:
      drop_height_mm: 150            # Study A's drop height
      release_height_sd_mm: 1.0      # hand-release scatter of the drop height
    fidelity: {time_step_fraction: 0.02}
    responses: [restitution]
  - name: cylinder_lift
    settings: {seed_mass_g: 100, lift_speed: 0.05, n_spheres: 5,
               rolling_model: constant_torque_fixed, rolling_lever_mm: 0.35}
    # 50 g of the 100 g, the seed 50 times softer, 25 % of the Rayleigh time as the step
    fidelity: {mass_scale: 0.5, shear_modulus_scale: 0.02, time_step_fraction: 0.25,
               pixel_size_mm: 0.3}
    responses: [stacking_angle]
measurements:
  restitution: {mean: 0.46, sd: 0.037, n: 10}      # SPEC: free drop from 150 mm
  stacking_angle: {mean: 24.92, sd: 0.5, n: 5}     # SPEC: mean of 5; the source gives no sd (0.5 assumed)
parameters:
  - {name: e_sw, description: seed-steel restitution, maps_to: restitution_seed_wall, unit: "-", low: 0.35, high: 0.60}
  - {name: B, description: seed-seed sliding friction, maps_to: friction_seed_seed, unit: "-", low: 0.23, high: 0.46}
fixed:
  restitution_seed_seed: 0.2694      # the full-scale stacking calibration
  rolling_friction_seed_seed: 0.212  # the full-scale stacking calibration
  friction_seed_wall: 0.51           # lab, seed on steel
  rolling_friction_seed_wall: 0.21   # lab, seed on steel
stages:
  adaptive: {initial: 6, batch: 2, max_runs: 12}
  verification:
    replicates: 10                   # as the quickstart's
    refine: 1                        # a failed point's 10 runs join the adaptive runs, the
                                     #   Gaussian processes choose again, 10 new runs there
    alpha: 0.05
    test: welch
