# Calibrated parameters of study 'bare cotton seed, crushing force (Study A)' (studies/cottonseed_crush.yaml), master seed 71.
# Calibrated and verified: at D = 9.973e+08 N/m^3, E = 6.017e+08 N/m^3, H = 0.6848 mm every response is within 3 % of the lab and not significantly different from it (p > 0.05).
# Paste the block into another study's file (lab-test parameter names; units as the study typed them).
#   bond_normal_stiffness: parameter D (D)
#   bond_shear_stiffness: parameter E (E)
#   bond_radius: parameter H (H)
fixed:
  bond_normal_stiffness: 9.97299e+08 N/m^3
  bond_shear_stiffness: 6.01705e+08 N/m^3
  bond_radius: 0.684772 mm
  bond_normal_strength: 4.5 MPa
  bond_shear_strength: 3.0 MPa
