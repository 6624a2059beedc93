"""A rig changed during its record: one of the axis's physical groups (the beam's mass or inertia, a friction)
takes one value before a time and another after it.

The test fits parameters on parts: for each group, the windows' costs over a grid of factors on it (one batch
simulation of every window per group), then, at each boundary between windows, the best factor before and the
best after, each on the estimation windows of its side. The boundary and group with the lowest estimation cost
are tested on the validation windows like any candidate (paired test, and a share ``min_gain`` of the error of
the same group with one factor throughout). Details:

- a mass put on the beam at an unknown arm raises its gravity torque and its inertia together: the beam's load
  (:data:`BEAM_LOAD`) fits both factors on each side;
- the estimation windows cannot tell boundaries apart that differ by a validation window between them: that window
  is judged on neither side, and once the change has passed, every window's cost places the boundary;
- a jump of one grid step is the grid's resolution, no change;
- a large gain the validation windows alone do not vouch for (few of them after a late change) is tested over both
  folds, as a candidate of the selection is.

A drift grows by degrees: where the model holds a thrust drift, the change is tried in its place and taken when it
explains the validation windows better by that share (a step named as a drift is the failure this guards against);
a true drift is better explained by itself. A change found goes into the model (:func:`schedule_of`: the windows'
parameters jump there) and the causes that hold throughout are selected again on top of it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .candidates import PARAMETER_DETECTION_LOG, ParameterGroup
from .fitting import overrides
from .model import SelectedModel, without
from .statistics import CHANGE_MIN_WINDOWS, paired_test

__all__ = ["BEAM_LOAD", "CHANGE_GROUPS", "CHANGE_GRID_LOG", "Split", "best_splits", "change_groups", "change_on_parts", "split_of",
           "change_instead_of_drift", "change_text", "grid_of", "schedule_of"]

#: The groups a change on the rig moves: a mass put on or taken off the beam, a brake or a bearing.
CHANGE_GROUPS = ("gravity", "pitch_inertia", "pitch_friction", "yaw_inertia", "yaw_friction", "beam_load")
#: A mass put on the beam at an unknown arm raises its gravity torque (m g l) and its inertia (m l^2) together:
#: the two factors fitted on each side, independently, on a coarser grid (:data:`BEAM_GRID_LOG`).
BEAM_LOAD = ParameterGroup("beam_load", "pitch", (("Mg",), ("I1",)))
#: The log factors on a group tried on each side of a boundary (x 0.55 to x 1.8, relative to the model's value).
CHANGE_GRID_LOG = np.linspace(-0.6, 0.6, 25)
#: The log factors on each of the beam load's two parameters (13 x 13 pairs over the same span).
BEAM_GRID_LOG = np.linspace(-0.6, 0.6, 13)


def change_groups(groups: list[ParameterGroup]) -> list[ParameterGroup]:
    """The groups among ``groups`` a change can move, with the beam's load where its gravity and inertia are both
    free."""
    out = [g for g in groups if g.name in CHANGE_GROUPS]
    names = {g.name for g in out}
    if {"gravity", "pitch_inertia"} <= names:
        out.append(BEAM_LOAD)
    return out


def _axis(group: ParameterGroup) -> np.ndarray:
    """The log factors tried on each of the group's factors."""
    return BEAM_GRID_LOG if group.name == BEAM_LOAD.name else CHANGE_GRID_LOG


def _step(group: ParameterGroup) -> float:
    """The step of the group's grid of log factors."""
    v = _axis(group)
    return float(v[1] - v[0])


def _points(group: ParameterGroup, values: np.ndarray) -> np.ndarray:
    """(V, factors) from log values (n,): one value on all of the group's parameters, or for the beam's load every
    pair of values on its two."""
    if group.name == BEAM_LOAD.name:
        a, b = np.meshgrid(values, values, indexing="ij")
        return np.column_stack([a.ravel(), b.ravel()])
    return np.repeat(values[:, None], len(group.free), axis=1)


def grid_of(group: ParameterGroup) -> np.ndarray:
    """(V, factors) the log factors tried on the group on each side of a boundary: one factor on all of its
    parameters, or for the beam's load every pair of its two."""
    return _points(group, _axis(group))


def _grid_costs(model: SelectedModel, group: ParameterGroup, every: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
    """(grid, windows) costs of the windows ``every`` with the group's factors moved by each grid value (the
    group's grid, or the log factors ``X`` (V, factors))."""
    mw = model.window()
    base = mw.params.as_dict()
    X = grid_of(group) if X is None else X
    y = mw.simulate(model.effect_list, X.shape[0], every, overrides=overrides(base, list(group.free), X))
    with np.errstate(invalid="ignore"):
        c = mw.costs(y, every)
    return np.where(np.isfinite(c), c, np.inf)


@dataclass
class Split:
    """A group's factor on either side of a boundary: ``k`` windows before it, grid values ``vb`` and ``va``
    (``single``: the best one throughout), the grid's costs ``C`` (grid, windows). The estimation windows place
    the boundary anywhere from ``k`` to ``k_hi``: the validation windows between are on neither side."""

    group: ParameterGroup
    k: int
    vb: int
    va: int
    single: int
    C: np.ndarray
    k_hi: int = -1

    def __post_init__(self) -> None:
        if self.k_hi < self.k:
            self.k_hi = self.k

    def costs(self, windows: np.ndarray) -> np.ndarray:
        """The split's cost per window of ``windows``."""
        return np.where(windows < self.k, self.C[self.vb, windows], self.C[self.va, windows])

    def judged(self, windows: np.ndarray) -> np.ndarray:
        """``windows`` without those the estimation windows do not place on either side."""
        return windows[(windows < self.k) | (windows >= self.k_hi)]

    def placed(self) -> Split:
        """The split with its boundary placed by every window's cost among those the estimation windows allow
        (once it has passed its test)."""
        every = np.arange(self.C.shape[1])
        cost = [np.where(every < k, self.C[self.vb], self.C[self.va]).sum() for k in range(self.k, self.k_hi + 1)]
        return Split(self.group, self.k + int(np.argmin(cost)), self.vb, self.va, self.single, self.C)


def best_splits(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, n: int) -> list[Split]:
    """For each group a change can move, the boundary (at least :data:`CHANGE_MIN_WINDOWS` windows on each side)
    whose factors fitted on each side give the lowest estimation cost on top of ``model``."""
    every = np.arange(n)
    return [split_of(g, _grid_costs(model, g, every), est) for g in change_groups(groups)]


def split_of(group: ParameterGroup, C: np.ndarray, fit: np.ndarray) -> Split:
    """The boundary and the factors on each side fitted on the windows ``fit`` of the grid's costs ``C`` (V, W)."""
    n = C.shape[1]
    is_fit = np.zeros(n, bool)
    is_fit[fit] = True
    cum = np.cumsum(np.where(is_fit[None, :], C, 0.0), axis=1)  # fitted cost of windows [0, k] per value
    total = cum[:, -1]
    best = None
    for k in range(CHANGE_MIN_WINDOWS, n - CHANGE_MIN_WINDOWS + 1):
        before = cum[:, k - 1]
        vb, va = int(np.argmin(before)), int(np.argmin(total - before))
        cost = before[vb] + (total - before)[va]
        if best is None or cost < best[0]:
            best = (cost, Split(group, k, vb, va, int(np.argmin(total)), C))
    assert best is not None, "a record of fewer than twice CHANGE_MIN_WINDOWS windows"
    sp = best[1]
    while sp.k_hi < n - CHANGE_MIN_WINDOWS and not is_fit[sp.k_hi]:  # the same fitted cost one boundary on
        sp.k_hi += 1
    return sp


def change_on_parts(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, val: np.ndarray, t_from: np.ndarray,
                    alpha: float, min_gain: float, progress: bool = False) -> tuple[dict[str, Any], Split] | None:
    """The change of one group at one boundary on top of ``model`` (windows in time order from ``t_from`` s) that
    explains the validation windows best among those that pass there: where, what, the values on each side and
    the test, with the split; else None."""
    passed, large = [], []
    if t_from.size < 2 * CHANGE_MIN_WINDOWS:
        return None
    for sp in best_splits(model, groups, est, t_from.size):
        G = grid_of(sp.group)
        if np.max(np.abs(G[sp.va] - G[sp.vb])) <= max(PARAMETER_DETECTION_LOG, 1.5 * _step(sp.group)):
            continue  # a jump of one step is the grid's resolution, no change
        d = _judged_gain(sp, val)
        rel = float(d.sum() / max(sp.C[sp.single, sp.judged(val)].sum(), 1e-12))
        _, p = paired_test(d)
        if progress:
            fb, fa = (" ".join(f"{math.exp(v):.3g}" for v in G[i]) for i in (sp.vb, sp.va))
            print(f"  change of {sp.group.name} at {t_from[sp.k]:g} s (x {fb} before, x {fa} after): "
                  f"gain {100 * rel:.1f} %  p = {p:.2g}", flush=True)
        if p < alpha and rel >= min_gain:
            passed.append((rel, p, sp))
        elif rel >= min_gain:
            large.append((rel, p, sp))
    # a large gain the validation windows alone cannot vouch for (the part after a change holds a few of them): the
    # second fold, fitted on the validation windows and judged on the estimation ones, and the test over every window,
    # each judged by a fit that did not see it; only where it would be the largest gain, the largest first
    best_ok = max((r[0] for r in passed), default=-np.inf)
    for rel, _, sp in sorted((r for r in large if r[0] > best_ok), key=lambda r: -r[0]):
        other = split_of(sp.group, sp.C, val)
        _, p = paired_test(np.r_[_judged_gain(sp, val), _judged_gain(other, est)])
        if progress:
            print(f"  change of {sp.group.name} at {t_from[sp.k]:g} s, two folds: p = {p:.2g}", flush=True)
        if p < alpha:
            passed.append((rel, p, sp))
            break
    if not passed:
        return None
    # the gains are each against its own group's one value throughout: among those that pass, the split that explains
    # the validation windows best, each refined on its sides' estimation windows first (the beam's load has a grid
    # twice as coarse, on two factors, and the gravity alone's finer grid had won over it where a mass put on the
    # beam raised both: truth-plant seeds 249, 373)
    if len(passed) > 1:
        rel, p, sp = min(passed, key=lambda r: _refined_cost(model, r[2].placed(), est, val))
    else:
        rel, p, sp = passed[0]
    sp = sp.placed()
    values = model.window().params.as_dict()
    nominal = model.win0.params.as_dict()
    refined = _refined(model, sp)
    logs = {side: {nm: float(refined[side][j]) for j, t in enumerate(sp.group.free) for nm in t} for side in refined}
    k = sp.k
    out = {"at_s": round(float(t_from[k]), 2), "last_window_before_s": [round(float(t_from[k - 1]), 2), round(float(t_from[k]), 2)],
           "group": sp.group.name, "channel": sp.group.channel, "windows_before": k, "windows_after": t_from.size - k,
           "p_value": p, "relative_gain": round(rel, 4), "method": "parameters fitted on parts"}
    for s, lv in logs.items():
        out[s] = {nm: round(values[nm] * math.exp(v), 6) for nm, v in lv.items()}
        out[f"factor_{s}"] = {nm: round(values[nm] * math.exp(v) / nominal[nm], 4) for nm, v in lv.items()}
    return out, sp


def _refined(model: SelectedModel, sp: Split, fit: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The log factors before and after a placed boundary that has passed its test, each refined on a grid of
    quarter steps around its grid value and fitted on every window of its side (the grid's step would otherwise
    leave up to half of it to other causes in the model), or on the windows ``fit`` of its side."""
    G = grid_of(sp.group)
    step = _step(sp.group)
    local = _points(sp.group, np.linspace(-0.5 * step, 0.5 * step, 5))
    every = np.arange(sp.C.shape[1]) if fit is None else np.sort(np.asarray(fit))
    out = {}
    for side, v, windows in (("before", sp.vb, every[every < sp.k]), ("after", sp.va, every[every >= sp.k])):
        X = G[v][None, :] + local
        if not windows.size:
            out[side] = G[v]
            continue
        out[side] = X[int(np.argmin(_grid_costs(model, sp.group, windows, X).sum(axis=1)))]
    return out


def _refined_cost(model: SelectedModel, sp: Split, est: np.ndarray, val: np.ndarray) -> float:
    """The validation windows' cost of a placed split with its factors refined on the estimation windows of each
    side (the windows it places on neither side left out)."""
    r = _refined(model, sp, est)
    judged = np.sort(sp.judged(np.asarray(val)))
    before, after = judged[judged < sp.k], judged[judged >= sp.k]
    return float(sum(_grid_costs(model, sp.group, w, r[side][None, :]).sum()
                     for side, w in (("before", before), ("after", after)) if w.size))


def _judged_gain(sp: Split, windows: np.ndarray) -> np.ndarray:
    """Per window of ``windows`` that the split places, the cost of one value throughout minus the split's."""
    judged = sp.judged(windows)
    return sp.C[sp.single, judged] - sp.costs(judged)


def change_instead_of_drift(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, val: np.ndarray,
                            t_from: np.ndarray, alpha: float, min_gain: float, progress: bool = False
                            ) -> tuple[SelectedModel, dict[str, Any] | None]:
    """A change located within the record, and the model to report with it: where ``model`` holds a thrust
    drift, the change is tried on the model without it and replaces the drift when it explains the validation
    windows better by ``min_gain`` (the drift then goes); else the change on top of ``model``."""
    drifts = [s.cand for s in model.effects if s.cand.effect == "thrust_drift"]
    for cand in drifts:
        rest = without(model, cand, est)
        found = change_on_parts(rest, groups, est, val, t_from, alpha, min_gain, progress)
        if found is None:
            continue
        change, sp = found
        c_split, c_drift = sp.costs(val), model.cost(val)
        if progress:
            print(f"  in place of {cand.key}: validation cost {c_split.sum():.4g} against {c_drift.sum():.4g}", flush=True)
        if c_split.sum() <= (1.0 - min_gain) * c_drift.sum():  # two accounts of one departure: the one that explains it
            change["instead_of"] = cand.key
            return rest, change
    if drifts:
        return model, None
    found = change_on_parts(model, groups, est, val, t_from, alpha, min_gain, progress)
    return model, (None if found is None else found[0])


def schedule_of(change: dict[str, Any], n: int) -> dict[str, np.ndarray]:
    """Per-window factors (n,) of a change located by :func:`change_on_parts` (the :class:`~.windows.Windows`
    schedule): 1 on the windows before it, from then on its value after over its value before. What the group's
    parameters are before the change is left to the group's own factor, a cause like any other."""
    k = change["windows_before"]
    return {nm: np.where(np.arange(n) < k, 1.0, change["after"][nm] / change["before"][nm]) for nm in change["before"]}


def change_text(c: dict[str, Any]) -> str:
    """The sentence that says where the rig changes within the record: the nominal model's error jumping there
    (:func:`~.statistics.change_point`) or a group's parameters fitted on each part (:func:`change_on_parts`)."""
    parts = f"diagnose each part (--to {c['last_window_before_s'][0]:g}, --from {c['at_s']:g})"
    if "group" not in c:
        side = "from then on" if c["error"] == "rises" else "before it"
        other = "before it" if c["error"] == "rises" else "from then on"
        return (f"the nominal model's error changes at about {c['at_s']:g} s: every window {side} costs at least "
                f"{c['cost_ratio']:g} times more than every window {other} ({c['windows_before']} windows before, "
                f"{c['windows_after']} after). If the rig was changed then (a mass put on, a brake applied), one set of "
                f"parameters and effects for both parts is a compromise: {parts}")
    values = ", ".join(f"{n} {c['before'][n]:.4g} before, {c['after'][n]:.4g} after (x {c['factor_before'][n]:.3g} -> "
                       f"x {c['factor_after'][n]:.3g} of nominal)" for n in c["before"])
    instead = f", in place of {c['instead_of']}, which a step imitates" if c.get("instead_of") else ""
    return (f"the rig changes at about {c['at_s']:g} s ({c['windows_before']} windows before, {c['windows_after']} after): "
            f"the {c['group'].replace('_', ' ')} fitted on each part, {values}, explains the validation windows "
            f"{100 * c['relative_gain']:.0f} % better than one value throughout (p = {c['p_value']:.2g}){instead}. "
            f"One set of parameters for both parts is a compromise: {parts}"
            + (". The extended model carries the change (its parameters jump there; the other findings hold throughout, "
               "and extended.yaml holds the values before it)" if c.get("in_model") else ""))
