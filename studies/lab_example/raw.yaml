# SYNTHETIC example raw data for `calibrate lab` (written by make_example.py, seed 20240501).
# Paths are relative to this file.  Run:  calibrate lab studies/lab_example/raw.yaml
name: cotton seed (synthetic example, around Study A)
poisson_ratio: 0.19
axes: axes.csv
density:
  displacement: density.csv
  thousand_seed_mass_g: [71.6, 72.3, 71.1]
  model_void_fraction: 0.1025        # 440 spheres of 0.35 mm fill ~90 % of the seed (Study A: 954 -> 1063)
restitution: drop.csv
friction: tilt.csv
compression:
  file: compression.csv
  fit_range_mm: [0.05, 0.6]
  at_deformation_mm: 0.6
  contours:
    - contour_LT.csv
    - {file: contour_WT.png, pixel_size_mm: 0.01}
piles:
  stacking_angle:
    kind: cone
    photos: [pile_1.png, pile_2.png, pile_3.png, pile_4.png, pile_5.png]
    pixel_size_mm: 0.1
