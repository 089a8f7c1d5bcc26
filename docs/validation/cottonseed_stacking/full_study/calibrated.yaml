# Calibrated parameters of study 'bare cotton seed, stacking angle (Study A)' (studies/cottonseed_stacking.yaml), master seed 84.
# Calibrated and verified: at B = 0.2824, C = 0.1188 every response is within 3 % of the lab and not significantly different from it (p > 0.05).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   friction_seed_seed: parameter B (B)
#   rolling_friction_seed_seed: parameter C (C)
#   restitution_seed_seed: parameter A (A), held at 0.285 in every run
fixed:
  friction_seed_seed: 0.282409
  rolling_friction_seed_seed: 0.11884
  restitution_seed_seed: 0.285
  restitution_seed_wall: 0.46
  friction_seed_wall: 0.51
  rolling_friction_seed_wall: 0.21
