"""Bounded minimisers the thesis tunes with: particle swarm (PSO), a real-coded genetic algorithm (GA)
and Nelder-Mead (NM).

Each takes a cost ``f(x) -> float`` over the box ``lo <= x <= hi``, a budget, and a seed (same seed,
same search); PSO and GA also take ``batch(X) -> costs``, the cost of a whole swarm or population
(P, d) in one call (a vectorised closed loop, :mod:`trms_control.batch_loop`), and then call ``f``
never. They return an :class:`OptimResult` with the best point, its cost, the best cost after each
iteration and the number of evaluations. All stop early when the cost falls below ``tol``
(the thesis's 1e-6). A cost that is NaN or infinite counts as ``failure_cost`` (the thesis's 1e3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize as _sp

__all__ = ["OptimResult", "pso", "ga", "nelder_mead", "METHODS", "search"]

FAILURE_COST = 1e3


@dataclass
class OptimResult:
    """Best point and cost; ``history`` is the best cost after each iteration (generation)."""

    x: np.ndarray
    fun: float
    history: list[float] = field(default_factory=list)
    evaluations: int = 0
    method: str = ""
    failures: int = 0  # evaluations that cost failure_cost (an invalid, unstable or diverging candidate)


class _Counted:
    """The cost with a count, the failure cost for non-finite values, and the best point seen."""

    def __init__(self, f: Callable[[np.ndarray], float], failure_cost: float, progress: Callable[[int], None] | None) -> None:
        self.f, self.failure_cost, self.progress = f, failure_cost, progress
        self.n = 0
        self.failures = 0
        self.best_x: np.ndarray | None = None
        self.best = np.inf

    def many(self, X: np.ndarray, batch: Callable[[np.ndarray], np.ndarray] | None) -> np.ndarray:
        """Costs of the rows of X: one ``batch`` call, or ``f`` row by row."""
        if batch is None:
            return np.array([self(x) for x in X])
        X = np.asarray(X, float)
        try:
            v = np.asarray(batch(X), dtype=float).reshape(len(X))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            v = np.full(len(X), self.failure_cost)
        v = np.where(np.isfinite(v), v, self.failure_cost)
        self.n += len(X)
        self.failures += int(np.sum(v >= self.failure_cost))
        i = int(np.argmin(v))
        if v[i] < self.best:
            self.best, self.best_x = float(v[i]), X[i].copy()
        if self.progress is not None:
            self.progress(len(X))
        return v

    def __call__(self, x: np.ndarray) -> float:
        self.n += 1
        try:
            v = float(self.f(np.asarray(x, float)))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            v = self.failure_cost
        if not np.isfinite(v):
            v = self.failure_cost
        if v >= self.failure_cost:
            self.failures += 1
        if v < self.best:
            self.best, self.best_x = v, np.array(x, float)
        if self.progress is not None:
            self.progress(1)
        return v


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if lo.shape != hi.shape or lo.ndim != 1 or lo.size == 0:
        raise ValueError(f"bounds: lo and hi must be 1-D of one length, got {lo.shape} and {hi.shape}")
    if not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)) or np.any(lo >= hi):
        bad = [i for i in range(lo.size) if not (np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] < hi[i])]
        raise ValueError(f"bounds: need finite lo < hi, not so for parameter(s) {bad}")
    return lo, hi


def pso(f: Callable[[np.ndarray], float], lo, hi, *, particles: int = 20, iterations: int = 20, seed: int = 0,
        inertia: float = 0.72, c_personal: float = 1.49, c_social: float = 1.49, tol: float = 1e-6,
        failure_cost: float = FAILURE_COST, progress: Callable[[int], None] | None = None,
        batch: Callable[[np.ndarray], np.ndarray] | None = None, start: np.ndarray | None = None) -> OptimResult:
    """Global-best particle swarm (constriction-equivalent constants of Clerc and Kennedy), clamped to the box.

    ``start``: points (k, d) that take the place of the first k random particles (e.g. the gains in use)."""
    lo, hi = _box(lo, hi)
    rng = np.random.default_rng(seed)
    cost = _Counted(f, failure_cost, progress)
    x = lo + rng.random((particles, lo.size)) * (hi - lo)
    if start is not None:
        pts = np.clip(np.atleast_2d(np.asarray(start, float)), lo, hi)[:particles]
        x[:len(pts)] = pts
    v = (rng.random((particles, lo.size)) - 0.5) * (hi - lo) * 0.2
    pbest = x.copy()
    pcost = cost.many(x, batch)
    history = [float(pcost.min())]
    for _ in range(iterations):
        if pcost.min() < tol:
            break
        g = pbest[np.argmin(pcost)]
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = inertia * v + c_personal * r1 * (pbest - x) + c_social * r2 * (g - x)
        x = np.clip(x + v, lo, hi)
        c = cost.many(x, batch)
        better = c < pcost
        pbest[better], pcost[better] = x[better], c[better]
        history.append(float(pcost.min()))
    i = int(np.argmin(pcost))
    return OptimResult(pbest[i].copy(), float(pcost[i]), history, cost.n, "pso", cost.failures)


def ga(f: Callable[[np.ndarray], float], lo, hi, *, population: int = 20, generations: int = 20, seed: int = 0,
       crossover: float = 0.8, mutation: float = 0.2, elite: int = 2, tol: float = 1e-6,
       failure_cost: float = FAILURE_COST, progress: Callable[[int], None] | None = None,
       batch: Callable[[np.ndarray], np.ndarray] | None = None) -> OptimResult:
    """Real-coded GA: binary tournaments, BLX-0.5 crossover, Gaussian mutation (10 % of the range), elitism."""
    lo, hi = _box(lo, hi)
    rng = np.random.default_rng(seed)
    cost = _Counted(f, failure_cost, progress)
    span = hi - lo
    pop = lo + rng.random((population, lo.size)) * span
    fit = cost.many(pop, batch)
    history = [float(fit.min())]
    for _ in range(generations):
        if fit.min() < tol:
            break
        order = np.argsort(fit)
        children = [pop[i].copy() for i in order[:elite]]
        while len(children) < population:
            a, b = (min(rng.integers(population, size=2), key=lambda k: fit[k]) for _ in range(2))
            pa, pb = pop[a], pop[b]
            if rng.random() < crossover:
                lo_c, hi_c = np.minimum(pa, pb), np.maximum(pa, pb)
                ext = 0.5 * (hi_c - lo_c)
                child = lo_c - ext + rng.random(lo.size) * (hi_c - lo_c + 2 * ext)
            else:
                child = pa.copy()
            mutate = rng.random(lo.size) < mutation
            child[mutate] += rng.normal(0.0, 0.1, mutate.sum()) * span[mutate]
            children.append(np.clip(child, lo, hi))
        pop = np.array(children)
        fit = np.concatenate([fit[order[:elite]], cost.many(pop[elite:], batch)])
        history.append(float(fit.min()))
    i = int(np.argmin(fit))
    return OptimResult(pop[i].copy(), float(fit[i]), history, cost.n, "ga", cost.failures)


def nelder_mead(f: Callable[[np.ndarray], float], lo, hi, *, x0=None, evaluations: int = 400, tol: float = 1e-6,
                failure_cost: float = FAILURE_COST, progress: Callable[[int], None] | None = None,
                above: np.ndarray | None = None) -> OptimResult:
    """Bounded Nelder-Mead (scipy's, as MATLAB's fminsearch) from ``x0`` (default: the box's centre).

    With ``above`` the box only places the start: the search is bounded below by ``above`` alone (the
    parameters' domain), as MATLAB's fminsearch, which takes no bounds."""
    lo, hi = _box(lo, hi)
    cost = _Counted(f, failure_cost, progress)
    start = (lo + hi) / 2 if x0 is None else np.clip(np.asarray(x0, float), lo, hi)
    history: list[float] = []

    def stop(_xk):
        history.append(cost.best)
        if cost.best < tol:
            raise StopIteration

    try:
        box = list(zip(lo, hi)) if above is None else [(float(a), None) for a in np.asarray(above, float)]
        _sp.minimize(cost, start, method="Nelder-Mead", bounds=box, callback=stop,
                     options={"maxfev": evaluations, "xatol": 1e-9, "fatol": 1e-12})
    except StopIteration:
        pass
    return OptimResult(cost.best_x if cost.best_x is not None else start, float(cost.best), history, cost.n, "nm", cost.failures)


METHODS = {"pso": pso, "ga": ga, "nm": nelder_mead}


def search(method: str, f: Callable[[np.ndarray], float], batch: Callable[[np.ndarray], np.ndarray] | None, lo, hi, *,
           seed: int = 0, iterations: int = 20, population: int = 20, x0: np.ndarray | None = None,
           pso_start: np.ndarray | None = None, progress: Callable[[int], None] | None = None) -> OptimResult:
    """One tuner's search with the thesis's budget: ``iterations`` of ``population`` for PSO and GA (whole
    populations through ``batch``), as many evaluations for Nelder-Mead from ``x0``; ``pso_start`` joins PSO's first swarm."""
    if method == "pso":
        return pso(f, lo, hi, particles=population, iterations=iterations, seed=seed, progress=progress, batch=batch, start=pso_start)
    if method == "ga":
        return ga(f, lo, hi, population=population, generations=iterations, seed=seed, progress=progress, batch=batch)
    if method == "nm":
        return nelder_mead(f, lo, hi, x0=x0, evaluations=(iterations + 1) * population, progress=progress)
    raise ValueError(f"method: {method!r} is not one of {tuple(METHODS)}")
