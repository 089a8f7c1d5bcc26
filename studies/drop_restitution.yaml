# Calibrate the seed-steel restitution of the DEM seed against Study A's free-drop test
# (SPEC: bare cotton seed, Xinluzao 84; a seed dropped from 150 mm onto a steel plate,
# e = sqrt(h/H) = 0.46).  The virtual test drops one sphere of the seed's volume (dem/labtests/
# drop.py): cheap (a few hundredths of a second per run), so this study runs in seconds.
#
# The response surface varies the restitution parameter and the sliding friction against
# steel: a vertical drop should not depend on the friction, and the ANOVA should say so (a
# reduced model keeps the restitution terms only).  The verification re-runs the drop at
# the optimum with new seeds and compares with the lab by Welch's t-test.
#
# Check it:  calibrate check studies/drop_restitution.yaml
name: drop restitution of cotton seed on steel (Study A)
seed: 20240501
output: results/drop_restitution
replicates: 1
on_failure: continue
runner: {workers: 2}

material:
  name: bare cotton seed (Xinluzao 84), Study A
  length_mm: 9.32
  width_mm: 5.00
  thickness_mm: 4.57
  volume_mm3: {mean: 75.13, sd: 9.56, truncate_sd: 3}
  density_kg_m3: 954
  shear_modulus_mpa: 13.2          # SPEC: treated as the shear modulus input of the DEM
  poisson: 0.19

walls:
  steel: {density_kg_m3: 7800, shear_modulus_mpa: 79000, poisson: 0.3}

labtest:
  name: drop
  wall: steel
  settings:
    drop_height_mm: 150            # Study A's drop height
    release_height_sd_mm: 1.0      # hand-release scatter of the drop height
  responses: [restitution]

# Full fidelity: the drop test has nothing to reduce; the contact step is 2 % of the
# Rayleigh time (the measured e is then within 0.5 % of the input restitution).
fidelity:
  time_step_fraction: 0.02

measurements:
  # mean: SPEC (Study A).  sd and n: SPEC gives none; these are those of the synthetic lab
  # example (studies/lab_example/drop.csv via `calibrate lab`): replace with your own.
  restitution: {mean: 0.46, sd: 0.037, n: 10}

parameters:
  - name: e_sw
    symbol: A
    maps_to: restitution_seed_wall
    unit: "-"
    low: 0.35
    high: 0.60
  - name: mu_sw
    symbol: B
    maps_to: friction_seed_wall
    unit: "-"
    low: 0.40
    high: 0.60

fixed:
  rolling_friction_seed_wall: 0.21   # Study A, seed on steel

stages:
  screening: {skip: true}
  steepest_ascent: {skip: true}
  response_surface:
    design: ccd
    factors: [e_sw, mu_sw]
    alpha: rotatable
    center: 5
  surrogate: {kind: quadratic, model: reduced}
  optimization:
    objectives:
      - {response: restitution, kind: relative_error}    # target: the measured 0.46
    population: 100
    generations: 100
    compromise: minimax
  verification:
    replicates: 5
    alpha: 0.05
    test: welch
