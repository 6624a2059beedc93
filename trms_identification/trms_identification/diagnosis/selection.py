"""Selection: which candidates enter the model, which leave it, and what replaces them.

Forward selection takes, round by round, the candidate that lowers the validation windows' error the
most and passes the paired test over windows (:func:`search`); backward elimination takes out what the
others explain as well (:func:`eliminate`); a same-axis group replaces an accepted item when it is
simpler and as good, or as simple and better (:func:`swap`); at the end everything selected is refitted
together on every window (:func:`final_refit`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trms_sim.effects import SaturatingThrustDrift
from trms_sim.params import ModelParams

from .candidates import PARAMETER_DETECTION_LOG, Candidate, ParameterGroup
from .fitting import covariance, fit_grid
from .model import Selected, SelectedModel, axis, with_candidate, with_joint_effect, without, without_all
from .statistics import clustered_covariance, few_windows_vouch, paired_test, wald_p
from .windows import OUTPUTS, Windows, explainable, gain, noise_ratios

__all__ = ["Trial", "LAGGING_FACTOR", "lagging_output", "search", "taken_keys", "effect_trial", "pair_trial", "group_trial",
           "judged_gain", "saturating_drift", "SATURATING_SLOPES",
           "readmit", "polish", "left", "swap", "eliminate", "final_refit", "SWAP_GATE", "PAIR_GAIN"]

#: A pair of groups (:func:`pair_trial`) is accepted only when it removes at least this share of the error it is judged
#: on: two groups that together are the account leave little; a pair that takes a share of what no group has (a torque
#: outside the library) is a compromise of both.
PAIR_GAIN = 0.5

#: A replacement is judged (its test, with what it leaves redundant taken out) when, before that, its validation
#: cost is at most this many times the model's: redundant groups still in it cost a little.
SWAP_GATE = 1.25


@dataclass
class Trial:
    """One candidate tried in a round of forward selection."""

    cand: ParameterGroup | Candidate
    model: SelectedModel | None  # the model with the candidate (a group, or an effect fitted jointly with its rotor's groups)
    effect: Any  # the fitted effect, when it joins the model as it stands (``model`` is None)
    params: dict[str, float]  # its fitted parameters (a group's: the spec parameters' values)
    relative_gain: float  # the share of the model so far's validation cost it removes
    gain: float  # what the acceptance asks of it: that share, or where larger the lagging output's (lagging_output)
    p_value: float
    beyond: bool  # beyond the detection limit
    val_cost: np.ndarray  # (validation windows,) its cost per window
    diff: np.ndarray  # the model so far's cost minus its, per validation window
    record: dict[str, Any]  # the entry of the diagnosis's ``tested`` list
    few_windows: bool = False  # vouched for by the few windows it changes, over both folds (few_windows_vouch)

    def passes(self, alpha: float, min_gain: float) -> bool:
        return (self.p_value < alpha or self.few_windows) and self.gain >= min_gain and self.beyond


def search(win: Windows, every_candidate: list[Any], est: np.ndarray, val: np.ndarray, noise: dict[str, float],
           y_nom_val: np.ndarray, params: ModelParams, *, alpha: float, min_gain: float, max_effects: int, max_groups: int,
           parameters: bool, stop_factor: float, progress: bool, exclude: frozenset[str] = frozenset()
           ) -> tuple[SelectedModel, list[dict[str, Any]], str | None]:
    """Forward selection (the best candidate of each round that passes the validation test), then backward
    elimination and same-axis replacement: the selected model, every candidate tested, and the key of the
    first one accepted. Candidates in ``exclude`` are not tried."""
    cost_nom_val = win.costs(y_nom_val[None], val)[0]
    pool = [c for c in every_candidate if c.key not in exclude]
    first = None
    model = SelectedModel(win)
    tested: list[dict[str, Any]] = []
    current_val_cost = cost_nom_val
    current_po = win.output_costs(y_nom_val[None], val)[0]
    floor = win.noise_costs(val, noise)
    for _round in range(max_effects + (max_groups if parameters else 0)):
        # stop when what is left is noise (before the first round too: then there is nothing to explain)
        y_cur = model.y(val) if (model.effects or model.groups) else y_nom_val
        ratios = noise_ratios(win, y_cur, val, noise)
        if all(r <= stop_factor for r in ratios):
            break
        lagging = lagging_output(ratios)
        trials: list[Trial] = []
        base = model.effect_list
        taken = taken_keys(model)
        cur_win = model.window()
        cur_est_cost = None  # the model so far on the estimation windows (for a second fold, when one is needed)
        for cand in pool:
            if cand.key in taken or cand.effect in taken:
                continue
            effect = trial_model = None
            if isinstance(cand, ParameterGroup):
                if len(model.groups) >= max_groups:
                    continue
                trial_model, beyond, p = group_trial(model, cand, est, params, alpha)
                yv = trial_model.y(val)
            else:
                if len(model.effects) >= max_effects:
                    continue
                trial_model, effect, p, yv = effect_trial(model, cur_win, cand, est, val)
                beyond = cand.beyond_limits(p)
            cv = win.costs(yv[None], val)[0]
            d = current_val_cost - cv
            rel = float(d.sum() / max(current_val_cost.sum(), 1e-12))
            po = win.output_costs(yv[None], val)[0]
            g = judged_gain(current_po, po, lagging, floor)
            _, p_val = paired_test(d)
            record = {"effect": cand.effect, "channel": cand.channel, "round": _round + 1,
                      **({"group": cand.name} if isinstance(cand, ParameterGroup) else {}),
                      "parameters": {k: round(v, 6) for k, v in p.items()}, "relative_gain": round(rel, 4),
                      "output_gain": round(g, 4), "p_value": p_val, "folds": 1}
            tested.append(record)
            trials.append(Trial(cand, trial_model, effect, p, rel, g, p_val, beyond, cv, d, record))
            if progress:
                print(f"  round {_round + 1}: {cand.key:28s} gain {100 * rel:6.1f} % (of an output {100 * g:5.1f} %)  p = {p_val:.2g}",
                      flush=True)
        # a large gain the validation windows alone cannot vouch for (an effect met in a few windows: a yaw
        # stop, a reversal): the second fold, fitted on the validation windows and tested on the estimation
        # ones, and the test over every window, each judged by a fit that did not see it. Only for the
        # candidates that would win the round (a larger gain than every one that passes), the largest first.
        best_ok = max((t.relative_gain for t in trials if t.passes(alpha, min_gain)), default=-np.inf)
        for t in sorted((t for t in trials if t.gain >= min_gain and t.beyond and not t.p_value < alpha
                         and t.relative_gain > best_ok), key=lambda t: -t.relative_gain):
            cand = t.cand
            if cur_est_cost is None:
                cur_est_cost = model.cost(est)
            if isinstance(cand, ParameterGroup):
                ye = with_candidate(model, cand, val)[0].y(est)
            elif t.model is not None:
                ye = with_joint_effect(model, cand, val).y(est)
            else:
                ye = cur_win.simulate([*base, cand.build(fit_grid(cur_win, cand, base, val)[0])], 1, est)[0]
            d_est = cur_est_cost - win.costs(ye[None], est)[0]
            t.p_value = paired_test(np.r_[t.diff, d_est])[1]
            t.few_windows = not t.p_value < alpha and few_windows_vouch(t.diff, d_est, float(floor.sum()) / val.size)
            t.record.update(p_value=t.p_value, folds=2, **({"few_windows": True} if t.few_windows else {}))
            if progress:
                print(f"  round {_round + 1}: {cand.key:28s} two folds: p = {t.p_value:.2g}"
                      f"{'; vouched for by the few windows it changes' if t.few_windows else ''}", flush=True)
            if t.p_value < alpha:
                break
        ok = [t for t in trials if t.passes(alpha, min_gain)]
        if not ok and parameters and len(model.groups) + 2 <= max_groups:
            # no single candidate passes: two groups of one axis that only explain the data together (a lighter beam
            # with less gravity: either alone moves the equilibrium or the swing the wrong way), on the axes whose
            # output is still above where selection stops (the rotors' groups with the output each moves)
            above = {c for c, o in (("pitch", 0), ("main", 0), ("yaw", 1), ("tail", 1)) if ratios[o] > stop_factor}
            singles = [t.cand for t in trials if isinstance(t.cand, ParameterGroup) and t.cand.channel in above]
            pair = pair_trial(model, singles, est, val, alpha, min_gain, current_val_cost, current_po, lagging, _round + 1,
                              tested, progress, floor)
            if pair is not None:
                model = pair
                current_val_cost = model.cost(val)
                current_po = model.output_cost(val)
                first = first or model.groups[-2].key
                pool = [c for c in pool if c not in model.groups[-2:]]
                continue
        if not ok:
            break
        best = max(ok, key=lambda t: t.relative_gain)
        cand = best.cand
        if best.model is not None:  # a group, or an effect fitted jointly with its axis's groups
            model = best.model
            cv = best.val_cost if isinstance(cand, ParameterGroup) else model.cost(val)
        else:
            model.effects.append(Selected(cand, best.params, best.effect))
            model.refit_parameters(est, effects=True)  # the grid's value refined, with every group, by least squares
            cv = model.cost(val)
        current_val_cost = cv
        current_po = win.output_costs(model.y(val)[None], val)[0]
        first = first or cand.key
        # the next round tries every other candidate on top of this one (one that the first effect's
        # error hid can rank low in this round)
        pool = [t.cand for t in trials if t.cand is not cand]
    model = eliminate(model, est, val, alpha, min_gain, noise)
    if parameters:
        model = swap(model, [c for c in every_candidate if isinstance(c, ParameterGroup) or c.effect == "cross_coupling"],
                     est, val, alpha, min_gain, floor=win.noise_cost(val, noise))
    return model, tested, first


def taken_keys(model: SelectedModel) -> set[str]:
    """What a candidate must not be to be tried on ``model``: the keys of its groups and effects, and the effect
    names of a yaw cable or stop it has (one of each at most)."""
    taken = {c.key for c in model.items}
    taken |= {s.cand.effect for s in model.effects if s.cand.effect in ("yaw_cable", "yaw_stopper")}
    return taken


def effect_trial(model: SelectedModel, win: Windows, cand: Candidate, est: np.ndarray, val: np.ndarray
                 ) -> tuple[SelectedModel | None, Any, dict[str, float], np.ndarray]:
    """An effect tried on ``model`` (``win``: its windows): fitted jointly with its rotor's accepted groups
    (:func:`with_joint_effect`: that model, None, its values, its validation angles), or where there are none by
    its grid on the model as it stands (None, the effect built, its values, the validation angles with it)."""
    joint = with_joint_effect(model, cand, est)
    if joint is not None:
        return joint, None, joint.effects[-1].params, joint.y(val)
    p, _ = fit_grid(win, cand, model.effect_list, est)
    effect = cand.build(p)
    return None, effect, p, win.simulate([*model.effect_list, effect], 1, val)[0]


def pair_trial(model: SelectedModel, singles: list[ParameterGroup], est: np.ndarray, val: np.ndarray, alpha: float,
               min_gain: float, cost: np.ndarray, po: np.ndarray, lagging: int | None, round_: int,
               tested: list[dict[str, Any]], progress: bool, floor: np.ndarray | None = None) -> SelectedModel | None:
    """The model with the best pair of same-axis groups fitted together on ``est`` that passes what a single
    candidate passes (the paired test over the validation windows, a gain of the error of the model so far, or of
    the output that lags), with a gain of at least :data:`PAIR_GAIN`, each group's factors beyond the detection
    limit and significant on their own (Wald test); None where no pair does. ``cost``, ``po``: the model so far's
    validation costs per window and per output. Each pair tried joins ``tested``."""
    best = None
    k = len(model.free)
    nominal = model.win0.params.as_dict()
    for a, b in itertools.combinations(singles, 2):
        if a.channel != b.channel:
            continue
        pair = ParameterGroup(f"{a.name}+{b.name}", a.channel, a.free + b.free)
        trial, fit = with_candidate(model, pair, est)
        own = fit.x[k:]
        cov = covariance(fit, est.size)[k:, k:]
        na = len(a.free)
        beyond = all(np.max(np.abs(own[sl])) > PARAMETER_DETECTION_LOG and wald_p(own[sl], cov[sl, sl]) < alpha
                     for sl in (slice(0, na), slice(na, None)))
        cv = trial.cost(val)
        d = cost - cv
        rel = float(d.sum() / max(cost.sum(), 1e-12))
        po_t = trial.output_cost(val)
        g = judged_gain(po, po_t, lagging, floor)
        p_val = paired_test(d)[1]
        values = {n: float(nominal[n] * math.exp(v)) for names, v in zip(pair.free, own) for n in names}
        tested.append({"effect": "parameter", "channel": pair.channel, "group": pair.name, "pair": [a.name, b.name],
                       "round": round_, "parameters": {n: round(v, 6) for n, v in values.items()},
                       "relative_gain": round(rel, 4), "output_gain": round(g, 4), "p_value": p_val, "folds": 1})
        if progress:
            print(f"  round {round_}: pair {pair.name:30s} gain {100 * rel:6.1f} % (of an output {100 * g:5.1f} %)  p = {p_val:.2g}"
                  f"{'' if beyond else '  (a factor within the detection limit or not significant)'}", flush=True)
        if p_val < alpha and g >= max(min_gain, PAIR_GAIN) and beyond and (best is None or rel > best[0]):
            trial.groups = [*(x for x in trial.groups if x is not pair), a, b]
            best = (rel, trial)
    return None if best is None else best[1]


def group_trial(model: SelectedModel, cand: ParameterGroup, est: np.ndarray, params: ModelParams, alpha: float
                ) -> tuple[SelectedModel, bool, dict[str, float]]:
    """The model with one more group fitted on ``est``, whether its factors are beyond the detection limit (and
    their Wald test passes), and its parameters' fitted values."""
    trial, fit = with_candidate(model, cand, est)
    own = fit.x[len(model.free):]
    cov = covariance(fit, est.size)[len(model.free):, len(model.free):]
    beyond = bool(np.max(np.abs(own)) > PARAMETER_DETECTION_LOG and wald_p(own, cov) < alpha)
    return trial, beyond, {n: float(params.as_dict()[n] * math.exp(v)) for names, v in zip(cand.free, own) for n in names}


def readmit(model: SelectedModel, groups: list[ParameterGroup], est: np.ndarray, val: np.ndarray, noise: dict[str, float],
            params: ModelParams, *, alpha: float, min_gain: float, max_groups: int, stop_factor: float,
            tested: list[dict[str, Any]], progress: bool, effects: list[Candidate] = (), max_effects: int = 0
            ) -> SelectedModel:
    """Forward selection again over the parameter groups and ``effects`` left out, on a model that has changed after
    selection (a term in place of an effect): a group an effect had taken in (the damping of a yaw stop for a yaw
    friction higher) is tried again, and an effect that what the term now explains had hidden (a main thrust drift
    beside a cable that stiffens: before the cube of the yaw was in, its gyroscopic echo on the pitch was larger than
    the drift's trace), round by round, the best that passes the validation test accepted, while the model leaves the
    error above ``stop_factor`` times the noise (as forward selection stops), up to ``max_groups`` groups and
    ``max_effects`` effects (terms not counted)."""
    for round_ in range(max_groups + max_effects):
        y, mw = model.y(val), model.window()
        ratios = noise_ratios(mw, y, val, noise)
        if progress:
            print(f"  again {round_ + 1}: {model.names} leave " + ", ".join(f"{o} {r:.3g}" for o, r in zip(OUTPUTS, ratios))
                  + " times the noise", flush=True)
        if all(r <= stop_factor for r in ratios):
            break
        lag = lagging_output(ratios)
        cost, po = mw.costs(y[None], val)[0], mw.output_costs(y[None], val)[0]
        floor = mw.noise_costs(val, noise)
        taken = taken_keys(model)
        n_effects = sum(s.cand.effect != "term" for s in model.effects)
        tries = [g for g in groups if g.key not in taken] if len(model.groups) < max_groups else []
        if n_effects < max_effects:
            tries += [c for c in effects if c.key not in taken and c.effect not in taken]
        best = None
        for cand in tries:
            if isinstance(cand, ParameterGroup):
                trial, beyond, p = group_trial(model, cand, est, params, alpha)
                yt, tw = trial.y(val), trial.window()
            else:
                trial, effect, p, yt = effect_trial(model, mw, cand, est, val)  # as forward selection judges it
                if trial is None:
                    trial = model.copy()
                    trial.effects.append(Selected(cand, p, effect))
                    tw = mw
                else:
                    tw = trial.window()
                beyond = cand.beyond_limits(p)
            d = cost - tw.costs(yt[None], val)[0]
            po_t = tw.output_costs(yt[None], val)[0]
            g = judged_gain(po, po_t, lag, floor)
            p_val = paired_test(d)[1]
            tested.append({"effect": cand.effect, "channel": cand.channel,
                           **({"group": cand.name} if isinstance(cand, ParameterGroup) else {}), "round": round_ + 1,
                           "readmitted": True, "parameters": {k: round(v, 6) for k, v in p.items()},
                           "relative_gain": round(float(d.sum() / max(cost.sum(), 1e-12)), 4), "output_gain": round(g, 4),
                           "p_value": p_val, "folds": 1})
            if progress:
                print(f"  again {round_ + 1}: {cand.key:28s} gain {100 * max(g, -9.99):6.1f} %  p = {p_val:.2g}", flush=True)
            if p_val < alpha and g >= min_gain and beyond and (best is None or g > best[0]):
                best = (g, trial, cand)
        if best is None:
            break
        model = best[1]
        if not isinstance(best[2], ParameterGroup):
            model.refit_parameters(est, effects=True)  # the grid's value refined, with every group, by least squares
    return model


#: Acceptance judges a change by the share of the error above the noise it removes (:func:`windows.gain` with a floor):
#: what is left to explain, not the noise, which no model removes. A yaw inertia 6 % low beside a main thrust drift
#: removed 8 % of the total and 11 % of the error above the noise (truth-plant seed 27).
ABOVE_NOISE = True

#: An output whose validation error is still this many times its noise while the other's is at most half as far
#: (in noise units) lags behind: a candidate may then be accepted on that output's share of the error alone. The
#: energy normalisation of the cost makes a yaw left far above its noise a small share of the total beside a pitch
#: near its own (a wrong yaw inertia beside a larger pitch cause); only the output that lags is judged so, not one
#: near its noise, where a small share is chance or a neighbour's imitation.
LAGGING_FACTOR = 5.0


def judged_gain(before: np.ndarray, after: np.ndarray, lagging: int | None, floor: np.ndarray | None = None) -> float:
    """What acceptance asks of a change from output costs ``before`` to ``after``: its :func:`gain` (of the error
    above the noise, with ``floor`` the cost the noise alone gives each output), or where an output lags
    (``lagging``, from :func:`lagging_output`) the larger of that and the lagging output's own share."""
    g = gain(before, after, floor if ABOVE_NOISE else None)
    return g if lagging is None else max(g, gain(before[lagging], after[lagging]))


def lagging_output(ratios: list[float]) -> int | None:
    """The index of the output that lags (its RMS error over its noise in ``ratios``), or None."""
    i = int(np.argmax(ratios))
    others = [r for j, r in enumerate(ratios) if j != i]
    if ratios[i] > LAGGING_FACTOR and all(2.0 * r <= ratios[i] for r in others):
        return i
    return None


def polish(model: SelectedModel, est: np.ndarray) -> SelectedModel:
    """A copy with everything selected refitted together on ``est`` (each effect's grids given the others, then
    one least-squares fit of all): the selection's fits were made one term at a time."""
    m = model.copy()
    if not m.size:
        return m
    m.refit_parameters(est)
    m.regrid_effects(est)
    m.refit_parameters(est, effects=True)
    return m


def left(model: SelectedModel, win: Windows, val: np.ndarray, noise: dict[str, float], y_nom_val: np.ndarray) -> tuple[float, float]:
    """What the model leaves on the validation windows: its RMS error over the data's noise in the output where
    that is largest, and its cost as a share of the nominal model's."""
    y = model.y(val)
    share = float(win.costs(y[None], val)[0].sum() / max(win.costs(y_nom_val[None], val)[0].sum(), 1e-300))
    return max(noise_ratios(win, y, val, noise)), share


def swap(model: SelectedModel, pool: list[Any], est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float, *,
         floor: float = 0.0) -> SelectedModel:
    """Replace an accepted group or effect by a parameter group (or the cross reaction's gain) of the same
    axis when the replacement, with what it leaves redundant taken out (backward elimination), is
    simpler and as good on the validation windows (within 2 %, not significantly worse), or as simple and
    better, or replaces an effect by a group that explains the data as well. An axis's
    equation scaled as a whole moves the same (a stronger tail rotor is a lighter, less damped yaw with
    a weaker cross reaction), so forward selection can take a combination of terms for what one wrong
    group explains: the simpler account wins. An effect is also replaced by two groups of its axis that
    explain the data at least as well (a pitch encoder's scale error is a thrust gain and a lighter beam at
    once, which a thrust drift mimics better than either group alone)."""
    for _ in range(3):
        cost_w = model.cost(val)
        cost = float(cost_w.sum())
        taken = {c.key for c in model.items}
        best = None
        for item in model.items:
            rest = without(model, item, est, refit=False)  # the replacement is fitted from the others' values
            rest_w = rest.cost(val)
            rest_po = rest.output_cost(val)
            is_effect = not isinstance(item, ParameterGroup)
            singles = []  # the same-axis groups tried in place of an effect, for pairs
            for cand in pool:
                if cand.key in taken or axis(cand) != axis(item):
                    continue
                trial, _fit = with_candidate(rest, cand, est)
                c_w = trial.cost(val)
                same = [g for g in rest.groups if axis(g) == axis(cand)]
                if c_w.sum() > SWAP_GATE * cost and same:
                    # the others' values were fitted with the item (an axis scaled as a whole: the fit can
                    # stall in the valley between the two accounts): the axis's groups from their nominal values,
                    # and the simpler account without them (a group that stood in for the item goes with it)
                    for start in (rest.at_nominal(same), without_all(rest, same)):
                        t2, _fit = with_candidate(start, cand, est)
                        c2 = t2.cost(val)
                        if c2.sum() < c_w.sum():
                            trial, c_w = t2, c2
                        if c_w.sum() <= SWAP_GATE * cost:
                            break
                if is_effect and isinstance(cand, ParameterGroup):
                    singles.append((float(c_w.sum()), cand, trial))
                if c_w.sum() <= SWAP_GATE * cost:
                    r = _replacement(model, cost_w, trial, c_w, rest_w, rest_po, is_effect and isinstance(cand, ParameterGroup), 0,
                                     est, val, alpha, min_gain, floor)
                    best = r if r is not None and (best is None or r[0] < best[0]) else best
            if best is not None or not singles:
                continue
            # no single group replaces the effect: the two best ones, each with another group of the axis
            tried = set()
            for _c, first, t1 in sorted(singles, key=lambda s: s[0])[:2]:
                for _c2, cand, _t in singles:
                    if cand is first or frozenset((first.key, cand.key)) in tried:
                        continue
                    tried.add(frozenset((first.key, cand.key)))
                    trial, _fit = with_candidate(t1, cand, est)
                    c_w = trial.cost(val)
                    if c_w.sum() <= cost:
                        r = _replacement(model, cost_w, trial, c_w, rest_w, rest_po, True, 1, est, val, alpha, min_gain, floor)
                        best = r if r is not None and (best is None or r[0] < best[0]) else best
        if best is None:
            break
        model = best[1]
    return model


def _replacement(model: SelectedModel, cost_w: np.ndarray, trial: SelectedModel, c_w: np.ndarray, rest_w: np.ndarray,
                 rest_po: np.ndarray, replaces_effect: bool, extra: int, est: np.ndarray, val: np.ndarray, alpha: float,
                 min_gain: float, floor: float = 0.0) -> tuple[tuple[int, float], SelectedModel] | None:
    """``trial`` (validation costs ``c_w``) as a replacement of one item of ``model`` (``cost_w``; ``rest_w``: the
    model without the item), with what it leaves redundant taken out, and its rank (size, cost); None when it
    is not simpler and as good, nor as simple and better (``extra``: the groups it may add for an effect; ``rest_po``: the
    output costs of the model without the item)."""
    cost = float(cost_w.sum())
    # the replacement must pass the test any candidate passes, against the model without the item
    # (a change that is not significant on its own does not replace one that is)
    d_r = rest_w - c_w
    if not (paired_test(d_r)[1] < alpha and gain(rest_po, trial.output_cost(val)) >= min_gain):
        return None
    if model.size > 1 or extra:  # what the replacement leaves redundant goes
        trial = eliminate(trial, est, val, alpha, min_gain)
        c_w = trial.cost(val)
    _, p_worse = paired_test(c_w - cost_w)
    # explains the data as well: within 5 % and not significantly worse, or within 10 % where both are down at the
    # noise (``floor``: the cost the data's noise alone gives), where a few per cent are chance
    tolerance = 1.1 if cost <= 5.0 * floor else 1.05
    as_good = c_w.sum() <= tolerance * cost and not p_worse < alpha
    if extra:  # groups in place of an effect: only when they explain the data at least as well
        ok = replaces_effect and trial.size <= model.size + extra and c_w.sum() <= cost and not p_worse < alpha
    else:  # simpler and as good; or an effect that a parameter change explains as well (then it is not named)
        simpler = as_good and (trial.size < model.size or (trial.size == model.size and replaces_effect))
        ok = simpler or (trial.size <= model.size and c_w.sum() < 0.99 * cost)
    return ((trial.size, float(c_w.sum())), trial) if ok else None


def eliminate(model: SelectedModel, est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float,
              noise: dict[str, float] | None = None) -> SelectedModel:
    """Backward elimination: an accepted group or effect that the others (the groups refitted) explain as
    well is taken out; the weakest first, until every one left is needed. An item whose gain is large enough but
    whose test over the validation windows fails is judged over both folds (fitted on the validation windows,
    tested on the estimation ones too), the test forward selection accepts such a gain by: a term that changes too
    few validation windows for their test to pass whatever the data (four or fewer: p >= 0.0625; a short record,
    or a stop the beam met twice) is needed when it passes there (else every term but one would go), and so is a
    group whose gain is spread thin over many windows (a pitch friction accepted over both folds was dropped by
    the validation windows' test alone: truth-plant seed 288); at half the level where there are validation
    windows enough, as a second test of an item that has had its own, but at the full level where it brings down an
    output that lags without it (:func:`lagging_output`; with every item in, none lags): forward selection would
    not stop without it and would take it again (a yaw inertia 17 % high that left the yaw at seven times its noise
    when it went: truth-plant seed 282). Where an output lags with every item in (a torque outside the vocabulary,
    the yaw at 293 times its noise: the project simulator's saturation seed 142), the half level stays.
    With the data's ``noise``, an item is needed on the share of the output that lags without it, as forward
    selection accepted it."""
    too_few = 0.5 ** val.size >= alpha
    floor = model.win0.noise_cost(val, noise) if noise is not None else 0.0
    while model.size > 1:
        cost = model.cost(val)
        po = model.output_cost(val) if noise is not None else None
        # the output that lags with every item in (an item that leaves it lagging has not brought it down)
        lag_all = lagging_output(noise_ratios(model.window(), model.y(val), val, noise)) if noise is not None else None
        worst = None
        on_val = None  # everything fitted on the validation windows, for a second fold
        for item in model.items:
            m = without(model, item, est)
            y_m = m.y(val)
            mw = m.window()
            d = mw.costs(y_m[None], val)[0] - cost
            rel = float(d.sum() / max(cost.sum(), 1e-12))
            if noise is not None and ABOVE_NOISE:  # of the error above the noise the model with it leaves
                rel = float(d.sum() / max(explainable(float(cost.sum()), float(cost.sum()) - floor), 1e-12))
            lag = None
            if noise is not None:
                lag = lagging_output(noise_ratios(mw, y_m, val, noise))
                if lag is not None:
                    po_m = mw.output_costs(y_m[None], val)[0]
                    rel = max(rel, float((po_m[lag] - po[lag]) / max(po[lag], 1e-12)))
            _, p_val = paired_test(d)
            level = alpha
            vouched = False  # by the few windows it changes, over both folds, as forward selection may have taken it
            if not p_val < alpha and rel >= min_gain:  # the test over both folds, as forward selection may have accepted it
                if on_val is None:
                    on_val = polish(model, val)
                d_est = m.cost(est) - on_val.cost(est)
                p_val = paired_test(np.r_[d, d_est])[1]
                # with validation windows enough, the item's own test has been had: the second one at half the level
                # (but not where it brings down an output that lags without it: the search would take it again there)
                level = alpha if too_few or (lag is not None and lag_all is None) else alpha / 2
                vouched = noise is not None and few_windows_vouch(d, d_est, floor / val.size)
            if not ((p_val < level or vouched) and rel >= min_gain) and (worst is None or rel < worst[0]):
                worst = (rel, m)
        if worst is None:
            break
        model = worst[1]
    return model


#: The starting grid of a saturating drift's initial slope, as multiples of the linear drift's slope (a drift that
#: saturates starts steeper than the line through it); its saturation starts from the grid its class declares
#: (0.1-2.4 per minute: time constants 600 s to 25 s).
SATURATING_SLOPES = (0.8, 1.2, 1.6, 2.2, 3.0)
#: Where it is tried in a thrust gain's place, the starting grid of its initial slope (1/min, in the gain's sign).
SATURATING_STARTS = (0.03, 0.06, 0.12, 0.24, 0.48)


def saturating_drift(model: SelectedModel, est: np.ndarray, val: np.ndarray, progress: bool = False, *,
                     alpha: float, min_gain: float) -> SelectedModel:
    """A linear thrust drift beside its own rotor's thrust gain tried as one drift that saturates in their place.

    A motor warming up to its running temperature drifts fast at first and then levels off; over a record that is a
    line and a constant, so a linear drift is selected with the rotor's thrust gain beside it (truth-plant seed 347:
    a main thrust 29.5 % down with a time constant of 124 s over a 180 s record, named a drift of -0.074 per minute
    and a main thrust x 0.96). The drift that saturates, fitted with everything else on ``est`` and the thrust gain at
    nominal, replaces the two where it explains the validation windows at least as well: the same number of
    parameters, and one cause where there were two. A rig whose rotor is weaker from the start keeps its thrust gain:
    a drift starts from the nominal thrust.

    A thrust gain selected alone is tried too: a drift that saturates early in the record looks like a gain over the
    rest of it (seed 318: the main thrust 21 % up with a time constant of 144 s over 240 s, beside a heavier beam
    from 129 s on, named a main thrust x 1.07). There the drift is one parameter more, so it replaces the gain only as
    forward selection would admit it, and only where the record resolves it."""
    for sel in list(model.effects):
        if sel.cand.effect != "thrust_drift" or sel.cand.cls is SaturatingThrustDrift:
            continue
        thrust = [g for g in model.groups if g.name == f"{sel.cand.channel}_thrust"]
        if not thrust:
            continue
        rest = without_all(model, thrust)
        rest.effects = [s for s in rest.effects if s is not sel]
        slopes = np.clip(sel.params["drift_per_min"] * np.array(SATURATING_SLOPES), -0.5, 0.5)
        trial, c_model, c_trial = _saturating_trial(model, rest, sel.cand.channel, slopes, est, val)
        ok = bool(c_trial.sum() <= c_model.sum())
        if progress:
            p = trial.effects[-1].params
            print(f"  {sel.cand.key} with {thrust[0].name} as one drift that saturates (drift_per_min {p['drift_per_min']:.4g}, "
                  f"saturation_per_min {p['saturation_per_min']:.3g}): validation cost {c_trial.sum():.4g} against "
                  f"{c_model.sum():.4g}: {'taken' if ok else 'not taken'}", flush=True)
        if ok:
            model = trial
    for g in [g for g in model.groups if g.name in ("main_thrust", "tail_thrust")]:
        # a thrust gain alone, where a drift that saturates explains the validation windows better by the share and
        # the test forward selection asks (``min_gain``, ``alpha``; over both folds where the validation windows alone
        # do not vouch for it) and the record resolves it (:func:`_resolved_drift`)
        if any(s.cand.effect == "thrust_drift" and s.cand.channel == g.channel for s in model.effects):
            continue
        f = math.exp(model.logf.get(g.free[0][0], 0.0))
        slopes = math.copysign(1.0, f - 1.0) * np.array(SATURATING_STARTS)
        trial, c_model, c_trial = _saturating_trial(model, without_all(model, [g]), g.channel, slopes, est, val)
        d = c_model - c_trial
        _, p_val = paired_test(d)
        large = c_trial.sum() <= (1.0 - min_gain) * c_model.sum()
        if large and not p_val < alpha:  # the second fold: fitted on the validation windows, judged on the estimation ones
            p_val = paired_test(np.r_[d, polish(model, val).cost(est) - polish(trial, val).cost(est)])[1]
        ok = bool(large and p_val < alpha and _resolved_drift(trial.effects[-1], model.win0.ds.t))
        if progress:
            p = trial.effects[-1].params
            print(f"  {g.name} as a drift that saturates (drift_per_min {p['drift_per_min']:.4g}, saturation_per_min "
                  f"{p['saturation_per_min']:.3g}): validation cost {c_trial.sum():.4g} against {c_model.sum():.4g}, "
                  f"p = {p_val:.2g}: {'taken' if ok else 'not taken'}", flush=True)
        if ok:
            model = trial
    return model


def _saturating_trial(model: SelectedModel, rest: SelectedModel, channel: str, slopes: np.ndarray, est: np.ndarray,
                      val: np.ndarray) -> tuple[SelectedModel, np.ndarray, np.ndarray]:
    """``rest`` with a drift that saturates on ``channel`` fitted with everything else on ``est``, from the initial
    slopes ``slopes`` (1/min) and the saturations its class declares; with ``model``'s and its validation costs per
    window."""
    grids = {"drift_per_min": slopes, "saturation_per_min": np.array(SaturatingThrustDrift.PARAMETERS["saturation_per_min"].grid)}
    trial, _ = with_candidate(rest, Candidate(SaturatingThrustDrift, channel, grids), est)
    return trial, model.cost(val), trial.cost(val)


def _resolved_drift(sel: Selected, t: np.ndarray) -> bool:
    """A drift that saturates, fitted in a thrust gain's place, is a drift the record resolves: none of its
    parameters at a bound (a slope at its bound, or a time constant at its shortest, is a gain with a ramp at the
    start: truth-plant seeds 363 and 333, rigs whose main rotor is 30 % and 9 % strong from the start) and its
    mean slope over the record beyond the drift's detection limit (the initial slope of one that saturates is
    steeper than the record shows: seed 287, a slope of 0.0201 per minute at the start that the refit on every
    window left within the limit)."""
    for name, v in sel.params.items():
        lo, hi = sel.cand.bounds[name]
        if not lo + 0.02 * (hi - lo) < v < hi - 0.02 * (hi - lo):
            return False
    duration_s = float(t[-1] - t[0])
    mean_per_min = float(sel.effect.change_over(duration_s)) * 60.0 / duration_s
    return abs(mean_per_min) > sel.cand.specs["drift_per_min"].detection_limit


def final_refit(model: SelectedModel, every: np.ndarray, alpha: float
                ) -> tuple[SelectedModel, np.ndarray, list[str], np.ndarray | None]:
    """Everything selected refitted together on every window (each effect's parameters by its grids,
    then the groups' factors and the effects' continuous parameters in one least-squares fit); an effect
    refitted to within its detection limit is dropped, and so is a group whose factors are not
    significantly off the nominal values (window-clustered Wald test); the rest refitted. Returns the model, the
    groups' covariance, what was dropped, and the covariance of every fitted parameter (the groups' factors, then
    the effects' continuous parameters in order; None without any)."""
    dropped: list[str] = []
    cov = np.zeros((0, 0))
    full = None
    while True:
        model.refit_parameters(every)
        model.regrid_effects(every)  # the grids first (whole-sample delays have no gradient)
        fit = model.refit_parameters(every, effects=True)
        full = None if fit is None or fit.jac.size == 0 else clustered_covariance(fit.jac, fit.fun, fit.jac.shape[1], every.size)
        weak = [s.cand.key for s in model.effects if not s.cand.beyond_limits(s.params)]
        if weak:  # refitted to within its detection limit: no effect after all
            dropped += weak
            model.effects = [s for s in model.effects if s.cand.beyond_limits(s.params)]
            continue
        if not model.groups:
            break
        cov = covariance(fit, every.size)
        keep, j = [], 0
        for g in model.groups:
            k = len(g.free)
            sl = slice(j, j + k)
            j += k
            x = fit.x[sl]
            if np.max(np.abs(x)) > PARAMETER_DETECTION_LOG and wald_p(x, cov[sl, sl]) < alpha:
                keep.append(g)
            else:
                dropped.append(g.name)
        if len(keep) == len(model.groups):
            break
        model.groups = keep
        model.logf = {n: v for n, v in model.logf.items() if any(n in names for g in keep for names in g.free)}
        cov = np.zeros((0, 0))
        if not keep and not model.effects:
            break
    return model, cov, dropped, full
