"""Hidden-effect suite, closed-loop excitation (PID on both axes, set-point steps, a dither): 20 seeded cases.

Closed-loop records are 180 s: the controllers hide much of an effect, and 120 s leave too few
validation windows to tell two effects at once apart from chance."""

from hidden_suite import run_suite


def test_diagnosis_names_hidden_effects_under_closed_loop_excitation():
    run_suite(range(20, 40), "closed_loop", duration_s=180.0)
