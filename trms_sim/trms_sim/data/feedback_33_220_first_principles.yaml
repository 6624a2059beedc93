# The Feedback 33-220 from masses and lengths (thesis Table 1.1) instead of the manual's constants:
# the four mechanical parameters that the parts' masses and lengths give (trms_sim.first_principles,
# made by `python -m trms_sim.first_principles --out ...`; a test checks these values against it),
# everything else from the manual's Table 1.2.
name: feedback_33_220_first_principles
base: feedback_33_220
parameters:
  I1: 0.0552900625       # kg m^2 (manual: 0.068)
  Mg: 0.1908457041708448 # N m (manual: 0.32)
  I2: 0.0559097416666667 # kg m^2 (manual: 0.02)
  B1phi: 0.1099          # N m s/rad (manual: 0.1)
