# Masses and lengths of the Feedback 33-220 TRMS: the thesis's Table 1.1 (from the manual [24]).
# trms_sim.first_principles turns them into the pitch and yaw inertias, the gravity torque and the yaw
# friction of the nominal model; write your rig's own to start a calibration from a tape measure and a scale.
name: feedback_33_220_geometry
geometry:
  m_m: 0.0145     # kg, beam part holding the main rotor
  m_mr: 0.228     # kg, main rotor
  m_ms: 0.225     # kg, main shield
  m_t: 0.0155     # kg, beam part holding the tail rotor
  m_tr: 0.206     # kg, tail rotor
  m_ts: 0.162     # kg, tail shield
  m_cb: 0.068     # kg, counterweight
  m_b: 0.022      # kg, counterweight beam
  l_m: 0.24       # m, main part of the beam
  l_t: 0.25       # m, tail part of the beam
  l_cb: 0.13      # m, counterweight to pivot
  l_b: 0.13       # m, counterweight beam
  r_ms: 0.155     # m, main shield radius
  r_ts: 0.10      # m, tail shield radius
  k_h: 0.1099     # N m s/rad, yaw friction
  g: 9.81         # m/s^2
