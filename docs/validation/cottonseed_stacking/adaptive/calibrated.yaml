# Calibrated parameters of study 'bare cotton seed, stacking angle (Study A) (adaptive design)' (studies/cottonseed_stacking_adaptive.yaml), master seed 84.
# Calibrated and verified: at A = 0.2424, B = 0.281, C = 0.1364 every response is within 3 % of the lab and not significantly different from it (p > 0.05).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   restitution_seed_seed: parameter A (A)
#   friction_seed_seed: parameter B (B)
#   rolling_friction_seed_seed: parameter C (C)
fixed:
  restitution_seed_seed: 0.242407
  friction_seed_seed: 0.281036
  rolling_friction_seed_seed: 0.136395
  restitution_seed_wall: 0.46
  friction_seed_wall: 0.51
  rolling_friction_seed_wall: 0.21
