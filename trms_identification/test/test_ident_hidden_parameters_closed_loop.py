"""Hidden wrong parameters, closed loop (180 s, `closed_loop_calm`: the demo's gains, the beam within its
range): three parameter groups off by 5-30 %. The truth is drawn inside the harness; the diagnosis sees
the data only. (With one vocabulary effect on top: test_ident_hidden_parameters_closed_loop_effect.py, a
file of its own so that the two suites run on two workers.)"""

from hidden_suite import run_suite


def test_wrong_parameters_alone_are_named_as_parameter_findings():
    # measured 8 of 8; seed 107's lighter yaw beside a weaker tail rotor was missed while the yaw inertia's fit
    # stalled at its nominal value (a kink of the windowed cost finer than the Jacobian's step)
    run_suite(range(100, 108), "closed_loop_calm", 180.0, n_effects=0, n_groups=3)
