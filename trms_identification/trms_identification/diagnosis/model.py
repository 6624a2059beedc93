"""The model under selection (:class:`SelectedModel`): log factors on the parameters of the accepted
groups and the accepted effects, and how a candidate joins it or an accepted item leaves it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trms_sim.effects import Effect
from trms_sim.params import ModelParams, params_from_mapping

from .candidates import PARAMETER_DETECTION_LOG, PARAMETER_PROBE_LOG, Candidate, ParameterGroup
from .fitting import Fit, fit_grid, lsq, overrides, residuals
from .windows import Windows

__all__ = ["Selected", "SelectedModel", "without", "without_all", "with_candidate", "with_joint_effect", "axis"]


@dataclass(frozen=True)
class Selected:
    """An accepted effect: its candidate, its fitted parameters and the effect they build."""

    cand: Candidate
    params: dict[str, float]
    effect: Effect

    @classmethod
    def of(cls, cand: Candidate, params: dict[str, float]) -> Selected:
        return cls(cand, params, cand.build(params))


class SelectedModel:
    """The model under selection: log factors on the parameters of accepted groups and accepted effects."""

    def __init__(self, win0: Windows) -> None:
        self.win0 = win0
        self.groups: list[ParameterGroup] = []
        self.logf: dict[str, float] = {}
        self.effects: list[Selected] = []
        self._win = win0

    @property
    def free(self) -> list[tuple[str, ...]]:
        return [names for g in self.groups for names in g.free]

    @property
    def x(self) -> np.ndarray:
        return np.array([self.logf.get(names[0], 0.0) for names in self.free])

    @property
    def effect_list(self) -> list[Effect]:
        return [s.effect for s in self.effects]

    @property
    def slots(self) -> list[tuple[Candidate, dict[str, float]]]:
        """The accepted effects as least-squares slots (candidate, fitted values)."""
        return [(s.cand, s.params) for s in self.effects]

    def set_effects(self, values: list[dict[str, float]]) -> None:
        """The accepted effects with new fitted values (in order)."""
        self.effects = [Selected.of(s.cand, p) for s, p in zip(self.effects, values)]

    def params(self) -> ModelParams:
        base = self.win0.params.as_dict()
        return params_from_mapping({k: v * math.exp(self.logf.get(k, 0.0)) for k, v in base.items()})

    def window(self) -> Windows:
        """The windowed simulation at the current parameters (same windows as the base)."""
        if not self.logf:
            return self.win0
        params = self.params()
        if self._win.params != params:
            self._win = self.win0.at(params)
        return self._win

    @property
    def size(self) -> int:
        """How many groups and effects are selected."""
        return len(self.groups) + len(self.effects)

    @property
    def names(self) -> list[str]:
        """The selected groups' names and effects' keys (for progress lines)."""
        return [g.name for g in self.groups] + [s.cand.key for s in self.effects]

    @property
    def items(self) -> list[ParameterGroup | Candidate]:
        """The selected groups, then the selected effects' candidates."""
        return [*self.groups, *(s.cand for s in self.effects)]

    def regrid_effects(self, windows: np.ndarray, *, whole_samples_only: bool = False) -> list[int]:
        """Each effect's parameters by its grids again on ``windows``, given the others as they stand (in order,
        in place; with ``whole_samples_only``, just the effects with a whole-sample parameter): the indices that
        moved. Whole-sample delays have no gradient, so a least-squares fit alone leaves them where a grid put them."""
        moved = []
        for i, sel in enumerate(self.effects):
            if whole_samples_only and all(s.continuous for s in sel.cand.specs.values()):
                continue
            others = [o.effect for j, o in enumerate(self.effects) if j != i]
            p, _ = fit_grid(self.window(), sel.cand, others, windows)
            if p != sel.params:
                moved.append(i)
            self.effects[i] = Selected.of(sel.cand, p)
        return moved

    def copy(self) -> SelectedModel:
        m = SelectedModel(self.win0)
        m.groups, m.logf, m.effects = list(self.groups), dict(self.logf), list(self.effects)
        return m

    def at_nominal(self, groups: list[ParameterGroup], fraction: float = 0.0) -> SelectedModel:
        """A copy with the factors of ``groups`` back at the nominal values (the groups stay selected), or
        ``fraction`` of the way (in log) from the nominal to their present values."""
        names = {n for g in groups for t in g.free for n in t}
        m = self.copy()
        m.logf = {k: (v * fraction if k in names else v) for k, v in m.logf.items() if fraction or k not in names}
        return m

    def refit_parameters(self, windows: np.ndarray, *, effects: bool = False) -> Fit | None:
        """The accepted groups' factors refitted together given the effects (with ``effects``: together
        with the effects' continuous parameters, one least-squares fit of everything)."""
        if not self.groups and not (effects and self.effects):
            self.logf = {}
            return None
        slots = self.slots if effects else []
        fixed = [] if effects else self.effect_list
        fit = lsq(self.win0, fixed, windows, self.free, self.x, slots=slots)
        self.logf = fit.log_factors()
        if effects:
            self.set_effects(fit.effect_values)
        return fit

    def y(self, windows: np.ndarray) -> np.ndarray:
        return self.window().simulate(self.effect_list, 1, windows)[0]

    def cost(self, windows: np.ndarray) -> np.ndarray:
        """(Wsel,) the model's normalised squared error per window."""
        return self.window().costs(self.y(windows)[None], windows)[0]

    def output_cost(self, windows: np.ndarray) -> np.ndarray:
        """(2,) the model's normalised squared error of pitch and of yaw over the windows."""
        return self.window().output_costs(self.y(windows)[None], windows)[0]


def rebased(model: SelectedModel, win0: Windows) -> SelectedModel:
    """The same selection (groups, their factors, effects) on other base windows: the same record with or
    without a change's schedule."""
    m = SelectedModel(win0)
    m.groups, m.logf, m.effects = list(model.groups), dict(model.logf), list(model.effects)
    return m


def without(model: SelectedModel, item: ParameterGroup | Candidate, est: np.ndarray, *, refit: bool = True) -> SelectedModel:
    """The model without one accepted group or effect, the remaining groups refitted on ``est`` (or left as they are)."""
    if isinstance(item, ParameterGroup):
        m = model.at_nominal([item])
        m.groups = [g for g in m.groups if g is not item]
    else:
        m = model.copy()
        m.effects = [s for s in m.effects if s.cand is not item]
    if m.groups and refit:
        m.refit_parameters(est)
    return m


def without_all(model: SelectedModel, groups: list[ParameterGroup]) -> SelectedModel:
    """The model without the accepted ``groups`` (their factors back at the nominal values), the rest as they are."""
    m = model.at_nominal(groups)
    m.groups = [g for g in m.groups if g not in groups]
    return m


def with_candidate(model: SelectedModel, cand: ParameterGroup | Candidate, est: np.ndarray) -> tuple[SelectedModel, Fit | None]:
    """The model with one more group (its factors fitted with every accepted group and effect by least
    squares) or effect (its grids, then everything by least squares) on ``est``."""
    trial = model.copy()
    if isinstance(cand, ParameterGroup):
        free, slots = [*model.free, *cand.free], model.slots
        fit = lsq(model.win0, [], est, free, np.r_[model.x, np.zeros(len(cand.free))], slots=slots)
        k = len(model.free)
        if np.max(np.abs(fit.x[k:])) < PARAMETER_DETECTION_LOG:
            # the fit did not leave the nominal values: the windowed cost has kinks finer than the Jacobian's
            # step (friction's sign, a stop), so a start can stall; probe 5 % on either side of each new factor
            probes = []
            for j in range(len(cand.free)):
                for step in (PARAMETER_PROBE_LOG, -PARAMETER_PROBE_LOG):
                    x = fit.x.copy()
                    x[k + j] += step
                    probes.append(x)
            X = np.array(probes)
            slots = [(c, q) for (c, _q), q in zip(slots, fit.effect_values)]  # the effects where the fit left them
            r = residuals(model.win0, [c.build(q) for c, q in slots], est, overrides(model.win0.params.as_dict(), free, X),
                          X.shape[0])
            probe_cost = np.sum(r ** 2, axis=1)
            if probe_cost.min() < 0.98 * fit.cost:  # a better start, not a kink's noise
                retry = lsq(model.win0, [], est, free, X[int(np.argmin(probe_cost))], slots=slots)
                fit = retry if retry.cost < fit.cost else fit
        trial.groups.append(cand)
        trial.logf = fit.log_factors()
        trial.set_effects(fit.effect_values)
        return _regrid_delays(trial, fit, est)
    p, _ = fit_grid(model.window(), cand, model.effect_list, est)
    trial.effects.append(Selected.of(cand, p))
    return trial, trial.refit_parameters(est, effects=True)


def _regrid_delays(trial: SelectedModel, fit: Fit, est: np.ndarray) -> tuple[SelectedModel, Fit]:
    """A whole-sample delay has no gradient, so the least-squares fit of a new group leaves it where its grid put it;
    a delay taken for what the group explains (the main rotor's lag seen in the yaw through the cross reaction)
    moves with that group: its grid again at the fitted factors, and everything refitted from there when the
    delay moved (kept when the fit is better)."""
    regridded = trial.copy()
    if not regridded.regrid_effects(est, whole_samples_only=True):
        return trial, fit
    slots = regridded.slots
    refit = lsq(trial.win0, [], est, trial.free, trial.x, slots=slots)
    if refit.cost >= fit.cost:
        return trial, fit
    regridded.logf = refit.log_factors()
    regridded.set_effects(refit.effect_values)
    return regridded, refit


def with_joint_effect(model: SelectedModel, cand: Candidate, est: np.ndarray) -> SelectedModel | None:
    """The model with one more rotor effect fitted jointly with the accepted groups of its rotor (None when
    it has none): the effect's grids on the model with those groups at their nominal values (a group that has
    soaked up the effect, a thrust gain lowered for a dead zone, would hide it), and again with them halfway
    (in log) between the nominal and the accepted values (the joint fit has a valley between the two
    accounts), then from each start every group and effect refitted together by least squares; the better
    fit on ``est``. A parameter change does not swallow an effect that explains the data better."""
    rotors = {"main", "tail"} if cand.channel == "both" else {cand.channel}
    same = [g for g in model.groups if g.channel in rotors]  # a rotor's effect beside that rotor's thrust gain or lag
    if not same:
        return None
    best, best_cost = None, np.inf
    for fraction in (0.0, 0.5):
        trial = model.at_nominal(same, fraction)
        p0, _ = fit_grid(trial.window(), cand, trial.effect_list, est)
        trial.effects.append(Selected.of(cand, p0))
        fit = trial.refit_parameters(est, effects=True)
        if fit.cost < best_cost:
            best, best_cost = trial, fit.cost
    return best


def axis(item: ParameterGroup | Candidate) -> str:
    """The axis whose equation a group or effect acts in (the main rotor drives pitch, the tail yaw)."""
    if item.effect == "cross_coupling" or item.channel in ("yaw", "tail"):
        return "yaw"
    return "pitch" if item.channel in ("pitch", "main") else "both"
