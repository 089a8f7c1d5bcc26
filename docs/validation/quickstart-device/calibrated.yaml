# Calibrated parameters of study 'candidate - medium seed box, X7 and X4 against two angles' (docs/validation/quickstart-device/medium_x7_x4.yaml), master seed 1.
# Not calibrated: at X7 = 0.3323, X4 = 0.1556 the DEM re-runs do not match the lab: repose_angle significantly different, outside tolerance (6.5 % off, p = 0.0144); accumulation_angle outside tolerance (t-test does not reject: replicates too spread) (3.9 % off, p = 0.0616).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   friction_seed_seed: parameter X7 (X7)
#   friction_seed_wall: parameter X4 (X4)
fixed:
  friction_seed_seed: 0.33227
  friction_seed_wall: 0.155601
  restitution_seed_seed: 0.4
  restitution_seed_wall: 0.4
  rolling_friction_seed_seed: 0.09
  rolling_friction_seed_wall: 0.25
