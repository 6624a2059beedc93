"""Test order for make test's CPU-bound session: the longest tests first.

That session runs with ``--dist worksteal``: each worker starts on its half of the collection and an idle one
takes tests from the end of the other's queue, so the longest tests go first and the short ones fill in at
the end (longest processing time first, the classic rule for two machines). The weights are seconds measured
on this machine (``--durations``); a stale figure changes only the order, never a result.
"""

from __future__ import annotations

#: Measured seconds of the longest tests (make test's CPU-bound session, 2 workers, from a fresh clone on
#: this machine: ``--durations=12`` of a5e486d's run).
LONGEST = {
    "test_ident_hidden_parameters_closed_loop.py::test_wrong_parameters_alone_are_named_as_parameter_findings": 594,
    "test_ident_hidden_parameters_closed_loop_effect_b.py::test_wrong_parameters_and_one_effect_are_told_apart_second_half": 380,
    "test_ident_hidden_closed_loop.py::test_diagnosis_names_hidden_effects_under_closed_loop_excitation": 285,
    "test_ident_hidden_parameters_closed_loop_effect.py::test_wrong_parameters_and_one_effect_are_told_apart": 235,
    "test_ident_hidden_open_loop.py::test_diagnosis_names_hidden_effects_under_open_loop_excitation": 218,
    "test_ident_hidden_outside.py::test_noisy_records_with_wrong_parameters_and_an_effect": 150,
    "test_ident_hidden_parameters_open_loop.py::test_wrong_parameters_alone_are_named_under_open_loop_excitation": 98,
    "test_ident_hidden_parameters_open_loop.py::test_wrong_parameters_and_one_effect_under_open_loop_excitation": 93,
    "test_ident_hidden_outside.py::test_an_amplifier_saturating_below_the_range_is_never_given_a_vocabulary_name": 64,
    "test_ident_hidden_outside.py::test_an_encoder_scale_error_is_never_given_a_vocabulary_name": 60,
    "test_ident_hidden_outside.py::test_short_records_with_wrong_parameters_and_an_effect": 50,
    "test_control_study.py::test_tuned_iopid_rows_score_at_least_the_thesis_gains_inside_its_box": 49,
}


def pytest_collection_modifyitems(items) -> None:
    """The tests of LONGEST first, longest first; every other test after them, in collection order."""
    def weight(item) -> int:
        return LONGEST.get(item.nodeid.rsplit("/", 1)[-1], 0)

    items.sort(key=lambda item: -weight(item))  # stable: the rest keep their order
