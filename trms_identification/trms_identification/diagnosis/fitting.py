"""Fitting a candidate to the windows: an effect by grids of its parameters (a grid, then finer grids
around the best; every window of every grid value in one batch simulation), parameter groups (log
factors on the spec's parameters) and the effects' continuous parameters together by least squares
(:func:`scipy.optimize.least_squares`, every Jacobian column from one batch simulation)."""

from __future__ import annotations

import collections
import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from trms_sim.effects import Effect

from .candidates import PARAMETER_BOUND_LOG, Candidate
from .statistics import clustered_covariance
from .windows import Windows

__all__ = ["RESIDUAL_CAP", "REMEMBERED_BYTES", "REMEMBERED_GRIDS", "Fit", "fit_grid", "overrides", "residuals", "lsq", "covariance",
           "Remembered", "remembered", "exact", "effects_key", "candidate_key"]

#: Largest residual size :func:`residuals` gives: squares summed over a record, and a finite-difference Jacobian's
#: products (a column of a diverging trial over a step of 1e-4), stay far below the float range. A residual of an
#: output over the square root of its energy is at most about 1 for any model that follows the record.
RESIDUAL_CAP = 1e8


#: How much of one record's fits :func:`remembered` keeps, by kind: the least-squares fits (which hold their Jacobians)
#: up to a size in bytes, the grid fits (their best values only) up to a count.
REMEMBERED_BYTES = 256 * 2 ** 20
REMEMBERED_GRIDS = 4096


def exact(v: Any) -> Any:
    """A hashable image of ``v`` that tells every two values apart that differ in a bit (floats by their hex form,
    so 0.0 and -0.0 too; arrays by their type, shape and bytes; lists, tuples and dicts item by item)."""
    if isinstance(v, float | np.floating):
        return float(v).hex()
    if isinstance(v, bool | int | str | type(None)):
        return v
    if isinstance(v, np.ndarray | np.generic):
        a = np.asarray(v)
        return ("array", a.dtype.str, a.shape, a.tobytes())
    if isinstance(v, dict):
        return ("dict", tuple((k, exact(x)) for k, x in v.items()))
    if isinstance(v, list | tuple):
        return ("seq", tuple(exact(x) for x in v))
    raise TypeError(f"no exact key for {type(v).__name__}")


def effects_key(effects: list[Effect]) -> tuple:
    """The effects exactly (class and every parameter's value): part of a fit's key."""
    return tuple((_class_key(type(e)), exact(e.parameters())) for e in effects)


def candidate_key(cand: Candidate) -> tuple:
    """A candidate exactly (its class, channel, grids and least values)."""
    return (_class_key(cand.cls), cand.channel, exact({n: np.asarray(g, float) for n, g in cand.grids.items()}), exact(cand.least))


def _class_key(cls: type) -> str:
    """A class by its module and qualified name (two effect classes of one name in two modules are two classes)."""
    return f"{cls.__module__}.{cls.__qualname__}"


@dataclass
class Remembered:
    """One kind of fit of one record (``Windows.fits[kind]``): each result by its key with its size in bytes, the one
    asked for least recently first, and the sizes' sum."""

    results: collections.OrderedDict[tuple, tuple[Any, int]] = field(default_factory=collections.OrderedDict)
    nbytes: int = 0


def remembered(win: Windows, key: tuple, compute: Callable[[], Any]) -> Any:
    """``compute()`` (a fit of the kind ``key[0]``), or a copy of what it gave for the same ``key`` on a simulation of
    the same record: the fits are deterministic (the same inputs give the same result to the last bit), so a
    selection that comes back to a model it fitted before does not fit it again."""
    kind = key[0]
    memo = win.fits.setdefault(kind, Remembered())
    key = (win.key(), *key)
    if key in memo.results:
        memo.results.move_to_end(key)
        return copy.deepcopy(memo.results[key][0])
    result = compute()
    size = sum(v.nbytes for v in vars(result).values() if isinstance(v, np.ndarray)) if isinstance(result, Fit) else 0
    memo.results[key] = (copy.deepcopy(result), size)
    memo.nbytes += size
    while memo.results and (memo.nbytes > REMEMBERED_BYTES if kind == "lsq" else len(memo.results) > REMEMBERED_GRIDS):
        memo.nbytes -= memo.results.popitem(last=False)[1][1]
    return result


def fit_grid(win: Windows, cand: Candidate, base: list[Effect], est: np.ndarray) -> tuple[dict[str, float], float]:
    """Grid, then a finer grid around the best: the parameters minimising the estimation cost."""
    est = np.asarray(est)
    return remembered(win, ("grid", candidate_key(cand), effects_key(base), exact(est)),
                      lambda: _fit_grid(win, cand, base, est))


def _fit_grid(win: Windows, cand: Candidate, base: list[Effect], est: np.ndarray) -> tuple[dict[str, float], float]:
    names = list(cand.grids)
    grids = [cand.grids[n] for n in names]
    best_p, best_c = None, np.inf
    for _round in range(3 if len(names) == 1 else 5):
        mesh = np.meshgrid(*grids, indexing="ij")
        flat = {n: m.ravel() for n, m in zip(names, mesh)}
        p_count = mesh[0].size
        effects = [*base, cand.build(flat)]
        c = win.costs(win.simulate(effects, p_count, est), est).sum(axis=1)
        c = np.where(np.isfinite(c), c, np.inf)  # a value whose simulation diverged is no candidate
        i = int(np.argmin(c))
        if c[i] < best_c:
            best_c, best_p = float(c[i]), {n: float(flat[n][i]) for n in names}
        if best_p is None:  # every value diverged: the grid's middle, at an infinite cost (never selected)
            return {n: float(g[len(g) // 2]) for n, g in zip(names, grids)}, np.inf
        new = []
        for n, g in zip(names, grids):
            v = best_p[n]
            step = (np.max(g) - np.min(g)) / max(len(g) - 1, 1)
            lo, hi = cand.bounds[n]
            new.append(np.unique(np.clip(np.linspace(v - step, v + step, 7 if len(names) == 1 else 5), lo, hi)))
        grids = new
    return best_p, best_c


@dataclass
class Fit:
    """A least-squares fit of log factors on parameters (and of effects' parameters): the solution, the
    residuals there and their Jacobian (columns: the factors, then the effects' parameters)."""

    free: list[tuple[str, ...]]
    x: np.ndarray  # the log factors
    fun: np.ndarray
    jac: np.ndarray
    cost: float
    at_bound: list[bool]
    effect_values: list[dict[str, float]] = field(default_factory=list)  # the refitted parameters of the effect slots

    def log_factors(self) -> dict[str, float]:
        return {n: float(v) for names, v in zip(self.free, self.x) for n in names}


def covariance(fit: Fit, n_windows: int) -> np.ndarray:
    """Window-clustered covariance of a fit's log factors (with the effects' parameters fitted beside them counted)."""
    return clustered_covariance(fit.jac, fit.fun, fit.x.size, n_windows)


def overrides(base: dict[str, float], free: list[tuple[str, ...]], X: np.ndarray) -> dict[str, np.ndarray]:
    """Model parameters (P,) for log factors X (P, k) on the parameter tuples ``free``."""
    return {n: base[n] * np.exp(X[:, j]) for j, names in enumerate(free) for n in names}


def residuals(win: Windows, effects: list[Effect], windows: np.ndarray, over: dict[str, np.ndarray] | None,
              p_count: int) -> np.ndarray:
    """(P, R) residuals (model minus measurement, each output over the square root of its energy) of the windows.
    A model far off (a trial step of the least-squares fit to an unstable set) is held to :data:`RESIDUAL_CAP`
    in size, so that its sum of squares stays finite: the step is rejected all the same, without an overflow."""
    y = win.simulate(effects, p_count, windows, overrides=over)
    r = ((y - win.measured(windows)[None]) / np.sqrt(win.energy)).reshape(p_count, -1)
    if np.abs(r).max(initial=0.0) <= RESIDUAL_CAP:  # the usual case, decided in one pass (a NaN or inf goes on below)
        return r
    huge = np.isfinite(r) & (np.abs(r) > RESIDUAL_CAP)
    return np.where(huge, np.sign(r) * RESIDUAL_CAP, r) if huge.any() else r


def lsq(win: Windows, effects: list[Effect], windows: np.ndarray, free: list[tuple[str, ...]], x0: np.ndarray | None = None,
        bound: float = PARAMETER_BOUND_LOG, max_nfev: int = 40,
        slots: list[tuple[Candidate, dict[str, float]]] = ()) -> Fit:
    """Log factors on the parameter tuples ``free`` (relative to ``win.params``), and the continuous
    parameters of the effects in ``slots`` (candidate, fitted values; the other ``effects`` stay as
    they are; whole-sample parameters stay where their grids put them: no gradient), minimising the
    windowed squared error by :func:`scipy.optimize.least_squares`; every Jacobian column comes from one
    batch simulation."""
    windows = np.asarray(windows)
    key = ("lsq", effects_key(effects), exact(windows), tuple(map(tuple, free)), None if x0 is None else exact(np.asarray(x0, float)),
           exact(float(bound)), int(max_nfev), tuple((candidate_key(c), exact(p)) for c, p in slots))
    return remembered(win, key, lambda: _lsq(win, effects, windows, free, x0, bound, max_nfev, slots))


def _lsq(win: Windows, effects: list[Effect], windows: np.ndarray, free: list[tuple[str, ...]], x0: np.ndarray | None,
         bound: float, max_nfev: int, slots: list[tuple[Candidate, dict[str, float]]]) -> Fit:
    base = win.params.as_dict()
    k = len(free)
    names = [[n for n in p if c.specs[n].continuous] for c, p in slots]
    lo = [-bound] * k + [c.bounds[n][0] for (c, _p), ns in zip(slots, names) for n in ns]
    hi = [bound] * k + [c.bounds[n][1] for (c, _p), ns in zip(slots, names) for n in ns]
    scale = np.r_[np.ones(k), [max(abs(p[n]), 0.01 * (c.bounds[n][1] - c.bounds[n][0])) for (c, p), ns in zip(slots, names) for n in ns]]
    start = np.r_[np.zeros(k) if x0 is None else np.asarray(x0, float), [p[n] for (_c, p), ns in zip(slots, names) for n in ns]]
    lo, hi = np.array(lo, float), np.array(hi, float)
    start = np.clip(start, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    h = 1e-4 * scale

    def model(X: np.ndarray) -> tuple[dict[str, np.ndarray] | None, list[Effect]]:
        fx, j = list(effects), k
        for (c, p), ns in zip(slots, names):
            fx.append(c.build({**{n: np.full(X.shape[0], v) for n, v in p.items()}, **{n: X[:, j + i] for i, n in enumerate(ns)}}))
            j += len(ns)
        return (overrides(base, free, X[:, :k]) if k else None), fx

    last: list[tuple[np.ndarray, np.ndarray]] = []  # the residuals of fun's last point: the Jacobian's base

    def fun(x: np.ndarray) -> np.ndarray:
        over, fx = model(x[None])
        r = residuals(win, fx, windows, over, 1)[0]
        last[:] = [(x.copy(), r)]
        return r

    def jac(x: np.ndarray) -> np.ndarray:
        # least_squares asks for the Jacobian where it has just evaluated fun: that point is not simulated again
        known = x.size > 0 and bool(last) and np.array_equal(last[0][0], x)  # (no variables: the base point alone)
        # the steps stay within the bounds, backwards where a forward one would leave them: an effect's constructor
        # refuses a value beyond its range (a drift of 0.50005 per minute), and a fit may end at its bound
        step = np.where(x + h > hi, -h, h)
        X = x[None] + np.diag(step) if known else np.vstack([x[None], x[None] + np.diag(step)])
        over, fx = model(X)
        r = residuals(win, fx, windows, over, X.shape[0])
        if known:  # a row of a batch is the same arithmetic as a simulation alone (bit for bit: tested)
            r = np.vstack([last[0][1][None], r])
        return ((r[1:] - r[0]) / step[:, None]).T

    res = optimize.least_squares(fun, start, jac=jac, bounds=(lo, hi), method="trf", max_nfev=max_nfev, xtol=1e-6, ftol=1e-8,
                                 x_scale=scale)
    J = res.jac if res.jac is not None else jac(res.x)
    if not (np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.fun)) and np.all(np.isfinite(J))):
        # the fit ran into a model that diverges (a trial's overflow poisoned a step): the start is kept
        res.x = start
        res.fun = fun(start)
        J = jac(start)
    fitted, j = [], k
    for (_c, p), ns in zip(slots, names):
        fitted.append({**p, **{n: float(res.x[j + i]) for i, n in enumerate(ns)}})
        j += len(ns)
    return Fit(list(free), res.x[:k], res.fun, np.asarray(J), float(np.sum(res.fun ** 2)),
               [bool(abs(v) > 0.99 * bound) for v in res.x[:k]], fitted)
