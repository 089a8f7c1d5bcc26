# Calibrated parameters of study 'bare cotton seed, stacking angle (Study A) (adaptive design)' (studies/cottonseed_stacking_adaptive.yaml), master seed 84.
# Calibrated and verified: at A = 0.3329, B = 0.279, C = 0.1499 every response is within 3 % of the lab and not significantly different from it (p > 0.05).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   restitution_seed_seed: parameter A (A)
#   friction_seed_seed: parameter B (B)
#   rolling_friction_seed_seed: parameter C (C)
fixed:
  restitution_seed_seed: 0.332856
  friction_seed_seed: 0.278975
  rolling_friction_seed_seed: 0.149899
  restitution_seed_wall: 0.46
  friction_seed_wall: 0.51
  rolling_friction_seed_wall: 0.21
