"""Missing torque terms (trms_identification.diagnosis.terms): the proposal by orthogonal matching pursuit, a term
that diverges is no candidate, and the diagnosis on records of the independent truth plant (truth_plant.py) with a
library term hidden alone, beside an effect, on a rig with wrong parameters, and with a torque outside the library."""

from __future__ import annotations

import numpy as np
import pytest
import truth_plant

from trms_identification.datasets import from_columns
from trms_identification.diagnosis import diagnose
from trms_identification.diagnosis.candidates import parameter_groups
from trms_identification.diagnosis.fitting import fit_grid
from trms_identification.diagnosis.model import SelectedModel, with_candidate
from trms_identification.diagnosis.terms import TermCandidate, groups_for_terms, propose
from trms_identification.diagnosis.windows import Windows
from trms_sim import simulate
from trms_sim.params import default_params
from trms_sim.terms import TermTorques


def test_matching_pursuit_picks_the_functions_a_torque_is_made_of():
    """A torque of two of eight functions (noise on it): those two first, their coefficients by least squares."""
    rng = np.random.default_rng(3)
    functions = {f"f{i}": rng.normal(size=4000) + (0.6 * i) * np.sin(np.linspace(0, 20 + i, 4000)) for i in range(8)}
    target = 0.004 * functions["f5"] - 0.0015 * functions["f2"] + rng.normal(0, 2e-4, 4000)
    picked = propose(target, functions, n=3)
    assert {picked[0][0], picked[1][0]} == {"f5", "f2"}
    coef = dict(picked[:2])
    assert coef["f5"] == pytest.approx(0.004, rel=0.05) and coef["f2"] == pytest.approx(-0.0015, rel=0.1)


def _record() -> Windows:
    rng = np.random.default_rng(4)
    u = np.column_stack([np.repeat(rng.uniform(-0.5, 1.8, 40), 100), np.repeat(rng.uniform(-1.2, 1.2, 40), 100)])
    tr = simulate(u, 0.01, substeps=2)
    ds = from_columns("nominal", {"t": tr.t[:-1], "u_main": u[:, 0], "u_tail": u[:, 1], "pitch": tr.pitch[:-1], "yaw": tr.yaw[:-1]})
    return Windows(ds, default_params(), 5.0, False, False)


def test_a_term_whose_every_value_makes_the_model_diverge_is_no_candidate():
    """A yaw 'drag' that pushes (a coefficient of +50 N m per (rad/s)^2 and more): every window's simulation runs
    away, so the fit returns an infinite cost and never a value (it is rejected, never reported)."""
    win = _record()
    est = np.arange(0, win.starts.size, 2)
    cand = TermCandidate(TermTorques, "yaw", {"coefficient": np.array([50.0, 100.0, 200.0])}, {}, "dphi*abs(dphi)", 100.0, 1.0)
    p, cost = fit_grid(win, cand, [], est)
    assert cost == np.inf and set(p) == {"coefficient"}
    sane = TermCandidate(TermTorques, "yaw", {"coefficient": np.array([-0.002, 0.0, 0.002])}, {}, "dphi*abs(dphi)", 0.0, 1.0)
    p, cost = fit_grid(win, sane, [], est)
    assert np.isfinite(cost) and abs(p["coefficient"]) < 0.002  # the record has no such term: the fit stays near 0


def test_a_term_in_a_rotors_own_state_gives_way_to_that_rotors_thrust():
    """A yaw torque in tau2 is the linear half of the tail rotor's thrust curve: on a record of the truth plant whose
    tail rotor is 15 % weaker, a term fitted for it gives way to the tail thrust group (a2 and b2 within 5 %)."""
    data, _ = truth_plant.record(truth_plant.Rig(factors={"a2": 0.85, "b2": 0.85}),
                                 truth_plant.Experiment("open_loop", 120.0, 0.002, 7))
    params = default_params()
    win = Windows(data, params, 5.0, False, False)
    est, val = np.arange(0, win.starts.size, 2), np.arange(1, win.starts.size, 2)
    term = TermCandidate(TermTorques, "yaw", {"coefficient": np.linspace(-0.03, 0.03, 13)}, {}, "tau2", -0.01, 1.0)
    with_term, _fit = with_candidate(SelectedModel(win), term, est)
    assert with_term.effects[0].params["coefficient"] < -0.005  # the term takes the weaker thrust in
    tested: list = []
    out = groups_for_terms(with_term, parameter_groups(data, params), est, val, 0.05, tested, False)
    assert [g.name for g in out.groups] == ["tail_thrust"] and not out.effects, tested
    fitted = out.params()
    assert fitted.a2 == pytest.approx(0.85 * params.a2, rel=0.05) and fitted.b2 == pytest.approx(0.85 * params.b2, rel=0.05)


#: Truth-plant cases of the missing-term kinds that CI runs (the truth drawn inside the test from kind and seed; the
#: diagnosis sees the record only), and those it gets wrong today, with why.
CASES = (("term_effect", 0), ("term_effect", 2), ("term_parameters", 1), ("outside", 2), ("term", 1), ("term_effect", 1),
         ("term", 5), ("term_effect", 4))
KNOWN_MISSES: dict[tuple[str, int], str] = {}


def _cases():
    for kind, seed in CASES:
        marks = [pytest.mark.suite]
        if (kind, seed) in KNOWN_MISSES:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_MISSES[(kind, seed)]))
        yield pytest.param(kind, seed, marks=marks, id=f"{kind}-{seed}")


@pytest.mark.parametrize(("kind", "seed"), list(_cases()))
def test_the_diagnosis_names_a_hidden_term_of_an_independent_rig(kind, seed, record_property):
    case = truth_plant.draw_case(seed, kind)
    d = diagnose(case.data)  # sees the data only
    result = truth_plant.judge(case, d)
    rows = [(key.split(":")[0], key.split(":")[0] if how == "right" else "none") for key, how in result["causes"].items()]
    rows += [("(extra)", key.split(":")[0]) for key in result["false"]]
    record_property("truth_plant", {"suite": f"terms_{kind}", "seed": seed, "ok": result["right"], "rows": rows,
                                    "verdict": d.verdict})
    print(f"{kind} {seed}: {case.describe()} -> {d.verdict} {[(f.effect, f.channel, f.parameters) for f in d.findings]}")
    assert result["right"] and result["honest"] and result["parameters_ok"], f"{case.describe()}: {result}"
