"""Missing terms: a torque that no effect and no parameter has, named as a term of the library
(:mod:`trms_sim.terms`) when the selected model leaves the error above the noise.

Proposals come from the data: the residual torque of each equation, ``I (measured acceleration) - (the
model's torque at the measured state)``, from smoothed derivatives of the measured angles over the
estimation windows, is regressed on the library's functions by orthogonal matching pursuit (greedy:
the function most correlated with what is left, then least squares on every function picked). Each
proposal is then judged as every other candidate is: its coefficient fitted in the windowed
output-error simulation together with everything selected (a grid around the regression's value, then
least squares), accepted by the validation test and beyond a detection limit. A function with the shape
of a parameter or an effect is not in the library's list for its equation, so it is never proposed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from trms_sim.effects import Effect, ParameterSpec, SensorOffset
from trms_sim.model import make_derivative
from trms_sim.terms import TERM_LIBRARY, TermTorques, allowed, evaluate

from .candidates import Candidate, ParameterGroup
from .model import Selected, SelectedModel, axis, with_candidate, without
from .statistics import paired_test
from .windows import OUTPUTS, Windows, gain, rms

__all__ = ["TermCandidate", "TERM_DETECTION_NM", "MAX_TERMS", "TORQUE_EFFECTS", "residual_torques", "propose", "discover",
           "imitated", "replace_torque_effects", "replace_groups", "groups_for_terms", "THRUST_SHAPES"]

#: Smallest RMS torque (N m, over the estimation windows) a term must add to be one. 2 mN m had been the limit; a
#: centrifugal pitch torque of 1.96 mN m beside a stiffening cable (truth-plant term case ``term_effect`` 2: 93 % of
#: the pitch's error, p = 0.001, the pitch left at 6.3 times the noise without it) was named only where a late
#: pitch rate pushed its fit 18 % high; from the angle's rate it is 10 % low and was rejected. The validation test and
#: the 10 % gain are the tests that judge a term; this limit only keeps one from being a torque too small to matter.
TERM_DETECTION_NM = 0.0015
#: At most this many terms, proposed per equation per round.
MAX_TERMS = 2
PROPOSALS_PER_EQUATION = 3


@dataclass(frozen=True)
class TermCandidate(Candidate):
    """One library function on one equation as a candidate (``channel``: ``pitch`` or ``yaw``), its coefficient
    gridded around the regression's value ``scale`` (N m per unit); ``typical`` is the function's RMS over the
    estimation windows, which turns the detection limit in N m into one on the coefficient."""

    function: str = ""
    scale: float = 0.0
    typical: float = 1.0

    @property
    def effect(self) -> str:
        return "term"

    @property
    def key(self) -> str:
        return f"term:{self.channel}:{self.function}"

    @property
    def specs(self) -> dict[str, ParameterSpec]:
        bound = max(20.0 * abs(self.scale), 0.05 / max(self.typical, 1e-6))
        return {"coefficient": ParameterSpec("N m", (-bound, bound), tuple(self.grids["coefficient"]), 0.0,
                                             TERM_DETECTION_NM / max(self.typical, 1e-12))}

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        return {"coefficient": self.specs["coefficient"].bounds}

    def build(self, p: dict[str, Any]) -> Effect:
        return TermTorques(self.channel, {self.function: p["coefficient"]})

    def beyond_limits(self, p: dict[str, float]) -> bool:
        return abs(p["coefficient"]) * self.typical >= TERM_DETECTION_NM


def _samples(win: Windows, windows: np.ndarray) -> np.ndarray:
    """The record's samples inside ``windows``, each window's first and last 15 left out (the smoothed
    derivatives' edges)."""
    return win.idx[windows][:, 15:-15].ravel()


def residual_torques(model: SelectedModel, windows: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]]:
    """Per equation: the samples used, the residual torque there (N m; what the measured acceleration asks beyond
    the model's torque at the measured state) and the library's functions at those states."""
    win = model.window()
    ds, params = win.ds, model.params()
    effects = model.effect_list
    u_eff = win.u[None]
    for e in effects:
        if type(e).input_stage is not Effect.input_stage:
            e.bind(win.params.as_dict(), ds.dt)
            u_eff = e.input_series(u_eff, ds.t)
    rotor = win.rotor_states(u_eff[:1])[0]  # tau1, tau2, x_cross at every sample
    u_eff = u_eff[0]
    offsets = [0.0, 0.0]
    for e in effects:
        if isinstance(e, SensorOffset):
            offsets[0 if e.channel == "pitch" else 1] += float(e.offset_rad)
    psi, phi = ds.y[:, 0] - offsets[0], ds.y[:, 1] - offsets[1]
    dpsi, dphi = win.rate["pitch"], win.rate["yaw"]
    acc = [signal.savgol_filter(ds.y[:, i], 41, 3, deriv=2, delta=ds.dt) for i in range(2)]
    inside = [e for e in effects if type(e).input_stage is Effect.input_stage and not isinstance(e, SensorOffset)]
    f = make_derivative(params, effects=inside, lock_pitch=win.lock_pitch, lock_yaw=win.lock_yaw, vectorised=True)
    k = _samples(win, windows)
    t = ds.t[k] - ds.t[0]
    d = f(t, psi[k], dpsi[k], phi[k], dphi[k], rotor[k, 0], rotor[k, 1], rotor[k, 2], u_eff[k, 0], u_eff[k, 1])
    out = {}
    for i, (eq, inertia) in enumerate((("pitch", params.I1), ("yaw", params.I2))):
        if (eq == "pitch" and win.lock_pitch) or (eq == "yaw" and win.lock_yaw):
            continue
        names = allowed(eq)
        values = evaluate(psi[k], dpsi[k], phi[k], dphi[k], rotor[k, 0], rotor[k, 1], names)
        out[eq] = (k, inertia * (acc[i][k] - np.asarray(d[1 if i == 0 else 3])), dict(zip(names, (np.broadcast_to(v, k.shape)
                                                                                                    for v in values))))
    return out


def propose(target: np.ndarray, functions: dict[str, np.ndarray], n: int = PROPOSALS_PER_EQUATION) -> list[tuple[str, float]]:
    """Orthogonal matching pursuit of ``target`` on ``functions``: up to ``n`` functions in the order picked, each
    with its least-squares coefficient among those picked (N m per unit)."""
    names = list(functions)
    X = np.column_stack([np.asarray(functions[m], float) for m in names])
    norms = np.sqrt(np.sum(X ** 2, axis=0))
    usable = norms > 1e-9 * max(float(norms.max()), 1e-300)
    picked: list[int] = []
    left = np.asarray(target, float)
    coef = np.zeros(0)
    for _ in range(min(n, int(usable.sum()))):
        score = np.where(usable, np.abs(X.T @ left) / np.maximum(norms, 1e-300), -np.inf)
        score[picked] = -np.inf
        j = int(np.argmax(score))
        if not np.isfinite(score[j]):
            break
        picked.append(j)
        coef, *_ = np.linalg.lstsq(X[:, picked], target, rcond=None)
        left = target - X[:, picked] @ coef
    return [(names[j], float(c)) for j, c in zip(picked, coef)]


def _candidates(model: SelectedModel, est: np.ndarray, taken: set[str]) -> list[TermCandidate]:
    out = []
    for eq, (_k, target, functions) in residual_torques(model, est).items():
        for fname, c in propose(target, {m: v for m, v in functions.items() if f"term:{eq}:{m}" not in taken}):
            if c == 0.0 or not math.isfinite(c):
                continue
            typical = float(np.sqrt(np.mean(np.asarray(functions[fname], float) ** 2)))
            grid = c * np.r_[np.linspace(0.2, 1.0, 5), np.linspace(1.3, 3.0, 5)]
            out.append(TermCandidate(TermTorques, eq, {"coefficient": grid}, {}, fname, c, typical))
    return out


def discover(model: SelectedModel, win: Windows, est: np.ndarray, val: np.ndarray, noise: dict[str, float], *, alpha: float,
             min_gain: float, stop_factor: float, groups: Sequence[ParameterGroup] = (), progress: bool = False
             ) -> tuple[SelectedModel, list[dict[str, Any]]]:
    """Terms added to ``model`` one at a time, the best of each round's proposals that passes the validation test,
    while the model leaves the error above ``stop_factor`` times the noise; with every candidate tested. A term gives
    way to a group of its axis from ``groups`` where the group explains the data as well (:func:`groups_for_terms`)."""
    tested: list[dict[str, Any]] = []
    for round_ in range(MAX_TERMS):
        y = model.y(val)
        if all(r <= stop_factor * noise[o] for r, o in zip(rms(win, y, val), OUTPUTS)):
            break
        cost, po = model.cost(val), model.output_cost(val)
        taken = {s.cand.key for s in model.effects}
        best = None
        for cand in _candidates(model, est, taken):
            trial, _fit = with_candidate(model, cand, est)
            p = trial.effects[-1].params
            cv = trial.cost(val)
            d = cost - cv
            g = gain(po, trial.output_cost(val))
            _, p_val = paired_test(d)
            beyond = cand.beyond_limits(p)
            tested.append({"effect": "term", "channel": cand.channel, "round": round_ + 1, "function": cand.function,
                           "parameters": {cand.function: round(p["coefficient"], 6)}, "proposed_n_m": round(cand.scale, 6),
                           "relative_gain": round(float(d.sum() / max(cost.sum(), 1e-12)), 4), "output_gain": round(g, 4),
                           "p_value": p_val, "folds": 1})
            if progress:
                print(f"  terms round {round_ + 1}: {cand.key:36s} {p['coefficient']:+.4g} N m (proposed {cand.scale:+.4g}) "
                      f"gain {100 * max(g, -9.99):5.1f} %  p = {p_val:.2g}", flush=True)  # a run-away fit: at most -999 %
            if p_val < alpha and g >= min_gain and beyond and (best is None or g > best[0]):
                best = (g, trial)
        if best is None:
            break
        model = best[1]
    model = groups_for_terms(model, groups, est, val, alpha, tested, progress)
    model = replace_groups(model, est, val, alpha, min_gain, tested, progress)
    return replace_torque_effects(model, est, val, alpha, tested, progress), tested


#: The library's functions of a rotor's own state: a group of that rotor (its thrust, its lag) is not replaced by one,
#: which is the group's shape again (a main thrust a little higher is a torque in ``tau1`` on pitch).
ROTOR_FUNCTIONS = {"main": ("tau1", "tau1*abs(tau1)"), "tail": ("tau2", "tau2*abs(tau2)")}


#: A term on an equation in the state of the rotor that drives it is that rotor's thrust curve in another form (a main
#: thrust a little lower is a pitch torque in ``tau1`` and ``tau1*abs(tau1)``): the group it stands for.
THRUST_SHAPES = {("pitch" if rotor == "main" else "yaw", f): f"{rotor}_thrust" for rotor, fs in ROTOR_FUNCTIONS.items() for f in fs}


def groups_for_terms(model: SelectedModel, groups: Sequence[ParameterGroup], est: np.ndarray, val: np.ndarray, alpha: float,
                     tested: list[dict[str, Any]], progress: bool) -> SelectedModel:
    """Each selected term replaced by a parameter group of its equation's axis not yet selected, fitted with everything
    else on ``est`` (for a term in the state of the rotor that drives the equation, :data:`THRUST_SHAPES`, that
    rotor's thrust group; otherwise the group that leaves the lowest validation cost), unless the term explains the
    validation windows significantly better (paired test): the spec names a term only where no parameter change
    explains the data as well. Forward selection can pass a group over beside larger causes and the term search then
    take a term for it (a yaw torque in ``tau2`` for a weaker tail rotor, one in ``dpsi*abs(dpsi)`` for a lighter
    yaw)."""
    for key in [s.cand.key for s in model.effects if isinstance(s.cand, TermCandidate)]:
        sel = next(s for s in model.effects if s.cand.key == key)  # a replacement refits every effect: new records
        shape = THRUST_SHAPES.get((sel.cand.channel, sel.cand.function))
        taken = {g.name for g in model.groups}
        pool = [g for g in groups if g.name not in taken and (g.name == shape if shape else axis(g) == sel.cand.channel)]
        if not pool:
            continue
        rest = model.copy()
        rest.effects = [s for s in rest.effects if s.cand.key != key]
        best = None
        for g in pool:
            trial, _fit = with_candidate(rest, g, est)
            c = trial.cost(val)
            if best is None or c.sum() < best[0].sum():
                best = (c, trial, g)
        c, trial, group = best
        cost_w = model.cost(val)
        d = c - cost_w  # > 0 where the term explains a window better
        cost = float(cost_w.sum())
        p_val = paired_test(d)[1]
        keep = p_val < alpha and d.sum() > 0
        tested.append({"effect": "parameter", "channel": group.channel, "group": group.name, "round": 0, "replaces": key,
                       "parameters": {n: round(getattr(trial.params(), n), 6) for names in group.free for n in names},
                       "relative_gain": round(float(-d.sum() / max(cost, 1e-12)), 4), "p_value": p_val, "folds": 1})
        if progress:
            print(f"  {group.name} in place of {key}: validation cost {cost + float(d.sum()):.4g} against {cost:.4g}, "
                  f"p = {p_val:.2g}: {'the term stays' if keep else 'the group'}", flush=True)
        if not keep:
            model = trial
    return model


def replace_groups(model: SelectedModel, est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float,
                   tested: list[dict[str, Any]], progress: bool) -> SelectedModel:
    """An accepted parameter group replaced by the best term proposed on its equation without it, where that
    explains the validation windows significantly better (paired test) and by ``min_gain`` (never by a function of
    the group's own rotor: :data:`ROTOR_FUNCTIONS`). Selection takes a group before any term: at the hovers of a
    closed loop a yaw torque in ``sin(psi)`` hardly changes and a tail thrust a little lower holds most of it, which
    leaves the term below its detection limit beside the group."""
    for group in list(model.groups):
        if group not in model.groups:
            continue
        best = None
        for trial, rel, p_val, beyond in _in_place(model, without(model, group, est), axis(group), group.name, est, val,
                                                   tested, progress, skip=ROTOR_FUNCTIONS.get(group.channel, ())):
            if p_val < alpha and rel >= min_gain and beyond and (best is None or rel > best[0]):
                best = (rel, trial)
        if best is not None:
            model = best[1]
    return model


def _in_place(model: SelectedModel, rest: SelectedModel, eq: str, replaces: str, est: np.ndarray, val: np.ndarray,
              tested: list[dict[str, Any]], progress: bool, skip: tuple[str, ...] = ()
              ) -> Iterator[tuple[SelectedModel, float, float, bool]]:
    """Each term proposed on equation ``eq`` for ``rest`` (``model`` without the item ``replaces``), fitted on ``est``
    and recorded in ``tested``: (the model with it, the validation cost it removes as a share of ``model``'s, the
    paired test's p over the validation windows, whether the term is beyond its detection limit)."""
    cost = model.cost(val)
    taken = {s.cand.key for s in rest.effects}
    for cand in (c for c in _candidates(rest, est, taken) if c.channel == eq and c.function not in skip):
        trial, _fit = with_candidate(rest, cand, est)
        p = trial.effects[-1].params
        d = cost - trial.cost(val)
        rel = float(d.sum() / max(cost.sum(), 1e-12))
        p_val = paired_test(d)[1]
        tested.append({"effect": "term", "channel": eq, "round": 0, "function": cand.function, "replaces": replaces,
                       "parameters": {cand.function: round(p["coefficient"], 6)}, "relative_gain": round(rel, 4),
                       "p_value": p_val, "folds": 1})
        if progress:
            print(f"  in place of {replaces}: {cand.key:36s} {p['coefficient']:+.4g} N m  gain {100 * max(rel, -9.99):5.1f} %"
                  f"  p = {p_val:.2g}", flush=True)
        yield trial, rel, p_val, cand.beyond_limits(p)


#: Effects (by key) that a term of the library can imitate over a record, with the equation of that term: a cable that
#: stiffens is a cable and a cubic term, not a stop; a constant pitch torque moves the beam as a pitch sensor offset
#: does at small angles (``sin(psi + o)`` against ``sin(psi) + c / Mg``); a yaw torque in the pitch angle
#: (``sin(psi)``: the beam's weight on a tilted yaw axis) runs with the main rotor's reaction torque, since the beam
#: pitches with the main rotor's thrust (on the truth plant a ``sin(psi)`` term was taken for a cross coupling, and
#: beside it the term's own fit went to twice its coefficient).
TORQUE_EFFECTS = {"yaw_stopper:yaw": "yaw", "sensor_offset:pitch": "pitch", "cross_coupling:yaw": "yaw"}


def imitated(model: SelectedModel) -> bool:
    """Whether the model holds an effect a term can imitate (:data:`TORQUE_EFFECTS`)."""
    return any(s.cand.key in TORQUE_EFFECTS for s in model.effects)


def replace_torque_effects(model: SelectedModel, est: np.ndarray, val: np.ndarray, alpha: float, tested: list[dict[str, Any]],
                           progress: bool) -> SelectedModel:
    """A selected effect of :data:`TORQUE_EFFECTS` replaced by the first term proposed without it (in the pursuit's
    order) that explains the validation windows significantly better (paired test) with a lower error."""
    for key in [s.cand.key for s in model.effects if s.cand.key in TORQUE_EFFECTS]:
        eq = TORQUE_EFFECTS[key]
        rest = model.copy()  # by key: a replacement refits every effect (new records)
        rest.effects = [s for s in rest.effects if s.cand.key != key]
        for trial, rel, p_val, beyond in _in_place(model, rest, eq, key, est, val, tested, progress):
            if p_val < alpha and rel > 0 and beyond:
                model = trial
                break
    return model


def term_of(sel: Selected) -> tuple[str, str, float] | None:
    """(equation, function, coefficient N m) of a selected term, None for any other effect."""
    if isinstance(sel.cand, TermCandidate):
        return sel.cand.channel, sel.cand.function, float(sel.params["coefficient"])
    return None


def meaning(function: str) -> str:
    """What a library function stands for physically."""
    return TERM_LIBRARY[function].meaning
