"""Test order for make test's CPU-bound session: the longest suites first.

That session runs with ``--dist worksteal``: each worker starts on its half of the collection and an idle one
takes tests from the end of the other's queue, so the longest tests go first and the short ones fill in at
the end (longest processing time first, the classic rule for two machines). The weights are seconds measured
on this machine (``--durations``); a stale figure changes only the order, never a result.
"""

from __future__ import annotations

#: Measured seconds of the hidden-effect suites (make test's CPU-bound session, 2 workers).
LONGEST = {
    "test_ident_hidden_parameters_open_loop.py::test_wrong_parameters_and_one_effect_under_open_loop_excitation": 521,
    "test_ident_hidden_parameters_closed_loop_effect_b.py::test_wrong_parameters_and_one_effect_are_told_apart_second_half": 456,
    "test_ident_hidden_closed_loop.py::test_diagnosis_names_hidden_effects_under_closed_loop_excitation": 420,
    "test_ident_hidden_outside.py::test_noisy_records_with_wrong_parameters_and_an_effect": 404,
    "test_ident_hidden_open_loop.py::test_diagnosis_names_hidden_effects_under_open_loop_excitation": 372,
    "test_ident_hidden_parameters_closed_loop.py::test_wrong_parameters_alone_are_named_as_parameter_findings": 348,
    "test_ident_hidden_parameters_closed_loop_effect.py::test_wrong_parameters_and_one_effect_are_told_apart": 290,
    "test_ident_hidden_parameters_open_loop.py::test_wrong_parameters_alone_are_named_under_open_loop_excitation": 206,
    "test_ident_hidden_outside.py::test_an_amplifier_saturating_below_the_range_is_never_given_a_vocabulary_name": 135,
    "test_ident_hidden_outside.py::test_short_records_with_wrong_parameters_and_an_effect": 114,
    "test_ident_hidden_outside.py::test_an_encoder_scale_error_is_never_given_a_vocabulary_name": 109,
}


def pytest_collection_modifyitems(items) -> None:
    """The suites of LONGEST first, longest first; every other test after them, in collection order."""
    def weight(item) -> int:
        return LONGEST.get(item.nodeid.rsplit("/", 1)[-1], 0)

    items.sort(key=lambda item: -weight(item))  # stable: the rest keep their order
