"""Hidden-effect suite, closed-loop excitation (PID on both axes, set-point steps, a dither): 20 seeded cases."""

from hidden_suite import run_suite


def test_diagnosis_names_hidden_effects_under_closed_loop_excitation():
    run_suite(range(20, 40), "closed_loop")
