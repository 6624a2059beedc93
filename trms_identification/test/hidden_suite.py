"""The hidden-effect suite shared by the open-loop and the closed-loop test files."""

from __future__ import annotations

from collections import Counter

from hidden_effects import KINDS, channel_of, make_case, parameters_close

from trms_identification.diagnose import diagnose


def run_suite(seeds: range, excitation: str, duration_s: float = 120.0) -> None:
    """Diagnose every case; print the confusion matrix; assert the issue's rates."""
    confusion: Counter = Counter()
    named, recovered, clean_ok, with_effect, clean, lines = 0, 0, 0, 0, 0, []
    for seed in seeds:
        case = make_case(seed, excitation, duration_s)
        d = diagnose(case.data)  # sees the data only
        hidden = {(e.name, channel_of(e)) for e in case.effects}
        found = {(f.effect, f.channel): f for f in d.findings}
        for e in case.effects:
            confusion[(e.name, next((k[0] for k in found if k[0] == e.name), "none"))] += 1
        for k in found:
            if k not in hidden:
                confusion[("none" if not hidden else "(extra)", k[0])] += 1
        if not case.effects:
            clean += 1
            clean_ok += not found
            confusion[("none", "none")] += not found
            continue
        with_effect += 1
        if set(found) == hidden:
            named += 1
            recovered += all(parameters_close(e, found[(e.name, channel_of(e))].parameters) for e in case.effects)
        lines.append(f"  seed {seed}: hidden {sorted(hidden)} -> {d.verdict} {sorted(found)}")
    labels = ["none", *KINDS]
    print(f"\nhidden-effect suite ({excitation}): {with_effect} cases with effects, {clean} clean")
    print("confusion (rows: hidden, columns: named)")
    print(" " * 18 + " ".join(f"{c[:8]:>8s}" for c in labels))
    for r in [*labels, "(extra)"]:
        row = [confusion[(r, c)] for c in labels]
        if any(row):
            print(f"{r:>18s}" + " ".join(f"{v:8d}" for v in row))
    print("\n".join(lines))
    print(f"named with channel: {named}/{with_effect}; parameters within 20 %: {recovered}/{with_effect}; "
          f"clean cases without a finding: {clean_ok}/{clean}")
    assert named >= 0.95 * with_effect
    assert recovered >= 0.95 * with_effect
    assert clean_ok == clean
