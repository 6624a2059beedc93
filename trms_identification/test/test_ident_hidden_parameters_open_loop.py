"""Hidden wrong parameters, open loop (120 s): two parameter groups off by 5-30 % alone, and with one
vocabulary effect on top. The truth is drawn inside the harness; the diagnosis sees the data only."""

from hidden_suite import run_suite


def test_wrong_parameters_alone_are_named_under_open_loop_excitation():
    run_suite(range(120, 126), "open_loop", 120.0, n_effects=0, n_groups=2)


def test_wrong_parameters_and_one_effect_under_open_loop_excitation():
    # measured 6 of 6 with every parameter within 20 % (seed 127's main thrust drift beside a 29 % weaker main
    # rotor is fitted jointly with that rotor's thrust gain now, which had soaked it up)
    run_suite(range(126, 132), "open_loop", 120.0, n_effects=1, n_groups=2)
