"""The hidden-cause suites: their cases, how a diagnosis of one is judged, and the confusion table over a suite.

Each case is one test (``test_ident_hidden_suites.py``), drawn inside the test and diagnosed from its data
alone. A case with a cause passes when the diagnosis names every hidden cause on its channel and nothing
else, with every parameter within 20 %; a clean case when it names nothing (with a cause outside the
vocabulary: no vocabulary name). Known misses are expected failures with their reason.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from hidden_effects import KINDS, PARAMETER_TRUTH, channel_of, make_case, parameters_close

from trms_sim.params import default_params


@dataclass(frozen=True)
class Suite:
    """A family of cases: their seeds, the excitation, the record length and what ``make_case`` draws."""

    seeds: range
    excitation: str
    duration_s: float
    options: dict[str, Any] = field(default_factory=dict)
    description: str = ""


SUITES = {
    "open_loop": Suite(range(0, 20), "open_loop", 120.0, {}, "none, one or two effects, held random voltages"),
    "closed_loop": Suite(range(20, 40), "closed_loop", 180.0, {}, "the same under PID on both axes; both loops saturate and the "
                         "beam loops over"),
    "parameters_open_loop": Suite(range(120, 126), "open_loop", 120.0, dict(n_effects=0, n_groups=2), "two groups off by 5-30 %"),
    "parameters_open_loop_effect": Suite(range(126, 132), "open_loop", 120.0, dict(n_effects=1, n_groups=2),
                                         "two groups off and one effect"),
    "parameters_closed_loop": Suite(range(100, 108), "closed_loop_calm", 180.0, dict(n_effects=0, n_groups=3),
                                    "three groups off, the demo's gains, the beam within its range"),
    "parameters_closed_loop_effect": Suite(range(108, 116), "closed_loop_calm", 180.0, dict(n_effects=1, n_groups=2),
                                           "two groups off and one effect"),
    "saturation": Suite(range(140, 143), "open_loop", 120.0, dict(n_effects=0, outside="saturation"),
                        "an amplifier saturating at 1.2-1.6 V (outside the vocabulary)"),
    "encoder_scale": Suite(range(143, 146), "closed_loop_calm", 180.0, dict(n_effects=0, outside="encoder_scale"),
                           "a pitch encoder's scale off by 10-20 % (outside the vocabulary)"),
    "short": Suite(range(146, 150), "closed_loop_calm", 90.0, dict(n_effects=1, n_groups=1), "90 s, one group and one effect"),
    "noisy": Suite(range(150, 154), "closed_loop_calm", 180.0, dict(n_effects=1, n_groups=2, noise_rad=0.005),
                   "5 mrad of noise, two groups and one effect"),
}
#: Cases the diagnosis gets wrong today, with why (expected failures: a fix shows as an unexpected pass).
KNOWN_MISSES = {
    ("noisy", 153): "the tail rotor 9 % stronger stays inside the tail asymmetry's backward gain (they keep their product) and "
                    "the yaw inertia 9 % low is lost in 5 mrad (the truth predicts the validation windows 0.5 % better)",
    ("parameters_closed_loop_effect", 112): "the pitch friction 20 % high moves the calm closed loop's pitch by 1.4 times the "
                                            "1 mrad noise (RMS over 5 s windows from the true state, 5 of 34 windows above "
                                            "it): beside the main backlash and thrust, named exactly, its trial gains -2 %",
}
#: One case of each suite for the fast tier (make check): the quickest to diagnose.
CHECK_CASES = {"open_loop": 2, "closed_loop": 23, "parameters_open_loop": 124, "parameters_open_loop_effect": 126,
               "parameters_closed_loop": 104, "parameters_closed_loop_effect": 115, "saturation": 140, "encoder_scale": 145,
               "short": 149, "noisy": 151}


def truth_keys(case) -> set[tuple[str, str]]:
    """What a right diagnosis names: each hidden effect with its channel, and ``parameter`` on the channel
    of each wrong parameter group."""
    keys = {(e.name, channel_of(e)) for e in case.effects}
    for channel, names in PARAMETER_TRUTH.values():
        if any(n in case.factors for n in names):
            keys.add(("parameter", channel))
    return keys


def _named_parameters_close(case, findings: list[dict[str, Any]], rel: float = 0.2) -> bool:
    """Every parameter a ``parameter`` finding reports within ``rel`` of its true value."""
    nominal = default_params().as_dict()
    for f in findings:
        if f["effect"] != "parameter":
            continue
        for name, entry in f["parameters"].items():
            true = nominal[name] * case.factors.get(name, 1.0)
            if abs(entry["value"] - true) > rel * abs(true):
                return False
    return True


def judge(case, findings: list[dict[str, Any]]) -> dict[str, Any]:
    """How a diagnosis's findings (``effect``, ``channel``, ``parameters``) of a case did: ``ok`` and the rows
    of the confusion table (hidden cause -> what was named)."""
    hidden = truth_keys(case)
    found = {(f["effect"], f["channel"]): f for f in findings}
    rows = [(k[0], k[0] if k in found else "none") for k in sorted(hidden)]
    rows += [("none" if not hidden else "(extra)", k[0]) for k in sorted(found) if k not in hidden]
    if not hidden:
        outside = bool(case.outside)
        ok = all(f["effect"] == "parameter" for f in findings) if outside else not findings
        if not findings:
            rows.append(("none", "none"))
    else:
        ok = (set(found) == hidden and _named_parameters_close(case, findings)
              and all(parameters_close(e, found[(e.name, channel_of(e))]["parameters"]) for e in case.effects))
    return {"ok": ok, "rows": rows, "hidden": sorted(hidden), "named": sorted(found)}


def case_of(suite: str, seed: int):
    """The case ``seed`` of ``suite``, drawn from its seed."""
    s = SUITES[suite]
    return make_case(seed, s.excitation, s.duration_s, **s.options)


def describe(case) -> str:
    truth = f"hidden {sorted(truth_keys(case))}" + (f" + {case.outside} (outside the vocabulary)" if case.outside else "")
    if case.factors:
        truth += f" factors {', '.join(f'{k} {v:.2f}' for k, v in sorted(case.factors.items()))}"
    return truth


def confusion_table(rows: list[tuple[str, str]]) -> str:
    """The confusion matrix (rows: hidden, columns: named) of a suite's cases."""
    confusion = Counter(rows)
    labels = ["none", *KINDS, "parameter", "term"]
    labels = [c for c in labels if any(r == c or n == c for r, n in confusion)] or ["none"]
    lines = [" " * 18 + " ".join(f"{c[:8]:>8s}" for c in labels)]
    for r in [*labels, "(extra)"]:
        row = [confusion[(r, c)] for c in labels]
        if any(row):
            lines.append(f"{r:>18s}" + " ".join(f"{v:8d}" for v in row))
    return "\n".join(lines)
