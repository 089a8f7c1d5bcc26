# Calibrated parameters of study 'quickstart - drop and cylinder lift, two parameters against two lab tests (reduced)' (studies/quickstart.yaml), master seed 1.
# Calibrated and verified: at e_sw = 0.4625, B = 0.3733 every response is within 3 % of the lab and not significantly different from it (p > 0.05).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   restitution_seed_wall: parameter e_sw (e_sw)
#   friction_seed_seed: parameter B (B)
fixed:
  restitution_seed_wall: 0.462455
  friction_seed_seed: 0.373343
  restitution_seed_seed: 0.2694
  rolling_friction_seed_seed: 0.212
  friction_seed_wall: 0.51
  rolling_friction_seed_wall: 0.21
