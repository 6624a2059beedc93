# Nominal parameters of the Feedback Instruments 33-220 Twin Rotor MIMO System
# (thesis Table 1.2, from the Feedback manual; shared/spec/trms-model.md).
# A file without `base:` must give every parameter; a file with `base: feedback_33_220`
# starts from this set and replaces only the parameters it names.
name: feedback_33_220
parameters:
  I1: 6.8e-2      # pitch moment of inertia, kg m^2
  I2: 2.0e-2      # yaw moment of inertia, kg m^2
  a1: 0.0135      # main rotor torque, quadratic coefficient, N m
  b1: 0.0924      # main rotor torque, linear coefficient, N m
  a2: 0.02        # tail rotor torque, quadratic coefficient, N m
  b2: 0.09        # tail rotor torque, linear coefficient, N m
  Mg: 0.32        # gravity torque amplitude, N m
  Kgy: 0.05       # gyroscopic coefficient, s/rad
  B1psi: 6.0e-3   # pitch viscous friction, N m s/rad
  B2psi: 1.0e-3   # pitch Coulomb friction, N m (coefficient of sign(dpsi))
  B1phi: 1.0e-1   # yaw viscous friction, N m s/rad
  B2phi: 1.0e-2   # yaw Coulomb friction, N m (coefficient of sign(dphi))
  k1: 1.1         # main motor gain, 1/V
  k2: 0.8         # tail motor gain, 1/V
  T11: 1.1        # main motor time constant (numerator), s
  T10: 1.0        # main motor denominator coefficient, -
  T21: 1.0        # tail motor time constant (numerator), s
  T20: 1.0        # tail motor denominator coefficient, -
  Tp: 2.0         # cross-reaction filter pole time constant, s
  T0: 3.5         # cross-reaction filter zero time constant, s
  kc: -0.2        # cross-reaction gain of the main rotor on yaw, N m
effects: {}
