# Study A's published tables analysed from CSV, no DEM run: the DOE package's part of the job.
#   calibrate run studies/studyA_published_tables.yaml
# Screening: the Plackett-Burman stacking-angle table with the responses re-paired to the rows
# (SPEC: the printed order reproduces none of the published effects; studies/data/ says how).
# Response surface: the Box-Behnken stacking-angle table; the target angle 24.92 deg is met
# along a curve inside the source's box 0.2 <= A <= 0.25, 0.35 <= B <= 0.4 at F = 5e6 Pa.
name: Study A published stacking-angle tables (from CSV)
description: >
  Plackett-Burman screening and Box-Behnken response surface of Study A's stacking angle,
  read from the published tables (results of another DEM code); full quadratic with ANOVA in
  coded units, Gaussian process, and the parameter set that meets the lab angle.
seed: 1
output: results/studyA_published_tables
measurements:
  angle: {mean: 24.92, sd: 0.5, n: 5}      # SPEC: 5 repeats; the source gives no sd (0.5 assumed)
labtest:
  responses: [angle]
parameters:
  - {name: A, description: seed-seed restitution, unit: "-", low: 0.19, high: 0.38}
  - {name: B, description: seed-seed sliding friction, unit: "-", low: 0.23, high: 0.46}
  - {name: C, description: seed-seed rolling friction, unit: "-", low: 0.13, high: 0.26}
  - {name: D, description: bond normal stiffness per unit area, unit: N/m^3, low: 7.0e8, high: 1.4e9}
  - {name: E, description: bond shear stiffness per unit area, unit: N/m^3, low: 5.0e8, high: 1.0e9}
  - {name: F, description: bond critical normal stress, unit: Pa, low: 3.0e6, high: 6.0e6}
  - {name: G, description: bond critical shear stress, unit: Pa, low: 2.0e6, high: 4.0e6}
  - {name: H, description: bond radius, unit: mm, low: 0.4, high: 0.8}
stages:
  screening:
    runs: 12
    factors: [A, B, C, D, E, F, G, H]
    alpha: 0.05
    data: data/studyA_pb_angle_repaired.csv
  response_surface:
    design: bbd
    factors: [A, B, F]
    center: 3
    ranges: {A: [0.2, 0.3], B: [0.3, 0.4], F: [4.0e6, 6.0e6]}
    data: data/studyA_bbd_angle.csv
  surrogate: {kind: quadratic, model: full}
  optimization:
    objectives:
      - {response: angle, kind: relative_error}
    population: 200
    generations: 600
    seed: 1
    compromise: minimax
    bounds: {A: [0.2, 0.25], B: [0.35, 0.4], F: 5.0e6}   # F held at 5e6 Pa, as the source
