"""Hidden wrong parameters and one vocabulary effect, closed loop (180 s, `closed_loop_calm`), seeds 112-115
(the first half is in test_ident_hidden_parameters_closed_loop_effect.py). The truth is drawn inside the
harness; the diagnosis sees the data only."""

from hidden_suite import run_suite


def test_wrong_parameters_and_one_effect_are_told_apart_second_half():
    # measured 4 of 4, asserted 3 of 4: seed 112 (a main backlash of 0.53 V beside a faster main rotor and a
    # 23 % heavier beam) is found by the second search path (the first took gravity and the cross reaction,
    # 177 times the noise and 8 % of the nominal validation cost left), but its heavier beam comes out as a
    # lighter one with a weaker main rotor and less pitch friction (I1, a1 and b1, B1psi each 19 % low) rather
    # than gravity: within the 20 % by a hair, so not asserted
    run_suite(range(112, 116), "closed_loop_calm", 180.0, n_effects=1, n_groups=2, min_named=0.75)
