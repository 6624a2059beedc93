"""Findings: each accepted effect or parameter group with its parameters, its gain on the validation
windows and the evidence in words."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trms_sim.effects import DeadZone, ThrustDrift
from trms_sim.params import PARAMETER_UNITS

from .candidates import PARAMETER_BOUND_LOG, ParameterGroup
from .model import SelectedModel
from .statistics import FEW_WINDOWS, FEW_WINDOWS_FACTOR, ci95, paired_test, wald_p
from .terms import meaning, term_of
from .windows import OUTPUTS, Windows, fits

__all__ = ["Finding", "DEAD_ZONE_MIN_INSIDE", "PITCH_SCALE", "pitch_scale_text", "effect_findings", "group_findings", "note_admission"]

#: Share of the samples inside a dead zone below which its finding says the data shows only its voltage offset.
DEAD_ZONE_MIN_INSIDE = 0.01


@dataclass
class Finding:
    """An accepted effect, parameter group or term."""

    effect: str
    channel: str
    parameters: dict[str, dict[str, Any]]  # name -> {"value": v, "unit": u}
    gain: dict[str, float]  # validation fit points per output, against the model without it
    evidence: str
    p_value: float
    group: str = ""  # the parameter group(s) of a ``parameter`` finding
    at_bound: list[str] = field(default_factory=list)  # its parameters whose factor ended at the search's bound


def _gain(model_y_wo: np.ndarray, win: Windows, val: np.ndarray, y_ext: np.ndarray,
          fit_ext: dict[str, float]) -> tuple[dict[str, float], float, int]:
    """Fit points per output the extended model gains over one without the finding, the paired test's p and the
    number of validation windows it predicts better."""
    fit_wo = fits(win, model_y_wo, val)
    cost_wo = win.costs(model_y_wo[None], val)[0]
    cost_w = win.costs(y_ext[None], val)[0]
    _, p_val = paired_test(cost_wo - cost_w)
    return {o: round(fit_ext[o] - fit_wo[o], 2) for o in OUTPUTS}, p_val, int(np.sum(cost_wo > cost_w))


def _inside_share(win: Windows, rotor: int, threshold_v: float) -> float:
    """Share of the windows' samples with the voltage of rotor column ``rotor`` (a dead zone's ``i``) below
    ``threshold_v`` (V) in size: where a dead zone shows as a dead zone; above it throughout, it acts as a
    voltage offset."""
    return float(np.mean(np.abs(win.u[win.idx][..., rotor]) < threshold_v))


def effect_findings(model: SelectedModel, val: np.ndarray, y_ext: np.ndarray, fit_ext: dict[str, float],
                    y_nom: np.ndarray, cov_all: np.ndarray | None = None) -> list[Finding]:
    """One finding per accepted effect; a missing term as ``term`` with its equation and the library function's
    coefficient (N m per unit), with a 95 % interval from ``cov_all`` (the covariance of every parameter of the
    final refit: the groups' factors, then the effects' continuous parameters in order)."""
    out = []
    win = model.win0
    column = len(model.free)
    for sel in model.effects:
        cand, p, eff = sel.cand, sel.params, sel.effect
        own = [n for n in p if cand.specs[n].continuous]
        first, column = column, column + len(own)
        term = term_of(sel)
        m = model.copy()
        m.effects = [s for s in m.effects if s.effect is not eff]
        y_wo = m.y(val) if (m.effects or m.groups) else y_nom
        gain, p_val, better_in = _gain(y_wo, win, val, y_ext, fit_ext)
        better = max(gain, key=gain.get)
        pars = {k: {"value": round(v, 6), "unit": cand.specs[k].unit} for k, v in p.items()}
        text = (f"{cand.effect} on {cand.channel} ({', '.join(f'{k} = {v:.4g}' for k, v in p.items())}) raises the "
                f"validation fit of {better} by {gain[better]:.1f} points; lower error in "
                f"{better_in} of {val.size} validation windows (p = {p_val:.1g})")
        if isinstance(eff, DeadZone) and (inside := _inside_share(win, eff.i, p["threshold_v"])) < DEAD_ZONE_MIN_INSIDE:
            text += (f"; the {cand.channel} voltage is inside the dead zone in {100 * inside:.2g} % of the samples: the data "
                     f"shows only a voltage offset of {p['threshold_v']:.3g} V (less thrust at the voltages it has), not a threshold; "
                     "a thrust curve that differs at these voltages, or at a single hover a heavier beam, can look the same")
        if isinstance(eff, ThrustDrift):
            record_s = float(win.ds.t[-1] - win.ds.t[0])
            change = float(eff.change_over(record_s))
            way = "falls" if change < 0 else "rises"
            text += f"; the {cand.channel} thrust {way} by {abs(100 * change):.2g} % over the record's {record_s:.0f} s"
            if p.get("saturation_per_min", 0.0) > 0:
                text += f", levelling off with a time constant of {60.0 / p['saturation_per_min']:.0f} s (a motor warming up)"
        if term is not None:
            eq, fname, c = term
            sd = math.sqrt(max(float(cov_all[first, first]), 0.0)) if cov_all is not None and first < cov_all.shape[0] else None
            ci = [float(f"{c - 1.96 * sd:.6g}"), float(f"{c + 1.96 * sd:.6g}")] if sd is not None and math.isfinite(sd) else None
            pars = {fname: {"value": float(f"{c:.6g}"), "ci95": ci, "unit": "N m"}}
            inertia = "I1 d2psi/dt2" if eq == "pitch" else "I2 d2phi/dt2"
            text = (f"a torque missing from the {eq} equation, {meaning(fname)}: {inertia} = ... {c:+.4g} {fname} (N m) raises the "
                    f"validation fit of {better} by {gain[better]:.1f} points; lower error in {better_in} of {val.size} validation "
                    f"windows (p = {p_val:.1g}); no effect of the vocabulary and no parameter group explained it as well")
        out.append(Finding(cand.effect, cand.channel, pars, gain, text, p_val))
    return out


#: The pitch's equation, ``I1 d2psi/dt2 = M1 - Mg sin(psi) - M_Bpsi - Kgy M1 dphi cos(psi)`` with ``M1`` linear in
#: a1 and b1, is the same equation with these six parameters times one factor: a record fixes their ratios only.
PITCH_SCALE = ("a1", "b1", "Mg", "B1psi", "B2psi", "I1")


def pitch_scale_text(factors: dict[str, float]) -> str:
    """The sentence a finding on :data:`PITCH_SCALE`'s parameters carries (``factors``: its parameters' factors on
    the nominal values): the equivalent account with the main rotor at its nominal thrust, where the finding moves
    the main rotor's thrust, or the common factor no record fixes."""
    if "a1" in factors:
        k = math.sqrt(factors["a1"] * factors.get("b1", factors["a1"]))
        return (f"; the pitch's equation is the same with a1, b1, Mg, B1psi, B2psi and I1 times one factor: the record is "
                f"as well that of a main rotor of nominal thrust with the beam's gravity, inertia and pitch friction "
                f"x {1.0 / k:.3g} (no record tells these apart)")
    return ("; the pitch's equation is the same with a1, b1, Mg, B1psi, B2psi and I1 times one factor: the record fixes "
            "their ratios only, these values with the main rotor's thrust as the extended model has it")


def group_findings(model: SelectedModel, cov: np.ndarray, val: np.ndarray, y_ext: np.ndarray, fit_ext: dict[str, float],
                   y_nom: np.ndarray, alpha: float) -> list[Finding]:
    """One finding per accepted group; groups whose factors the data cannot tell apart (correlation of
    the estimates above 0.9) are one finding that says so."""
    if not model.groups:
        return []
    index, j = {}, 0
    for g in model.groups:
        index[g.name] = list(range(j, j + len(g.free)))
        j += len(g.free)
    sd = np.sqrt(np.maximum(np.diag(cov), 1e-30))
    corr = cov / np.outer(sd, sd)
    x = model.x

    def alone(g: ParameterGroup) -> bool:  # the group's own factors off the nominal ones, whatever the others are
        i = index[g.name]
        return wald_p(x[i], cov[np.ix_(i, i)]) < alpha

    def confused(a: ParameterGroup, b: ParameterGroup) -> bool:
        return np.max(np.abs(corr[np.ix_(index[a.name], index[b.name])])) > 0.9 and not (alone(a) and alone(b))

    clusters: list[list[ParameterGroup]] = []
    for g in model.groups:
        home = next((c for c in clusters if any(confused(g, o) for o in c)), None)
        if home is None:
            clusters.append([g])
        else:
            home.append(g)
    base = model.win0.params.as_dict()
    out = []
    for cluster in clusters:
        m = model.at_nominal(cluster)
        m.groups = [g for g in m.groups if g not in cluster]
        y_wo = m.y(val) if (m.effects or m.groups) else y_nom
        gain, p_val, better_in = _gain(y_wo, model.win0, val, y_ext, fit_ext)
        pars, edge = {}, []
        for g in cluster:
            for i, tup in zip(index[g.name], g.free):
                for n in tup:
                    ci = ci95(base[n], x[i], sd[i])
                    pars[n] = {"value": float(f"{base[n] * math.exp(x[i]):.6g}"), "nominal": base[n],
                               "ci95": [float(f"{v:.6g}") for v in ci] if ci else None, "unit": PARAMETER_UNITS[n]}
                    if abs(x[i]) > 0.99 * PARAMETER_BOUND_LOG:
                        edge.append(n)
        better = max(gain, key=gain.get)
        what = " and ".join(g.name.replace("_", " ") for g in cluster)
        # the values, their nominal ones and intervals are the finding's parameters (the report's column beside)
        unbounded = [n for n, v in pars.items() if not v["ci95"]]
        text = f"{what} at the fitted values raise{'' if len(cluster) > 1 else 's'} the validation fit of {better} by " \
               f"{gain[better]:.1f} points; lower error in {better_in} of {val.size} validation windows (p = {p_val:.1g})"
        if unbounded:
            text += f"; {', '.join(unbounded)} not bounded by the data (no 95 % interval)"
        if edge:
            text += (f"; {', '.join(edge)} ended at the search's bound (x/÷ {math.exp(PARAMETER_BOUND_LOG):g} of the nominal value): "
                     "the kind of change is indicated, the value is not a physical estimate")
        scaled = {n: v["value"] / base[n] for n, v in pars.items() if n in PITCH_SCALE}
        if scaled:
            text += pitch_scale_text(scaled)
        if len(cluster) > 1:
            r = max(float(np.max(np.abs(corr[np.ix_(index[a.name], index[b.name])]))) for a in cluster for b in cluster if a is not b)
            text += f"; the data cannot tell these groups apart (correlation of the estimates {r:.2f}): one finding"
        out.append(Finding("parameter", cluster[0].channel, pars, gain, text, p_val, group="+".join(g.name for g in cluster),
                           at_bound=edge))
    return out


def note_admission(findings: list[Finding], tested: list[dict[str, Any]], path: int, alpha: float) -> None:
    """Say in a finding's evidence when it was accepted by the test over both folds, or by the few windows it
    changes (:func:`statistics.few_windows_vouch`): its validation windows alone (a short record: three windows
    cannot go below p = 0.125) do not pass, which the p of the evidence, taken after the final refit, would leave
    unexplained."""
    def key(t: dict[str, Any]) -> str:
        return f"parameter:{t['group']}" if t["effect"] == "parameter" else f"{t['effect']}:{t['channel']}"

    for f in findings:
        if f.p_value < alpha:
            continue
        keys = {f"parameter:{g}" for g in f.group.split("+")} if f.effect == "parameter" else {f"{f.effect}:{f.channel}"}
        mine = [t for t in tested if t.get("path", 1) == path and t["folds"] == 2 and key(t) in keys]
        p = [t["p_value"] for t in mine if t["p_value"] < alpha]
        if p:
            f.evidence += (f"; accepted by the test over both folds (fitted on either half of the windows, judged on "
                           f"the other: p = {min(p):.2g})")
        elif any(t.get("few_windows") for t in mine):
            f.evidence += (f"; accepted by the few windows it changes ({FEW_WINDOWS} or fewer, too few for the test "
                           f"over windows to pass: each better by {FEW_WINDOWS_FACTOR:g} times the noise's cost of a "
                           f"window or more, as a fit on the other half of the windows predicts it)")
