"""The hidden-cause suites, one test per case: the truth is drawn inside the test from the case's seed (effects,
wrong parameters, a cause outside the vocabulary), the data simulated with noise and quantisation, and the
diagnosis sees the data only. Each case records what it named; the confusion table of every suite is printed
at the end of the session (conftest.py). The suites and their known misses: hidden_suite.py."""

from __future__ import annotations

import pytest
from hidden_suite import CHECK_CASES, KNOWN_MISSES, SUITES, case_of, describe, judge

from trms_identification.diagnosis import diagnose


def _cases():
    for name, suite in SUITES.items():
        for seed in suite.seeds:
            marks = [pytest.mark.suite, pytest.mark.cost(suite.duration_s * (1 + suite.options.get("n_groups", 0)))]
            if CHECK_CASES.get(name) == seed:
                marks.append(pytest.mark.check)
            if (name, seed) in KNOWN_MISSES:
                marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_MISSES[(name, seed)]))
            yield pytest.param(name, seed, marks=marks, id=f"{name}-{seed}")


@pytest.mark.parametrize(("suite", "seed"), list(_cases()))
def test_the_diagnosis_names_the_hidden_causes_and_nothing_else(suite, seed, record_property):
    case = case_of(suite, seed)
    d = diagnose(case.data)  # sees the data only
    findings = [{"effect": f.effect, "channel": f.channel, "parameters": f.parameters} for f in d.findings]
    result = judge(case, findings)
    record_property("hidden_suite", {"suite": suite, "seed": seed, "ok": result["ok"], "rows": result["rows"],
                                     "verdict": d.verdict})
    print(f"{suite} seed {seed}: {describe(case)} -> {d.verdict} {result['named']}")
    assert result["ok"], f"{describe(case)}: named {result['named']}"
