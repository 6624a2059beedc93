"""Linear model identification from input/output data: ARX by least squares, the thesis's
"fminsearch" output-error fit of a continuous transfer function by Nelder-Mead, and their quality.

Quality is judged as MATLAB does: ``compare`` fit ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``
from a pure simulation of the model, residual auto- and cross-correlation with 99 % bounds
(``resid``), and AIC/BIC (``aic``). An input without excitation is refused: the model is not
identifiable from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy import linalg, optimize, signal

__all__ = ["IdentificationError", "fit_percent", "Residuals", "residual_analysis", "information_criteria",
           "ArxModel", "arx", "ArmaxModel", "armax", "OutputErrorModel", "output_error", "d2c"]


class IdentificationError(ValueError):
    """The data cannot identify the requested model (no excitation, too short, non-finite values)."""


def _check(u: np.ndarray, y: np.ndarray, n_params: int) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if u.shape != y.shape:
        raise IdentificationError(f"input and output lengths differ: {u.size} and {y.size}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise IdentificationError("input or output contains NaN or infinite values")
    if u.size < 10 * n_params:
        raise IdentificationError(f"{u.size} samples are too few for {n_params} parameters")
    if np.ptp(u) <= 1e-12 * max(1.0, np.max(np.abs(u))):
        raise IdentificationError("the input is constant: it carries no information, the model is not identifiable")
    return u, y


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB ``compare`` fit in percent: 100 (1 - ||y - yhat|| / ||y - mean(y)||); NaN for a constant y."""
    y, yhat = np.asarray(y, float).ravel(), np.asarray(yhat, float).ravel()
    spread = np.linalg.norm(y - y.mean())
    if not spread > 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / spread))


@dataclass(frozen=True)
class Residuals:
    """Residual correlations for lags 0..max_lag (auto) and -max_lag..max_lag (cross), with the 99 % bound."""

    auto: np.ndarray
    cross: np.ndarray
    bound: float

    @property
    def white(self) -> bool:
        """No autocorrelation beyond lag 0 outside the bound."""
        return bool(np.all(np.abs(self.auto[1:]) <= self.bound))

    @property
    def independent_of_input(self) -> bool:
        """No residual-input cross-correlation outside the bound."""
        return bool(np.all(np.abs(self.cross) <= self.bound))


def residual_analysis(e: np.ndarray, u: np.ndarray, max_lag: int = 25) -> Residuals:
    """Normalised residual autocorrelation and residual-input cross-correlation (MATLAB ``resid``)."""
    e = np.asarray(e, float).ravel() - np.mean(e)
    u = np.asarray(u, float).ravel() - np.mean(u)
    n = e.size
    den_e = np.dot(e, e)
    auto = np.array([np.dot(e[k:], e[: n - k]) / den_e for k in range(max_lag + 1)])
    scale = np.sqrt(den_e * np.dot(u, u))
    cross = np.array([(np.dot(e[k:], u[: n - k]) if k >= 0 else np.dot(e[: n + k], u[-k:])) / scale
                      for k in range(-max_lag, max_lag + 1)])
    return Residuals(auto, cross, 2.5758 / np.sqrt(n))


def information_criteria(e: np.ndarray, n_params: int) -> dict[str, float]:
    """Normalised AIC, AICc and BIC of residuals e for a model with n_params parameters."""
    e = np.asarray(e, float).ravel()
    n = e.size
    v = np.dot(e, e) / n
    return {"AIC": float(np.log(v) + 2 * n_params / n),
            "AICc": float(np.log(v) + 2 * n_params / n + 2 * n_params * (n_params + 1) / (n * (n - n_params - 1))),
            "BIC": float(np.log(v) + n_params * np.log(n) / n)}


def d2c(num: np.ndarray, den: np.ndarray, dt: float) -> ct.TransferFunction:
    """Continuous transfer function whose zero-order-hold sampling at dt (s) is num/den (z^-1 polynomials)."""
    sysd = ct.ss(ct.tf(num, den, dt))
    n = sysd.A.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n:] = sysd.A, sysd.B
    m[n, n] = 1.0
    log_m = linalg.logm(m) / dt
    if np.max(np.abs(np.imag(log_m))) > 1e-6:
        raise IdentificationError("the discrete model has a negative real pole: no continuous ZOH equivalent")
    log_m = np.real(log_m)
    return ct.tf(ct.ss(log_m[:n, :n], log_m[:n, n:], sysd.C, sysd.D))


@dataclass(frozen=True)
class ArxModel:
    """``A(q) y = B(q) u(t - nk) + e``; ``a`` = [1, a1..ana], ``b`` = [b1..bnb] (coefficients of q^-nk...)."""

    a: np.ndarray
    b: np.ndarray
    nk: int
    dt: float

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Pure simulation (no measured outputs fed back) from rest."""
        num = np.concatenate([np.zeros(self.nk), self.b])
        return signal.lfilter(num, self.a, np.asarray(u, float))

    def to_continuous(self) -> ct.TransferFunction:
        """d2c with zero-order hold."""
        num = np.concatenate([np.zeros(self.nk), self.b])
        den = np.concatenate([self.a, np.zeros(max(0, num.size - self.a.size))])
        num = np.concatenate([num, np.zeros(max(0, den.size - num.size))])
        return d2c(num, den, self.dt)


def arx(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int, dt: float) -> ArxModel:
    """ARX [na nb nk] by linear least squares on the one-step predictor."""
    u, y = _check(u, y, na + nb)
    start = max(na, nb + nk - 1)
    rows = [np.concatenate([-y[k - na:k][::-1] if na else [], u[k - nk - nb + 1:k - nk + 1][::-1]]) for k in range(start, y.size)]
    phi = np.array(rows)
    theta, *_ = np.linalg.lstsq(phi, y[start:], rcond=None)
    return ArxModel(np.concatenate([[1.0], theta[:na]]), theta[na:], nk, dt)


@dataclass(frozen=True)
class ArmaxModel(ArxModel):
    """``A(q) y = B(q) u(t - nk) + C(q) e``; ``c`` = [1, c1..cnc]."""

    c: np.ndarray = field(default_factory=lambda: np.array([1.0]))

    def predict(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """One-step-ahead prediction ``yhat = (1 - A/C) y + (B/C) u``."""
        num = np.concatenate([np.zeros(self.nk), self.b])
        n = max(self.a.size, self.c.size)
        a = np.concatenate([self.a, np.zeros(n - self.a.size)])
        c = np.concatenate([self.c, np.zeros(n - self.c.size)])
        return signal.lfilter(c - a, self.c, np.asarray(y, float)) + signal.lfilter(num, self.c, np.asarray(u, float))


def armax(u: np.ndarray, y: np.ndarray, na: int, nb: int, nc: int, nk: int, dt: float, *, iterations: int = 30) -> ArmaxModel:
    """ARMAX [na nb nc nk] by a prediction-error method: extended least squares from the ARX start,
    then Gauss-Newton on the prediction error (gradient by filtering the regressors through 1/C)."""
    u, y = _check(u, y, na + nb + nc)
    start = max(na, nb + nk - 1, nc)
    m = arx(u, y, na, nb, nk, dt)
    a, b, c = m.a, m.b, np.concatenate([[1.0], np.zeros(nc)])

    def split(theta):
        return np.concatenate([[1.0], theta[:na]]), theta[na:na + nb], np.concatenate([[1.0], theta[na + nb:]])

    for _ in range(iterations):
        e = y - ArmaxModel(a, b, nk, dt, c).predict(u, y)
        # regressors filtered through 1/C: the gradient of the prediction error
        yf, uf, ef = (signal.lfilter([1.0], c, v) for v in (y, u, e))
        phi = np.array([np.concatenate([-yf[k - na:k][::-1] if na else [], uf[k - nk - nb + 1:k - nk + 1][::-1],
                                        ef[k - nc:k][::-1] if nc else []]) for k in range(start, y.size)])
        step, *_ = np.linalg.lstsq(phi, e[start:], rcond=None)
        current = np.concatenate([a[1:], b, c[1:]])
        a_new, b_new, c_new = split(current + step)
        while nc and not np.all(np.abs(np.roots(c_new)) < 1.0):  # keep C minimum phase: halve the step
            step = step / 2
            a_new, b_new, c_new = split(current + step)
        a, b, c = a_new, b_new, c_new
        if np.linalg.norm(step) < 1e-10:
            break
    return ArmaxModel(a, b, nk, dt, c)


@dataclass(frozen=True)
class OutputErrorModel:
    """A continuous transfer function fitted by output error (the thesis's fminsearch identification)."""

    tf: ct.TransferFunction
    dt: float
    fit: float  # percent, on the estimation data
    iterations: int

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Pure simulation under zero-order-held u from rest."""
        return _simulate_tf(np.squeeze(self.tf.num[0][0]), np.squeeze(self.tf.den[0][0]), np.asarray(u, float), self.dt)


def _simulate_tf(num: np.ndarray, den: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    numd, dend, _ = signal.cont2discrete((np.atleast_1d(num), np.atleast_1d(den)), dt, method="zoh")
    return signal.lfilter(np.squeeze(numd), dend, u)


def output_error(u: np.ndarray, y: np.ndarray, dt: float, *, n_poles: int, n_zeros: int = 0,
                 initial: ct.TransferFunction | None = None, max_iter: int = 4000) -> OutputErrorModel:
    """Fit ``(b_m s^m + ... + b_0) / (a_n s^n + ... + a_1 s + 1)`` to y by Nelder-Mead on the simulation error.

    The denominator is normalised to a unit constant term (as the thesis's eq. 3.1 and 3.2), so the
    DC gain is ``b_0``. Nelder-Mead searches the logarithms of a_1..a_n (positive, as a stable
    denominator's are); for each denominator the numerator is the least-squares one (it enters the
    simulated output linearly), which makes the search robust. The start is the best of
    ``(tau s + 1)^n`` over a grid of tau, or ``initial``.
    """
    u, y = _check(u, y, n_poles + n_zeros + 1)
    if n_zeros >= n_poles:
        raise IdentificationError(f"need fewer zeros than poles for a strictly proper model, got {n_zeros} and {n_poles}")
    u0, y0 = u - u[0], y - y[0]  # deviations from the initial operating point

    def den_of(x):
        return np.concatenate([np.exp(x)[::-1], [1.0]])  # x = log [a_1 .. a_n] -> [a_n .. a_1, 1]

    def solve(den):
        basis = np.column_stack([_simulate_tf(np.r_[1.0, np.zeros(j)], den, u0, dt) for j in range(n_zeros + 1)])
        coef, *_ = np.linalg.lstsq(basis, y0, rcond=None)
        return coef[::-1], y0 - basis @ coef  # numerator highest power first, residual

    def cost(x):
        den = den_of(x)
        if not np.all(np.isfinite(den)) or not np.all(np.real(np.roots(den)) < 0):
            return 1e30
        return float(np.dot(*(solve(den)[1],) * 2))

    if initial is not None:
        den0 = np.atleast_1d(np.squeeze(initial.den[0][0])).astype(float)
        den0 = den0 / den0[-1]
        x0 = np.log(np.abs(den0[:-1][::-1]) + 1e-12)
    else:
        candidates = []
        for tau in np.logspace(-1.5, 1.5, 13):
            den = np.poly1d([tau, 1.0]) ** n_poles
            x = np.log(np.asarray(den.coeffs, float)[:-1][::-1])
            candidates.append((cost(x), x))
        x0 = min(candidates, key=lambda c: c[0])[1]
    # stop when log-coefficients agree to 1e-5 and the squared error to 1e-9 of the output's energy
    fatol = 1e-9 * max(1.0, float(np.dot(y0, y0)))
    res = optimize.minimize(cost, x0, method="Nelder-Mead",
                            options={"maxiter": max_iter, "maxfev": 2 * max_iter, "xatol": 1e-5, "fatol": fatol, "adaptive": True})
    den = den_of(res.x)
    num, e = solve(den)
    return OutputErrorModel(ct.tf(num, den), dt, fit_percent(y0, y0 - e), int(res.nit))
