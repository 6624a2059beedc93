"""The diagnosis of one record (:func:`diagnose`): the windows, the search, the final refit, the
findings and the verdict; docs/diagnosis.md describes the method."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from trms_identification.datasets import Dataset
from trms_sim.effects import Effect
from trms_sim.params import ModelParams, default_params

from .candidates import ParameterGroup, candidates, excited_rotors, parameter_groups
from .change import change_instead_of_drift, change_on_parts, change_text, schedule_of
from .findings import Finding, effect_findings, group_findings, note_admission
from .model import SelectedModel, axis, rebased
from .selection import eliminate, final_refit, left, polish, readmit, saturating_drift, search
from .statistics import change_point, noise_level, paired_test
from .terms import discover, imitated, replace_groups, replace_torque_effects
from .windows import OUTPUTS, Windows, fits, noise_ratios, rms

__all__ = ["Verdict", "Diagnosis", "diagnose", "SECOND_PATH_NOISE", "SECOND_PATH_SHARE"]

#: ``explained``: causes accepted, and the extended model's validation error within ``noise_factor`` times the noise
#: in both outputs; ``partly_explained``: causes accepted, but the extended model leaves more than that (how much
#: and where: ``rms_extended_rad``, ``departures_extended``); ``none``: nothing accepted and the nominal model
#: within the noise; ``unexplained``: nothing accepted, the error above the noise; ``not_identifiable``: too short,
#: or no rotor excited.
Verdict = Literal["explained", "partly_explained", "none", "unexplained", "not_identifiable"]

#: The search runs again without its first choice when the selected model leaves more than this (times
#: ``stop_factor`` times the noise) and more than ``SECOND_PATH_SHARE`` of the nominal model's validation cost.
SECOND_PATH_NOISE = 1.5
SECOND_PATH_SHARE = 0.03

#: After a term has changed an axis's account, the effects of that axis are tried again beside its groups
#: (:func:`selection.readmit`): one that selection judged beside what the term now explains was hidden there (a main
#: thrust drift beside a cable that stiffens, truth-plant seed 2).
READMIT_EFFECTS = True
#: ... on the axes the term stage changed, and on those whose output it moved by ``min_gain`` of the cost: a yaw term
#: moves the pitch too, through the gyroscopic torque of the yaw's rate (a pitch friction 22 % high beside a cable that
#: stiffens, truth-plant seed 15).
READMIT_ECHO = True


@dataclass
class Diagnosis:
    """Everything :func:`diagnose` found."""

    verdict: Verdict
    findings: list[Finding]
    fit_nominal: dict[str, float]
    fit_extended: dict[str, float]
    scheme: str
    split: str
    tested: list[dict[str, Any]] = field(default_factory=list)
    reason: str = ""
    noise_rad: dict[str, float] = field(default_factory=dict)
    rms_nominal_rad: dict[str, float] = field(default_factory=dict)
    rms_extended_rad: dict[str, float] = field(default_factory=dict)  # validation RMS error of the extended model
    departures: list[dict[str, Any]] = field(default_factory=list)  # the nominal model's worst validation windows
    departures_extended: list[dict[str, Any]] = field(default_factory=list)  # the extended model's
    elapsed_s: float = 0.0
    effects: list[Effect] = field(default_factory=list, repr=False)
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False)  # t, measured, nominal, extended (validation windows)
    params: ModelParams | None = None  # the corrected parameters (the given ones where no group was accepted)
    dropped: list[str] = field(default_factory=list)  # groups not significantly off, effects within their limits, at the final refit
    change: dict[str, Any] | None = None  # a change of the rig within the record (change_point, or change.py's parts; "in_model")


def diagnose(ds: Dataset, *, params: ModelParams | None = None, window_s: float = 5.0, alpha: float = 0.05,
             min_gain: float = 0.10, max_effects: int = 2, max_groups: int = 5, noise_factor: float = 5.0, stop_factor: float = 2.0,
             parameters: bool = True, terms: bool = True, lock_pitch: bool = False, lock_yaw: bool = False,
             fit_initial_rates: bool = False, progress: bool = False) -> Diagnosis:
    """Diagnose a record against the nominal model: which effects of the vocabulary and, with
    ``parameters``, which wrong parameter groups explain where the model departs from the data.

    Parameters
    ----------
    ds
        The record (:func:`trms_identification.datasets.load` of a bag or CSV), in model conventions.
    params
        The nominal model's parameters (default: the Feedback 33-220 set, or a calibrated set).
    window_s
        Length of the windows each re-initialised from the measured state, s.
    alpha, min_gain
        A candidate is accepted when the paired test over validation windows gives p < ``alpha`` and it
        removes at least ``min_gain`` of the error of the model so far.
    max_effects, max_groups
        At most this many effects and parameter groups are selected.
    noise_factor, stop_factor
        The nominal model is ``none`` within ``noise_factor`` times the noise; selection stops within
        ``stop_factor`` times the noise.
    parameters, terms
        Also test wrong parameter groups; also search the library of missing terms when the selected model
        leaves the error above ``noise_factor`` times the noise (where the verdict would be partly_explained)
        and the record holds no change of the rig (:func:`~.statistics.change_point`).
    fit_initial_rates
        Also estimate each window's initial pitch and yaw rates (:mod:`.windows`): a measured rate noisier than
        its angle then costs no window its fit. An experiment, not for use yet: the selection's thresholds were
        set with the measured rates, and on the truth plant it named 137 of 180 held-out records right against
        132 but 42 of the 60 development ones against 53 (179 of 240 against 185), and lost 17 tests of the suites
        (docs/validation.md); ``benchmarks/bench_diagnosis_accuracy.py --fit-initial-rates`` measures it.

    Returns
    -------
    Diagnosis
        The verdict, the findings (ordered by gain), the fits, every candidate tested and the corrected
        parameters with the accepted effects (``params``, ``effects``: the extended model).

    Examples
    --------
    >>> import numpy as np
    >>> from trms_identification.datasets import from_columns
    >>> from trms_sim import simulate
    >>> from trms_sim.effects import DeadZone
    >>> rng = np.random.default_rng(1)
    >>> u = np.column_stack([np.repeat(rng.uniform(-0.7, 1.8, 60), 100), np.repeat(rng.uniform(-1.4, 1.4, 60), 100)])
    >>> tr = simulate(u, 0.01, effects=[DeadZone("main", 0.3)], substeps=2)
    >>> ds = from_columns("example", {"t": tr.t[:-1], "u_main": u[:, 0], "u_tail": u[:, 1],
    ...                               "pitch": tr.pitch[:-1] + rng.normal(0, 1e-3, 6000), "yaw": tr.yaw[:-1] + rng.normal(0, 1e-3, 6000)})
    >>> d = diagnose(ds, parameters=False)
    >>> [(f.effect, f.channel, round(f.parameters["threshold_v"]["value"], 2)) for f in d.findings]
    [('dead_zone', 'main', 0.3)]
    """
    started = time.monotonic()
    params = params or default_params()
    scheme = (f"windows of {window_s:g} s re-initialised from the measured state (angles, rates; rotor states from the input)"
              + ("; each window's initial rates fitted" if fit_initial_rates else ""))
    win = Windows(ds, params, window_s, lock_pitch, lock_yaw, fit_rates=fit_initial_rates)
    w = win.starts.size
    est, val = np.arange(0, w, 2), np.arange(1, w, 2)
    split = f"{w} windows: even ones ({est.size}) estimate, odd ones ({val.size}) validate"
    if val.size < 3 or est.size < 3:
        return Diagnosis(verdict="not_identifiable", findings=[], fit_nominal={}, fit_extended={}, scheme=scheme, split=split,
                         reason=f"{ds.t[-1] - ds.t[0]:.1f} s of data give {w} windows of {window_s:g} s; at least 6 are needed",
                         elapsed_s=time.monotonic() - started, params=params)
    if not excited_rotors(ds):
        return Diagnosis(verdict="not_identifiable", findings=[], fit_nominal={}, fit_extended={}, scheme=scheme, split=split,
                         reason="neither rotor's voltage changes: no excitation", elapsed_s=time.monotonic() - started,
                         params=params)
    noise = {name: noise_level(ds.y[:, i]) for i, name in enumerate(OUTPUTS)}
    every = np.arange(w)
    y_nom = win.simulate([], 1, every)  # every window once (a window's rows are the same alone or in a batch)
    y_nom_val = y_nom[0][val]
    fit_nominal = fits(win, y_nom_val, val)
    rms_nom = dict(zip(OUTPUTS, rms(win, y_nom_val, val)))
    every_candidate: list[Any] = [*candidates(ds), *(parameter_groups(ds, params, lock_pitch=lock_pitch, lock_yaw=lock_yaw)
                                                     if parameters else [])]
    groups = [c for c in every_candidate if isinstance(c, ParameterGroup)]
    options = dict(alpha=alpha, min_gain=min_gain, max_effects=max_effects, max_groups=max_groups, parameters=parameters,
                   stop_factor=stop_factor, progress=progress)
    model, tested, first = search(win, every_candidate, est, val, noise, y_nom_val, params, **options)
    polished = polish(model, est)  # judged with everything refitted together; the final refit starts from the selection's values
    left_noise, share = left(polished, win, val, noise, y_nom_val) if first is not None else (0.0, 0.0)
    path = 1  # the search path whose model is kept
    if left_noise > SECOND_PATH_NOISE * stop_factor and share > SECOND_PATH_SHARE:
        # greedy selection can take a first step that an account of two terms beats by far (a cross reaction's
        # lead-lag for a faster tail rotor with a thrust drift): with the error still above the noise and a
        # sizeable share of the nominal model's left unexplained, the search again without its first choice; that
        # path is kept when it explains the validation windows better (paired test, and by at least min_gain for
        # each term more). A right account can leave the error far above the noise (a loop that saturates, a
        # beam that loops over: what no candidate models), but it leaves a small share of the nominal error.
        if progress:
            print(f"  {model.names} leave {left_noise:.3g} times the noise and {100 * share:.2g} % of the nominal cost: "
                  f"the search again without {first}", flush=True)
        alt, tested_alt, _ = search(win, every_candidate, est, val, noise, y_nom_val, params, exclude=frozenset({first}), **options)
        alt = polish(alt, est)
        c_m, c_a = (win.costs((m.y(val) if m.size else y_nom_val)[None], val)[0] for m in (polished, alt))
        d = c_m - c_a
        extra = max(1, alt.size - model.size)  # each term more pays its min_gain
        better = alt.size > 0 and paired_test(d)[1] < alpha and c_a.sum() <= (1.0 - min_gain) ** extra * c_m.sum()
        for t in tested_alt:
            t["path"] = 2
        tested += tested_alt
        if progress:
            print(f"  second path {alt.names}: "
                  f"{'kept' if better else 'not kept'} (validation cost {c_a.sum():.4g} against {c_m.sum():.4g})", flush=True)
        if better:
            model, path = alt, 2
    before_terms = model.copy()
    t_from = ds.t[win.idx[:, 0]]
    rms_w = np.sqrt(np.mean((y_nom[0] - win.y_win[every]) ** 2, axis=1))  # (windows, outputs), rad
    change = change_point(win.costs(y_nom, every)[0], t_from, ds.t[win.idx[:, -1]], rms_w)
    if terms and change is not None and progress:
        print("  the rig changes within the record: no missing term is searched over both parts", flush=True)
    if terms and change is None:
        # (no term over a record whose rig changes: there a fixed function of the state that follows the change
        # stands in for it, on the real added-mass record a pitch torque in the tail rotor's state, which the yaw
        # loop moves otherwise after the mass went on; the report says to diagnose each part)
        # what no effect and no parameter explains: a term of the library, proposed from the residual torque
        # the first path's model was polished above already (the same fit again gives the same values)
        base = (polished if path == 1 else polish(model, est)) if model.size else model
        ratios = dict(zip(OUTPUTS, noise_ratios(win, base.y(val) if base.size else y_nom_val, val, noise)))
        if progress:
            print("  left against the noise before the terms: " + ", ".join(f"{o} {v:.3g}" for o, v in ratios.items()), flush=True)
        if max(ratios.values()) > noise_factor:  # only where the verdict would otherwise be partly_explained
            extended, tested_terms = discover(base, win, est, val, noise, alpha=alpha, min_gain=min_gain, stop_factor=stop_factor,
                                              groups=groups, progress=progress)
            tested += [{**t, "path": path} for t in tested_terms]
            if extended.size > base.size or len(extended.groups) < len(base.groups):
                # a term added, or one in a group's place: on the axes whose account changed, a group an effect had
                # taken in may be needed now (the other axis's groups were judged beside the same account of it); what
                # the rest explains as well goes
                changed = {axis(i) for i in extended.items if i not in base.items}
                changed |= {axis(i) for i in base.items if i not in extended.items}
                if READMIT_ECHO:
                    # and the axes whose output the term stage moved by as much as a candidate must explain: a yaw
                    # term moves the pitch too (the gyroscopic torque of the yaw's rate)
                    after = dict(zip(OUTPUTS, noise_ratios(win, extended.y(val), val, noise)))
                    changed |= {o for o in OUTPUTS if abs(1.0 - (after[o] / ratios[o]) ** 2) >= min_gain}
                again = [g for g in groups if axis(g) in changed or "both" in changed]
                again_effects = ([c for c in every_candidate if not isinstance(c, ParameterGroup)
                                  and (axis(c) in changed or "both" in changed)] if READMIT_EFFECTS else [])
                if parameters and again and len(extended.groups) < max_groups:
                    tested_again: list[dict[str, Any]] = []
                    extended = readmit(extended, again, est, val, noise, params, alpha=alpha, min_gain=min_gain,
                                       max_groups=max_groups, stop_factor=stop_factor, tested=tested_again,
                                       progress=progress, effects=again_effects, max_effects=max_effects)
                    tested += [{**t, "path": path} for t in tested_again]
                model = eliminate(extended, est, val, alpha, min_gain, noise)
            elif extended is not base:
                model = extended
        elif (torque := imitated(base)) or (base.groups and max(ratios.values()) > stop_factor):
            # within the noise's reach, but a term may fit better than an effect that imitates it, or, where the
            # error is above where selection stops, than a group selected before any term was searched (a pitch
            # inertia had stood in for the beam's centrifugal torque)
            tested_terms = []
            replaced = replace_torque_effects(base, est, val, alpha, tested_terms, progress) if torque else base
            if replaced.groups and max(ratios.values()) > stop_factor:
                replaced = replace_groups(replaced, est, val, alpha, min_gain, tested_terms, progress)
            tested += [{**t, "path": path} for t in tested_terms]
            if replaced is not base:
                model = replaced
    with_terms = model.size > before_terms.size
    if parameters:
        # a drift beside its rotor's thrust gain, or the gain alone: one drift that saturates?
        model = saturating_drift(model, est, val, progress, alpha=alpha, min_gain=min_gain)
    model, cov, dropped, cov_all = final_refit(model, np.arange(w), alpha)
    if with_terms and not _follows(model, val, rms_nom, noise):
        # refitted on every window, the terms leave a model that runs away where the selection's did not (a
        # negative damping met at a larger rate): the account without them
        if progress:
            print(f"  {model.names} run away when refitted on every window: without the terms", flush=True)
        model, cov, dropped, cov_all = final_refit(before_terms, np.arange(w), alpha)
    # a model that leaves every output within stop_factor times the noise leaves nothing a change could explain, as
    # forward selection stops there; but a thrust drift may be a step it imitates
    drift = any(s.cand.effect == "thrust_drift" for s in model.effects)
    look = parameters and (drift or left(model, win, val, noise, y_nom_val)[0] > stop_factor)
    jump = change if change is not None and "group" not in change and drift else None
    if jump is not None:
        # the nominal model's error jumps and the selection took a thrust drift: the step it may imitate is sought on
        # parts, in the drift's place, as where the error shows no jump; the jump is kept as it is where no group's
        # change stands (truth-plant seeds 93, 260, 280: a beam's load changed, named a main thrust drift beside the
        # jump). Without a drift the jump is reported alone: on the real added-mass record, which the calibrated
        # model leaves at 350 times the quantum, the change fitted on parts is no physical account (the beam's load
        # with its gravity x 2.86 and its inertia x 0.27: a mass put on lowers no inertia)
        change = None
    if change is None and look:
        # a change the nominal model's error does not show by a jump: parameters fitted on parts, on top of the model
        # (a step named as a thrust drift: the change in the drift's place)
        reported, change = change_instead_of_drift(model, groups, est, val, t_from, alpha, min_gain, progress)
        if progress and change is not None:
            print(f"  {change_text(change)}", flush=True)
        if reported is not model:
            model, cov, more, cov_all = final_refit(reported, np.arange(w), alpha)
            dropped += more
    on_nominal = False
    if change is None and look and model.groups:
        # a change the selected groups took in as a compromise of both parts (a gravity and a thrust between the two
        # beams): located on the nominal model; it stands only if it is located again on top of what the selection
        # with it in the model finds (a cause the nominal model lacks is no change)
        found = change_on_parts(SelectedModel(win), groups, est, val, t_from, alpha, min_gain, progress)
        change, on_nominal = (None, False) if found is None else (found[0], True)
    if change is None and jump is not None:
        change = jump
    if change is not None and "group" in change and parameters:
        # the rig changed within the record: what holds throughout is selected again with the change in the model
        # (its parameters per window, before and after), no longer as a compromise of both parts
        with_change = _selected_with_change(win, change, every_candidate, groups, est, val, t_from, noise, options,
                                            located_again=on_nominal)
        if with_change is not None and on_nominal:
            # two accounts of the record, with and without the change: the change's where it explains the validation
            # windows better (the paired test, and by min_gain), as the second search path is kept
            c_without, c_with = model.cost(val), with_change[0].cost(val)
            if progress:
                print(f"  validation cost with the change {c_with.sum():.4g} against {c_without.sum():.4g} without", flush=True)
            if not (paired_test(c_without - c_with)[1] < alpha and c_with.sum() <= (1.0 - min_gain) * c_without.sum()):
                with_change = None
        if with_change is None:
            change = jump  # (the nominal error's jump, where there is one, is still said)
            if progress:
                print("  the change does not stand on top of the causes selected with it: no change of a group", flush=True)
        else:
            model, cov, dropped, cov_all, change, tested_c = with_change
            tested += tested_c
            path = CHANGE_PATH
    effects = model.effect_list
    in_model = bool(model.win0.schedule)  # a change within the record, in the model
    y_ext_val = model.y(val) if (effects or model.groups or in_model) else y_nom_val
    fit_extended = fits(win, y_ext_val, val)
    rms_ext = dict(zip(OUTPUTS, rms(win, y_ext_val, val)))
    findings = [*effect_findings(model, val, y_ext_val, fit_extended, y_nom_val, cov_all),
                *group_findings(model, cov, val, y_ext_val, fit_extended, y_nom_val, alpha)]
    note_admission(findings, tested, path, alpha)
    findings.sort(key=lambda f: -max(f.gain.values()))
    verdict: Verdict
    if findings or in_model:
        within = all(rms_ext[o] <= noise_factor * noise[o] for o in OUTPUTS)
        verdict = "explained" if within else "partly_explained"
    else:
        within = all(rms_nom[o] <= noise_factor * noise[o] for o in OUTPUTS)
        verdict = "none" if within else "unexplained"
    departures = _departures(win, y_nom_val, val, noise)
    departures_ext = _departures(win, y_ext_val, val, noise) if (findings or in_model) else departures
    series = {"t": ds.t[win.idx[val]].ravel(), "measured": win.y_win[val].reshape(-1, 2), "nominal": y_nom_val.reshape(-1, 2),
              "extended": y_ext_val.reshape(-1, 2), "u": ds.u[win.idx[val]].reshape(-1, 2)}
    return Diagnosis(verdict=verdict, findings=findings, fit_nominal={k: round(v, 2) for k, v in fit_nominal.items()},
                     fit_extended={k: round(v, 2) for k, v in fit_extended.items()}, scheme=scheme, split=split, tested=tested,
                     noise_rad=noise, rms_nominal_rad=rms_nom, rms_extended_rad=rms_ext, departures=departures,
                     departures_extended=departures_ext, elapsed_s=time.monotonic() - started,
                     effects=effects, series=series, params=model.params(), dropped=dropped, change=change)


#: The search path of a selection made with a change located within the record in the model.
CHANGE_PATH = 3


def _selected_with_change(win: Windows, change: dict[str, Any], every_candidate: list[Any], groups: list[ParameterGroup],
                          est: np.ndarray, val: np.ndarray, t_from: np.ndarray, noise: dict[str, float], options: dict[str, Any],
                          located_again: bool = False
                          ) -> tuple[SelectedModel, np.ndarray, list[str], np.ndarray | None, dict[str, Any], list[dict[str, Any]]] | None:
    """The selection on windows whose parameters jump as ``change`` says (what they are before it a cause like any
    other), the change then located again on top of what was selected (its values no longer bent by a cause that
    holds throughout), and the final refit with it: the model, its covariances, what was dropped, the change and
    every candidate tested. None where ``located_again`` is asked and the change is not."""
    n = win.starts.size
    schedule = schedule_of(change, n)
    win_c = win.with_schedule(schedule)
    if options["progress"]:
        jump = ", ".join(f"{k} x {v[-1]:.3g}" for k, v in schedule.items())
        print(f"  with the change in the model ({jump} from {change['at_s']:g} s on): the selection again", flush=True)
    # the window the change falls in is part one rig and part the other: the two beside it judged on neither side
    # (truth-plant seed 417: a heavier beam from 52 s on, the window 51-56 s at 28 times the noise, every other within 6)
    mixed = beside_change(change["windows_before"], n)
    keep_est, keep_val = est[~np.isin(est, mixed)], val[~np.isin(val, mixed)]
    if options["progress"]:
        print(f"  the windows from {win.ds.t[win.idx[mixed[0], 0]]:g} s to {win.ds.t[win.idx[mixed[-1], -1]]:g} s hold the change: "
              "judged on neither side", flush=True)
    y_c_val = win_c.simulate([], 1, keep_val)[0]
    model, tested, _ = search(win_c, every_candidate, keep_est, keep_val, noise, y_c_val, win.params, **options)
    again = change_on_parts(rebased(model, win), groups, est, val, t_from, options["alpha"], options["min_gain"], options["progress"])
    if again is None and located_again:
        return None
    if again is not None:
        change = again[0]
        model = rebased(model, win.with_schedule(schedule_of(change, n)))
        mixed = beside_change(change["windows_before"], n)
    # on the windows away from the change, as the final refit: a drift that saturates in a thrust gain's place?
    model = saturating_drift(model, est[~np.isin(est, mixed)], val[~np.isin(val, mixed)], options["progress"],
                             alpha=options["alpha"], min_gain=options["min_gain"])
    model, cov, dropped, cov_all = final_refit(model, np.delete(np.arange(n), mixed), options["alpha"])
    # the values on each side as the final refit leaves them (the group's own factor before, the jump after it)
    final, nominal = model.params().as_dict(), win.params.as_dict()
    jump = {nm: float(f[-1]) for nm, f in model.win0.schedule.items()}
    change = {**change, "in_model": True,
              "before": {nm: round(final[nm], 6) for nm in jump}, "after": {nm: round(final[nm] * j, 6) for nm, j in jump.items()},
              "factor_before": {nm: round(final[nm] / nominal[nm], 4) for nm in jump},
              "factor_after": {nm: round(final[nm] * j / nominal[nm], 4) for nm, j in jump.items()}}
    return model, cov, dropped, cov_all, change, [{**t, "path": CHANGE_PATH} for t in tested]


def beside_change(k: int, n: int) -> np.ndarray:
    """The two windows beside a change located between windows ``k - 1`` and ``k`` (of ``n``): the change falls in
    one of them or between them, and which one the windows cannot tell (their costs depend on every other cause)."""
    return np.unique(np.clip([k - 1, k], 0, n - 1))


def _follows(model: SelectedModel, val: np.ndarray, rms_nom: dict[str, float], noise: dict[str, float]) -> bool:
    """Whether ``model`` simulates the validation windows finitely and, per output, within 10 times the nominal
    model's RMS error there (``rms_nom``, rad) or the noise: a refit that ran into an unstable set does not."""
    if not model.size:
        return True
    y = model.y(val)
    if not np.all(np.isfinite(y)) or np.max(np.abs(y)) >= 1e3:  # (a simulation that overflowed is held at 1e3 rad)
        return False
    return all(r <= 10.0 * max(rms_nom[o], noise[o]) for r, o in zip(rms(model.win0, y, val), OUTPUTS))


def _departures(win: Windows, y_nom: np.ndarray, windows: np.ndarray, noise: dict[str, float]) -> list[dict[str, Any]]:
    """Where a model (simulated ``y_nom`` over ``windows``) departs most: the worst windows with their operating region."""
    out = []
    for k, w in enumerate(windows):
        sel = win.idx[w]
        rms_w = rms(win, y_nom[k:k + 1], windows[k:k + 1])
        for i, name in enumerate(OUTPUTS):
            u = win.ds.u[sel]
            region = []
            if np.any(u[:, 0] < -0.05) or np.any(u[:, 1] < -0.05):
                region.append("backward rotation")
            if np.mean(np.abs(u) < 0.5) > 0.5:
                region.append("small voltages")
            if np.max(np.abs(win.ds.y[sel, 1])) > 1.0:
                region.append("large yaw")
            out.append({"output": name, "from_s": round(float(win.ds.t[sel[0]]), 2), "to_s": round(float(win.ds.t[sel[-1]]), 2),
                        "rms_rad": round(rms_w[i], 5), "noise_rad": round(noise[name], 5), "region": ", ".join(region) or "nominal range"})
    out.sort(key=lambda r: -r["rms_rad"] / max(r["noise_rad"], 1e-4))
    return out[:8]
