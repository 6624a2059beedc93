"""A rig changed during its record: one of the axis's physical groups (the beam's mass or inertia, a friction)
takes one value before a time and another after it.

The test fits parameters on parts: for each group, the windows' costs over a grid of factors on it (one batch
simulation of every window per group), then, at each boundary between windows, the best factor before and the
best after, each on the estimation windows of its side. The boundary and group with the lowest estimation cost
are tested on the validation windows like any candidate (paired test, and a share ``min_gain`` of the error of
the same group with one factor throughout). A drift grows by degrees: where the model holds a thrust drift, the
change is tried in its place and taken when it explains the validation windows better by that share (a step
named as a drift is the failure this guards against); a true drift is better explained by itself.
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

__all__ = ["CHANGE_GROUPS", "CHANGE_GRID_LOG", "Split", "best_splits", "change_on_parts", "change_instead_of_drift", "change_text"]

#: The groups a change on the rig moves: a mass put on or taken off the beam, a brake or a bearing.
CHANGE_GROUPS = ("gravity", "pitch_inertia", "pitch_friction", "yaw_inertia", "yaw_friction")
#: The log factors on a group tried on each side of a boundary (x 0.55 to x 1.8, relative to the model's value).
CHANGE_GRID_LOG = np.linspace(-0.6, 0.6, 25)


def _grid_costs(model: SelectedModel, group: ParameterGroup, every: np.ndarray) -> np.ndarray:
    """(grid, windows) costs of every window with the group's factors moved by each grid value."""
    mw = model.window()
    base = mw.params.as_dict()
    X = np.repeat(CHANGE_GRID_LOG[:, None], len(group.free), axis=1)
    y = mw.simulate(model.effect_list, X.shape[0], every, overrides=overrides(base, list(group.free), X))
    with np.errstate(invalid="ignore"):
        c = mw.costs(y, every)
    return np.where(np.isfinite(c), c, np.inf)


@dataclass
class Split:
    """A group's factor on either side of a boundary: ``k`` windows before it, grid values ``vb`` and ``va``
    (``single``: the best one throughout), the grid's costs ``C`` (grid, windows)."""

    group: ParameterGroup
    k: int
    vb: int
    va: int
    single: int
    C: np.ndarray

    def costs(self, windows: np.ndarray) -> np.ndarray:
        """The split's cost per window of ``windows``."""
        return np.where(windows < self.k, self.C[self.vb, windows], self.C[self.va, windows])


def best_splits(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, n: int) -> list[Split]:
    """For each group a change can move, the boundary (at least :data:`CHANGE_MIN_WINDOWS` windows on each side)
    whose factors fitted on each side give the lowest estimation cost on top of ``model``."""
    every = np.arange(n)
    is_est = np.zeros(n, bool)
    is_est[est] = True
    out = []
    for g in groups:
        if g.name not in CHANGE_GROUPS:
            continue
        C = _grid_costs(model, g, every)  # (V, W)
        cum = np.cumsum(np.where(is_est[None, :], C, 0.0), axis=1)  # estimation cost of windows [0, k] per value
        total = cum[:, -1]
        best = None
        for k in range(CHANGE_MIN_WINDOWS, n - CHANGE_MIN_WINDOWS + 1):
            before = cum[:, k - 1]
            vb, va = int(np.argmin(before)), int(np.argmin(total - before))
            cost = before[vb] + (total - before)[va]
            if best is None or cost < best[0]:
                best = (cost, Split(g, k, vb, va, int(np.argmin(total)), C))
        if best is not None:
            out.append(best[1])
    return out


def change_on_parts(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, val: np.ndarray, t_from: np.ndarray,
                    alpha: float, min_gain: float, progress: bool = False) -> tuple[dict[str, Any], Split] | None:
    """The change of one group at one boundary on top of ``model`` (windows in time order from ``t_from`` s) that
    explains the validation windows best among those that pass there: where, what, the values on each side and
    the test, with the split; else None."""
    passed = []
    for sp in best_splits(model, groups, est, t_from.size):
        if abs(CHANGE_GRID_LOG[sp.va] - CHANGE_GRID_LOG[sp.vb]) <= PARAMETER_DETECTION_LOG:
            continue
        c_single = sp.C[sp.single, val]
        d = c_single - sp.costs(val)
        rel = float(d.sum() / max(c_single.sum(), 1e-12))
        _, p = paired_test(d)
        if progress:
            print(f"  change of {sp.group.name} at {t_from[sp.k]:g} s (x {math.exp(CHANGE_GRID_LOG[sp.vb]):.3g} before, "
                  f"x {math.exp(CHANGE_GRID_LOG[sp.va]):.3g} after): gain {100 * rel:.1f} %  p = {p:.2g}", flush=True)
        if p < alpha and rel >= min_gain:
            passed.append((rel, p, sp))
    if not passed:
        return None
    rel, p, sp = max(passed, key=lambda r: r[0])
    values = model.window().params.as_dict()
    nominal = model.win0.params.as_dict()
    names = [nm for t in sp.group.free for nm in t]
    side = {"before": CHANGE_GRID_LOG[sp.vb], "after": CHANGE_GRID_LOG[sp.va]}
    k = sp.k
    out = {"at_s": round(float(t_from[k]), 2), "last_window_before_s": [round(float(t_from[k - 1]), 2), round(float(t_from[k]), 2)],
           "group": sp.group.name, "channel": sp.group.channel, "windows_before": k, "windows_after": t_from.size - k,
           "p_value": p, "relative_gain": round(rel, 4), "method": "parameters fitted on parts"}
    for s, v in side.items():
        out[s] = {nm: round(values[nm] * math.exp(v), 6) for nm in names}
        out[f"factor_{s}"] = {nm: round(values[nm] * math.exp(v) / nominal[nm], 4) for nm in names}
    return out, sp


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
            f"One set of parameters for both parts is a compromise: {parts}")
