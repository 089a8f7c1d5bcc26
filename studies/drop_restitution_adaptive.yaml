# The drop-restitution calibration of drop_restitution.yaml with the adaptive stage in place of
# the central composite, the quadratic and NSGA-II: Gaussian processes choose the runs (6
# space-filling, then rounds of 2, at most 12), stopping when their compromise meets the lab
# restitution within 3 % with a small enough uncertainty; then the same verification.
#   calibrate run studies/drop_restitution_adaptive.yaml
#   .venv/bin/python benchmarks/bench_adaptive_drop.py     # runs to a verified calibration, both ways
name: drop restitution of cotton seed on steel (Study A), adaptive design
seed: 20240501
output: results/drop_restitution_adaptive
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
  adaptive: {initial: 6, batch: 2, max_runs: 12}
  verification:
    replicates: 5
    alpha: 0.05
    test: welch
