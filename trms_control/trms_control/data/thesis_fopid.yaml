# FOPID gains and orders printed in the thesis (Tables 4.3 elevation and 4.5 azimuth). The tables
# print no step figures; the text quotes a few overshoots (section 4.3), kept in `quoted_overshoot_pct`.
# Columns: [tuner, criterion, Kp, Ki, Kd, lambda, mu]
# Assumptions, said where they are used:
# - Table 4.3 lost its mu column in the text: mu = 1 (an integer-order derivative) is assumed.
# - Table 4.5, GA-IAE prints Kd as "0.0.0992": read as 0.0992.
# - Several printed values lie outside the thesis's own bounds (Table 4.1: Kp <= 0.01, Ki, Kd <= 0.1):
#   GA elevation Kp 0.0665-0.0925, GA azimuth ITSE Kp 0.0991. They are recomputed as printed.
assumed_mu_table_4_3: 1.0
rows:
  elevation:                      # Table 4.3 (mu missing: assumed 1.0)
    - [GA, ITSE, 0.0806, 0.0192, 0.0312, 0.8749, null]
    - [GA, ITAE, 0.0665, 0.0067, 0.0322, 1.0097, null]
    - [GA, ISE, 0.0870, 0.00387, 0.0388, 0.5742, null]
    - [GA, IAE, 0.0925, 0.0097, 0.0192, 1.0284, null]
    - [PSO, ITSE, 0.0028, 0.0127, 0.0086, 0.9021, null]
    - [PSO, ITAE, 0.0086, 0.0062, 0.0084, 1.0251, null]
    - [PSO, ISE, 0.0080, 0.0944, 0.0386, 0.2018, null]
    - [PSO, IAE, 0.0099, 0.1000, 0.0379, 0.3714, null]
    - [NM, ITSE, 1.8671e-4, 0.0081, 0.0034, 1.0017, null]
    - [NM, ITAE, 3.6833e-4, 0.0055, 0.0026, 1.0057, null]
    - [NM, ISE, 0.0014, 0.0150, 0.0101, 0.8203, null]
    - [NM, IAE, 5.8010e-4, 0.0059, 0.0027, 1.0128, null]
  azimuth:                        # Table 4.5
    - [GA, ITSE, 0.0991, 0.0019, 0.0382, 1.0353, 1.0635]
    - [GA, ITAE, 0.0097, 0.0638, 0.0541, 0.9039, 0.4643]
    - [GA, ISE, 0.0098, 0.0912, 0.0962, 0.2296, 0.6384]
    - [GA, IAE, 0.0100, 0.0781, 0.0992, 0.3642, 0.5566]
    - [PSO, ITSE, 0.0100, 0.0996, 0.1000, 0.4036, 0.6388]
    - [PSO, ITAE, 0.0071, 0.0200, 0.0338, 1.0045, 0.3775]
    - [PSO, ISE, 0.0100, 0.100, 0.100, 0.2311, 0.6457]
    - [PSO, IAE, 0.0100, 0.0956, 0.0977, 0.3325, 0.6667]
    - [NM, ITSE, 0.0100, 0.0051, 0.0211, 1.0210, 0.5201]
    - [NM, ITAE, 0.0083, 0.0013, 0.0077, 1.0040, 0.9640]
    - [NM, ISE, 0.0099, 0.0053, 0.0402, 0.8582, 0.4286]
    - [NM, IAE, 0.0100, 0.0042, 0.0187, 1.0371, 0.5338]
# overshoots the text of section 4.3 quotes for FOPID rows, % (approximate: "about 15 %")
quoted_overshoot_pct:
  elevation: {GA-ITAE: 15.0, PSO-ITSE: 22.0, NM-ITAE: 18.0, NM-IAE: 18.0}
  azimuth: {GA-ISE: 10.0, GA-IAE: 10.0}
