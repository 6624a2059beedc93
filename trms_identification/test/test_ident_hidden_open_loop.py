"""Hidden-effect suite, open-loop excitation: 20 seeded cases (with test_ident_hidden_closed_loop.py, 40)."""

from hidden_suite import run_suite


def test_diagnosis_names_hidden_effects_under_open_loop_excitation():
    run_suite(range(0, 20), "open_loop")
