# Study A's crush protocol (docs/sources.md): a bonded 0.35 mm-element seed (fcc fill of the
# 9.32 x 5.00 x 4.57 mm ellipsoid, 459 elements) compressed lying flat between steel plates at
# 1 mm/s (the source's simulation speed); the force at 2 mm is the crushing force.
#   calibrate check studies/cottonseed_crush.yaml
#   calibrate run studies/cottonseed_crush.yaml --workers 2
# Box-Behnken on D, E, H (15 runs, 3 centre points), quadratic with ANOVA, NSGA-II target
# matching of 71.1 N, 2 verification runs (identical: a lattice seed).  H is the bonded-disk
# radius (the reading that fits the source's trends; dem/labtests/compression.py explains
# why).  A full-resolution run
# at real masses takes 572 s on one core, with density_scaling 100 (mass scaling, the usual
# quasi-static speed-up; gravity / 100 keeps the seed's weight) 68.5 s, and the force at 2 mm
# moves by 0.002 % (kinetic energy / platen work 4e-6): benchmarks/bench_crush.py.
name: bare cotton seed, crushing force (Study A)
description: >
  Study A's calibration of the parallel-bond normal and shear stiffness and the bond radius
  against the single-seed crushing force at 2 mm (71.1 N).
seed: 71
output: results/cottonseed_crush
material:
  name: bare cotton seed (Xinluzao 84)
  length_mm: 9.32
  width_mm: 5.00
  thickness_mm: 4.57
  density_kg_m3: 954
  shear_modulus_mpa: 13.2
  poisson: 0.19
walls:
  steel: {density_kg_m3: 7800, shear_modulus_mpa: 79000, poisson: 0.3}
labtest:
  name: compression
  wall: steel
  # fcc (459 elements of 0.35 mm, touching, as the source's 440), the mean seed in every run
  # as in the source (a lattice: replicates are identical).  Drawing each run's seed volume
  # as the lab's vary (seed_volume_cv: 0.127) spread the runs by +/- 9.5 N, so the
  # Box-Behnken's quadratic was not significant (p = 0.058) and its optimum re-ran 5.7 % off;
  # a random close packing (397 elements, fewer bonded neighbours) gave 10-29 N over the
  # whole design against 71.1 N (docs/validation/cottonseed_crush/).
  settings: {packing: fcc}
  responses: [crushing_force]
fidelity: reduced             # the compression preset: density_scaling 100
measurements:
  crushing_force: {mean: 71.1, sd: 3.0, n: 20}      # SPEC: mean of 20; the source gives no sd (3 N assumed)
parameters:
  - {name: D, description: bond normal stiffness per unit area, maps_to: bond_normal_stiffness, unit: N/m^3, low: 7.0e8, high: 1.4e9}
  - {name: E, description: bond shear stiffness per unit area, maps_to: bond_shear_stiffness, unit: N/m^3, low: 5.0e8, high: 1.0e9}
  - {name: H, description: bond (bonded-disk) radius, maps_to: bond_radius, unit: mm, low: 0.4, high: 0.8}
fixed:
  bond_normal_strength: "4.5 MPa"   # F: middle of Study A's range
  bond_shear_strength: "3.0 MPa"    # G: middle of Study A's range
stages:
  response_surface:
    design: bbd
    factors: [D, E, H]
    center: 3
  surrogate: {kind: quadratic, model: full}
  optimization:
    objectives:
      - {response: crushing_force, kind: relative_error}
    population: 200
    generations: 600
    compromise: minimax
  verification:
    replicates: 2      # the mean seed on a lattice: re-runs are identical
    alpha: 0.05
    test: welch
