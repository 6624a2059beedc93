"""Compiled batch kernel for the nominal model (Numba), used by :func:`trms_sim.simulate_batch`.

The kernel compiles the very same equation function as the Python and NumPy paths
(:func:`trms_sim.model._equations`), with :mod:`math` bound for its globals, and runs RK4 over
every experiment of a batch in machine code. Effects are Python objects and take the NumPy path.
Compiled code is cached beside this file, so only the first process pays the compile time.
"""

from __future__ import annotations

import math

import numpy as np

from . import model

__all__ = ["available", "batch_nominal"]

try:  # Numba is a pinned dependency; the NumPy path still works without it.
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None

_kernel = None


def available() -> bool:
    """True when Numba can be imported."""
    return numba is not None


def _build():
    sgn = numba.njit(cache=True)(model._sign_scalar)
    eq = numba.njit(cache=True)(model._bind(model._equations, _sin=math.sin, _cos=math.cos, _sgn=sgn))

    @numba.njit(cache=True)
    def kernel(X0, U, C, dt, substeps, out):  # pragma: no cover - compiled
        nb, n = U.shape[0], U.shape[1]
        h = dt / substeps
        hh = 0.5 * h
        h6 = h / 6.0
        x = np.empty(7)
        y = np.empty(7)
        k1 = np.empty(7)
        k2 = np.empty(7)
        k3 = np.empty(7)
        k4 = np.empty(7)
        for b in range(nb):
            c = C[b]
            for i in range(7):
                x[i] = X0[b, i]
                out[b, 0, i] = x[i]
            for k in range(n):
                u1 = U[b, k, 0]
                u2 = U[b, k, 1]
                for _ in range(substeps):
                    d = eq(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u1, u2, c, 1.0, 1.0, 0.0, 0.0)
                    for i in range(7):
                        k1[i] = d[i]
                        y[i] = x[i] + hh * d[i]
                    d = eq(y[0], y[1], y[2], y[3], y[4], y[5], y[6], u1, u2, c, 1.0, 1.0, 0.0, 0.0)
                    for i in range(7):
                        k2[i] = d[i]
                        y[i] = x[i] + hh * d[i]
                    d = eq(y[0], y[1], y[2], y[3], y[4], y[5], y[6], u1, u2, c, 1.0, 1.0, 0.0, 0.0)
                    for i in range(7):
                        k3[i] = d[i]
                        y[i] = x[i] + h * d[i]
                    d = eq(y[0], y[1], y[2], y[3], y[4], y[5], y[6], u1, u2, c, 1.0, 1.0, 0.0, 0.0)
                    for i in range(7):
                        k4[i] = d[i]
                        x[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
                for i in range(7):
                    out[b, k + 1, i] = x[i]
        return out

    return kernel


def batch_nominal(X0: np.ndarray, U: np.ndarray, C: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """Integrate the nominal model: X0 (B, 7), U (B, N, 2) in V (already clipped), C (B, 21).

    Returns the states at the sample times, shape (B, N+1, 7).
    """
    global _kernel
    if _kernel is None:
        _kernel = _build()
    out = np.empty((U.shape[0], U.shape[1] + 1, 7))
    return _kernel(np.ascontiguousarray(X0, dtype=float), U, np.ascontiguousarray(C, dtype=float),
                   float(dt), int(substeps), out)
