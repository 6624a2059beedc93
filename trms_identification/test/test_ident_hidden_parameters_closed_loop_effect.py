"""Hidden wrong parameters and one vocabulary effect, closed loop (180 s, `closed_loop_calm`): two
parameter groups off by 5-30 % and one effect on top, seeds 108-111 (112-115 in the file beside, so that
the two halves run on two cores). The truth is drawn inside the harness; the diagnosis sees the data only."""

from hidden_suite import run_suite


def test_wrong_parameters_and_one_effect_are_told_apart():
    # measured 4 of 4. Seed 109's tail dead zone beside a weaker tail rotor is found since the joint fit also
    # starts halfway between the nominal and the accepted thrust gain
    run_suite(range(108, 112), "closed_loop_calm", 180.0, n_effects=1, n_groups=2)
