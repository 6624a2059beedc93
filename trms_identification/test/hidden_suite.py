"""The hidden-effect suite shared by the open-loop, closed-loop, parameter and outside-vocabulary test files."""

from __future__ import annotations

from collections import Counter

from hidden_effects import KINDS, PARAMETER_TRUTH, channel_of, make_case, parameters_close

from trms_identification.diagnosis import diagnose
from trms_sim.params import default_params


def _truth_keys(case) -> set[tuple[str, str]]:
    """What a right diagnosis names: each hidden effect with its channel, and ``parameter`` on the channel
    of each wrong parameter group."""
    keys = {(e.name, channel_of(e)) for e in case.effects}
    for channel, names in PARAMETER_TRUTH.values():
        if any(n in case.factors for n in names):
            keys.add(("parameter", channel))
    return keys


def _named_parameters_close(case, findings, rel: float = 0.2) -> bool:
    """Every parameter a ``parameter`` finding reports within ``rel`` of its true value."""
    nominal = default_params().as_dict()
    for f in findings:
        if f.effect != "parameter":
            continue
        for name, entry in f.parameters.items():
            true = nominal[name] * case.factors.get(name, 1.0)
            if abs(entry["value"] - true) > rel * abs(true):
                return False
    return True


def run_suite(seeds: range, excitation: str, duration_s: float = 120.0, *, min_named: float = 0.95,
              min_recovered: float | None = None, max_vocabulary_false: int = 0, **case_options) -> None:
    """Diagnose every case; print the confusion matrix; assert the rates: at least ``min_named`` of the
    cases with a cause named with channel and ``min_recovered`` (default: the same) also with every
    parameter within 20 %, no finding in a clean case (outside the vocabulary: no vocabulary name), and
    at most ``max_vocabulary_false`` cases without a hidden effect given a vocabulary name. The issue's
    target is 0.95 and 0 everywhere; a suite that asserts less states the gap it measured."""
    confusion: Counter = Counter()
    named, recovered, clean_ok, with_cause, clean, lines = 0, 0, 0, 0, 0, []
    vocabulary_false, outside = 0, case_options.get("outside", "")
    for seed in seeds:
        case = make_case(seed, excitation, duration_s, **case_options)
        d = diagnose(case.data)  # sees the data only
        hidden = _truth_keys(case)
        found = {(f.effect, f.channel): f for f in d.findings}
        for k in hidden:
            confusion[(k[0], k[0] if k in found else "none")] += 1
        for k in found:
            if k not in hidden:
                confusion[("none" if not hidden else "(extra)", k[0])] += 1
        if not case.effects and any(f.effect != "parameter" for f in d.findings):
            vocabulary_false += 1
        truth = f"hidden {sorted(hidden)}" + (f" + {outside} (outside the vocabulary)" if outside else "") + (
            f" factors {', '.join(f'{k} {v:.2f}' for k, v in sorted(case.factors.items()))}" if case.factors else "")
        lines.append(f"  seed {seed}: {truth} -> {d.verdict} {sorted(found)}")
        if not hidden:
            clean += 1
            ok = not found if not outside else all(f.effect == "parameter" for f in d.findings)
            clean_ok += ok
            confusion[("none", "none")] += not found
            continue
        with_cause += 1
        if set(found) == hidden:
            named += 1
            recovered += (all(parameters_close(e, found[(e.name, channel_of(e))].parameters) for e in case.effects)
                          and _named_parameters_close(case, d.findings))
    labels = ["none", *KINDS, "parameter"]
    print(f"\nhidden-effect suite ({excitation}, {duration_s:g} s, {case_options}): {with_cause} cases with a cause, {clean} clean")
    print("confusion (rows: hidden, columns: named)")
    print(" " * 18 + " ".join(f"{c[:8]:>8s}" for c in labels))
    for r in [*labels, "(extra)"]:
        row = [confusion[(r, c)] for c in labels]
        if any(row):
            print(f"{r:>18s}" + " ".join(f"{v:8d}" for v in row))
    print("\n".join(lines))
    print(f"named with channel: {named}/{with_cause}; parameters within 20 %: {recovered}/{with_cause}; "
          f"clean cases right: {clean_ok}/{clean}; vocabulary effect named without one hidden: {vocabulary_false}")
    assert named >= min_named * with_cause
    assert recovered >= (min_named if min_recovered is None else min_recovered) * with_cause
    assert clean_ok >= clean - max_vocabulary_false
    assert vocabulary_false <= max_vocabulary_false
