"""Fractional-order model identification with delay (the thesis's recommendation, after its ref. [14]).

Two structures, fitted to input/output data by Nelder-Mead on the simulation error, as the
thesis's "fminsearch" fits are::

    first order:   G(s) = K e^(-L s) / (a s^alpha + 1)
    second order:  G(s) = K e^(-L s) / (a2 s^alpha2 + a1 s^alpha1 + 1),  alpha2 > alpha1

Simulation is Grunwald-Letnikov with full memory (exact in the limit dt -> 0, no frequency band to
choose): with ``w_j^(alpha)`` the GL weights, ``c = delta + sum_i a_i dt^-alpha_i w^(alpha_i)`` and
``y = (K u(t - L)) / c`` as a power-series division (``lfilter([1], c, .)``). The delay is the
input shifted by L with linear interpolation between samples (smooth in L for the search). The gain
K enters linearly and is solved by least squares for each candidate; the search runs on
``log a_i``, the orders through a logistic map into (0, 2) and ``L`` through ``L = Lmax sin^2``.
Long records are decimated for the search (at most ``fit_samples`` samples), then the fit is
reported on the full record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from trms_identification.identify import IdentificationError, _check, fit_percent

__all__ = ["FractionalModel", "gl_weights", "simulate_fractional", "fit_fractional"]


def gl_weights(alpha: float, n: int) -> np.ndarray:
    """Grunwald-Letnikov weights ``w_j = (-1)^j binom(alpha, j)``, j = 0..n-1, by the recursion
    ``w_j = w_(j-1) (1 - (alpha + 1) / j)`` (a running product: the same multiplications in the same order as the loop)."""
    w = np.empty(n)
    if n:
        w[0] = 1.0
        np.multiply.accumulate(1.0 - (alpha + 1.0) / np.arange(1, n, dtype=float), out=w[1:])
    return w


def _delayed(u: np.ndarray, delay_s: float, dt: float) -> np.ndarray:
    shift = delay_s / dt
    d = int(np.floor(shift))
    frac = shift - d
    pad = np.concatenate([np.full(d + 1, u[0]), u])
    a = pad[1:1 + u.size]  # u[k - d]
    b = pad[:u.size]  # u[k - d - 1]
    return (1.0 - frac) * a + frac * b


def simulate_fractional(u: np.ndarray, dt: float, K: float, terms: list[tuple[float, float]], delay_s: float = 0.0) -> np.ndarray:
    """Response from rest of ``K e^(-L s) / (sum_i a_i s^alpha_i + 1)`` to ``u`` (deviation from u[0]), GL full memory.

    ``terms`` is [(a_i, alpha_i), ...]; u is held over each sample period (ZOH as in the thesis's data).
    """
    u = np.asarray(u, dtype=float)
    n = u.size
    c = np.zeros(n)
    c[0] = 1.0
    for a, alpha in terms:
        c += a * dt ** (-alpha) * gl_weights(alpha, n)
    x = K * _delayed(u - u[0], delay_s, dt)
    # the GL derivative at t_k uses y_k: y_k is the response to the input held over the previous period
    return signal.lfilter([1.0], c, np.concatenate([[0.0], x[:-1]]))


@dataclass(frozen=True)
class FractionalModel:
    """A fitted fractional-order model with delay."""

    K: float
    terms: tuple[tuple[float, float], ...]  # (a_i, alpha_i), highest order first
    delay_s: float
    dt: float
    fit: float  # percent (MATLAB's compare) on the data it was fitted to, full rate
    evaluations: int

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Pure simulation from rest of the deviation of u from its first value."""
        return simulate_fractional(u, self.dt, self.K, list(self.terms), self.delay_s)

    def describe(self) -> str:
        """The transfer function as text."""
        den = " + ".join(f"{a:.4g} s^{al:.3f}" for a, al in self.terms) + " + 1"
        return f"{self.K:.5g} e^(-{self.delay_s:.3f} s) / ({den})"


def _order(x: float) -> float:
    return 2.0 / (1.0 + np.exp(-x))


def _order_inv(alpha: float) -> float:
    return float(-np.log(2.0 / alpha - 1.0))


def fit_fractional(u: np.ndarray, y: np.ndarray, dt: float, *, order: int = 1, max_delay_s: float = 1.0,
                   fit_samples: int = 1500, max_iter: int = 1500) -> FractionalModel:
    """Fit the first- (``order=1``) or second-order (``order=2``) fractional model to y (deviation from y[0])."""
    if order not in (1, 2):
        raise IdentificationError(f"order must be 1 or 2, got {order}")
    u, y = _check(u, y, 2 * order + 2)
    u0, y0 = u - u[0], y - y[0]
    step = max(1, int(np.ceil(u.size / fit_samples)))
    # decimate by averaging the output over each new period and holding the input's first value of it
    m = (u.size // step) * step
    us, ys, dts = u0[:m:step], y0[:m].reshape(-1, step).mean(axis=1) if step > 1 else y0[:m], dt * step
    evals = 0

    def unpack(x):
        if order == 1:
            terms = [(float(np.exp(x[0])), _order(x[1]))]
            delay = max_delay_s * np.sin(x[2]) ** 2
        else:
            a2, al2, a1, al1 = float(np.exp(x[0])), _order(x[1]), float(np.exp(x[2])), _order(x[3])
            terms = [(a2, al2), (a1, al1)]
            delay = max_delay_s * np.sin(x[4]) ** 2
        return terms, float(delay)

    def solve(terms, delay, uu, yy, h):
        basis = simulate_fractional(uu, h, 1.0, terms, delay)
        # decimated output is the period mean: compare with the mean of the response over the period
        denom = float(basis @ basis)
        K = float(basis @ yy) / denom if denom > 0 else 0.0
        return K, yy - K * basis

    def cost(x):
        nonlocal evals
        evals += 1
        terms, delay = unpack(x)
        if order == 2 and terms[0][1] <= terms[1][1]:
            return 1e30
        _, e = solve(terms, delay, us, ys, dts)
        return float(e @ e)

    if not np.std(us) > 0:
        raise IdentificationError("the input is constant: the model is not identifiable")
    # start: the best of a small grid (time constants, orders), no delay
    best = None
    for a in np.logspace(-1.5, 1.5, 7):
        for alpha in (0.6, 1.0, 1.4):
            if order == 1:
                x = np.array([np.log(a), _order_inv(alpha), 0.05])
            else:
                x = np.array([np.log(a * a / 2), _order_inv(min(1.9, 2 * alpha * 0.9)), np.log(a), _order_inv(alpha * 0.8), 0.05])
            c = cost(x)
            if best is None or c < best[0]:
                best = (c, x)
    fatol = 1e-10 * max(1.0, float(ys @ ys))
    res = optimize.minimize(cost, best[1], method="Nelder-Mead",
                            options={"maxiter": max_iter, "maxfev": 2 * max_iter, "xatol": 1e-5, "fatol": fatol, "adaptive": True})
    terms, delay = unpack(res.x)
    K, e = solve(terms, delay, u0, y0, dt)  # gain and fit at the full rate
    return FractionalModel(K, tuple(terms), delay, dt, fit_percent(y0, y0 - e), evals)
