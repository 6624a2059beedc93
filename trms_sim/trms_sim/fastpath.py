"""Compiled batch kernel for the model (Numba), used by :func:`trms_sim.simulate_batch`.

The kernel compiles the very same equation function as the Python and NumPy paths
(:func:`trms_sim.equations.equations`), with :mod:`math` bound for its globals, and runs RK4 over
every experiment of a batch in machine code. The effects that act inside the equations (thrust
asymmetry and drift, yaw cable and stop) come in as a table of their terms, one row per experiment
(:func:`effect_table`, from each effect's :meth:`~trms_sim.effects.Effect.kernel_terms`); an effect
without kernel terms takes the NumPy path. Compiled code is cached beside this file, so only the
first process pays the compile time.
"""

from __future__ import annotations

import math

import numpy as np

from .equations import bind, equations, sign_scalar

__all__ = ["available", "batch_nominal", "batch_effects", "effect_table", "EFFECT_COLUMNS", "TERM_COLUMN", "play_series",
           "compiled_stage", "stage_kind", "rk4_step", "compiled_helpers"]

#: Columns of the effect table (one row per experiment) and their neutral values: backward thrust
#: gains, linear thrust drifts (per s) and their time offsets (s), the cable's stiffness and
#: stiffness x rest angle (N m/rad, N m), the yaw stop's limit (rad), stiffness and damping.
EFFECT_COLUMNS = {"backward_gain_main": 1.0, "backward_gain_tail": 1.0, "drift_main": 0.0, "drift_tail": 0.0,
                  "drift_offset_main": 0.0, "drift_offset_tail": 0.0, "cable_stiffness": 0.0, "cable_stiffness_rest": 0.0,
                  "stop_limit": np.inf, "stop_stiffness": 0.0, "stop_damping": 0.0,
                  **{f"term_{eq}_{i}": 0.0 for eq in ("pitch", "yaw") for i in range(14)}}
#: A table row of no effect.
NEUTRAL_ROW = np.array(list(EFFECT_COLUMNS.values()), dtype=float)
#: Where the missing terms' coefficients start in a table row: the 14 library functions of :mod:`trms_sim.terms`
#: on pitch, then on yaw (N m per unit of the function).
TERM_COLUMN = list(EFFECT_COLUMNS).index("term_pitch_0")
N_TERM_FUNCTIONS = 14
_ADDED = ("cable_stiffness", "cable_stiffness_rest", *(k for k in EFFECT_COLUMNS if k.startswith("term_")))  # these add up

try:  # Numba is a pinned dependency; the NumPy path still works without it.
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None

_kernels: dict[str, object] = {}  # the RK4 batch kernel of each stage kind, compiled when first needed


def available() -> bool:
    """True when Numba can be imported."""
    return numba is not None


def _effect_terms(x, t, e):  # pragma: no cover - compiled; the effects' terms of trms_sim.effects, from the table row e
    g1 = e[0] if x[4] < 0.0 else 1.0
    g2 = e[1] if x[5] < 0.0 else 1.0
    g1 *= max(1.0 + e[2] * (t + e[4]), 0.05)
    g2 *= max(1.0 + e[3] * (t + e[5]), 0.05)
    m_yaw = -e[6] * x[2] + e[7]
    lim = e[8]
    if x[2] > lim or x[2] < -lim:
        excess = x[2] - lim if x[2] > lim else x[2] + lim
        m_yaw += -e[9] * excess - e[10] * x[3]
    return g1, g2, m_yaw


def _term_torques(x, e):  # pragma: no cover - compiled; the missing terms' torques (pitch, yaw), trms_sim.terms's order
    psi, dpsi, phi, dphi, t1, t2 = x[0], x[1], x[2], x[3], x[4], x[5]
    s, c = math.sin(psi), math.cos(psi)
    f = (1.0, s, c, dpsi * abs(dpsi), phi * phi * phi, math.sin(phi), math.cos(phi), dphi * abs(dphi), dphi * dphi * s * c,
         dpsi * dphi, t1, t1 * abs(t1), t2, t2 * abs(t2))
    mp = 0.0
    my = 0.0
    for i in range(14):
        mp += e[TERM_COLUMN + i] * f[i]
        my += e[TERM_COLUMN + 14 + i] * f[i]
    return mp, my


#: The compiled stages: the nominal equations, with the effects' in-equation terms, and with the missing terms too.
STAGES = ("nominal", "effects", "terms")
_stages: dict[str, object] = {}


def compiled_stage(kind: str | bool):
    """The equations at a state tuple, compiled: ``stage(x, t, c, e, u1, u2)`` gives the 7 derivatives, with the
    in-equation terms of the effect table row ``e`` (``"effects"``; and the missing terms: ``"terms"``) or the
    nominal equations (``"nominal"``, ``e`` unused; ``True``/``False`` stand for effects/nominal). One function for
    the open-loop kernels here and the closed loops of :mod:`trms_control.batch_loop`."""
    kind = ("effects" if kind else "nominal") if isinstance(kind, bool) else kind
    if kind not in _stages:
        sgn = numba.njit(cache=True)(sign_scalar)
        eq = numba.njit(cache=True)(bind(equations, _sin=math.sin, _cos=math.cos, _sgn=sgn))
        fx = numba.njit(cache=True)(_effect_terms)
        tt = numba.njit(cache=True)(_term_torques)
        if kind == "terms":
            def stage(x, t, c, e, u1, u2):  # pragma: no cover - compiled; the equations with effects and missing terms
                g1, g2, m_yaw = fx(x, t, e)
                mp, my = tt(x, e)
                return eq(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u1, u2, c, g1, g2, mp, m_yaw + my)
        elif kind == "effects":
            def stage(x, t, c, e, u1, u2):  # pragma: no cover - compiled; the equations with the effects' terms
                g1, g2, m_yaw = fx(x, t, e)
                return eq(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u1, u2, c, g1, g2, 0.0, m_yaw)
        else:
            def stage(x, t, c, e, u1, u2):  # pragma: no cover - compiled; the nominal equations
                return eq(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u1, u2, c, 1.0, 1.0, 0.0, 0.0)
        name = {"nominal": "stage_nominal", "effects": "stage_fx", "terms": "stage_terms"}[kind]
        stage.__name__ = stage.__qualname__ = name
        _stages[kind] = numba.njit(cache=True)(stage)
    return _stages[kind]




def stage_kind(table: np.ndarray | None) -> str:
    """The stage a table of effect rows needs: ``nominal`` (no table, or every entry neutral), ``terms`` (a missing
    term's coefficient somewhere), else ``effects``."""
    if table is None:
        return "nominal"
    if np.any(table[:, TERM_COLUMN:TERM_COLUMN + 2 * N_TERM_FUNCTIONS] != 0.0):
        return "terms"
    return "effects"


def _axpy(x, a, d):  # pragma: no cover - compiled; x + a d for the 7-state tuples
    return (x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3], x[4] + a * d[4], x[5] + a * d[5],
            x[6] + a * d[6])


def _rk4_sum(x, h6, k1, k2, k3, k4):  # pragma: no cover - compiled; RK4's weighted sum of the four slopes
    return (x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]), x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]), x[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            x[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]), x[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            x[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]))


def _store(out, b, k, x):  # pragma: no cover - compiled; one sample's state into out[b, k]
    out[b, k, 0] = x[0]
    out[b, k, 1] = x[1]
    out[b, k, 2] = x[2]
    out[b, k, 3] = x[3]
    out[b, k, 4] = x[4]
    out[b, k, 5] = x[5]
    out[b, k, 6] = x[6]


_helpers = None


def compiled_helpers():
    """``_axpy``, ``_rk4_sum`` and ``_store`` compiled once (for every kernel here and in
    :mod:`trms_control.batch_loop`)."""
    global _helpers
    if _helpers is None:
        _helpers = tuple(numba.njit(cache=True)(f) for f in (_axpy, _rk4_sum, _store))
    return _helpers


def rk4_step(stage, name: str):
    """One RK4 step of ``stage`` (the equations at a state tuple and time), compiled: ``step(x, t, h, c, e,
    u1, u2)`` gives the state after h (s). Written once for the open-loop kernels here and the closed loops
    of :mod:`trms_control.batch_loop`; the state is a tuple of 7 floats, which stays in registers."""
    axpy, rk4_sum, _ = compiled_helpers()

    def step(x, t, h, c, e, u1, u2):  # pragma: no cover - compiled
        hh = 0.5 * h
        k1 = stage(x, t, c, e, u1, u2)
        k2 = stage(axpy(x, hh, k1), t + hh, c, e, u1, u2)
        k3 = stage(axpy(x, hh, k2), t + hh, c, e, u1, u2)
        k4 = stage(axpy(x, h, k3), t + h, c, e, u1, u2)
        return rk4_sum(x, h / 6.0, k1, k2, k3, k4)

    step.__name__ = step.__qualname__ = name
    return numba.njit(cache=True)(step)


def _rk4_kernel(stage, name: str):
    """The RK4 loop over a batch around one ``stage``, compiled for that stage: a kernel each without a
    run-time branch (``name`` keeps their cached machine code apart). With the state as a tuple (before:
    arrays) it runs about 1.35 times as fast, with the same arithmetic in the same order."""
    step = rk4_step(stage, f"step_{name}")
    store = compiled_helpers()[2]

    def kernel(X0, U, C, E, dt, t0, substeps, out):  # pragma: no cover - compiled
        nb, n = U.shape[0], U.shape[1]
        h = dt / substeps
        for b in range(nb):
            c = C[b]
            e = E[b]
            x = (X0[b, 0], X0[b, 1], X0[b, 2], X0[b, 3], X0[b, 4], X0[b, 5], X0[b, 6])
            store(out, b, 0, x)
            for k in range(n):
                u1 = U[b, k, 0]
                u2 = U[b, k, 1]
                for s in range(substeps):
                    x = step(x, t0 + k * dt + s * h, h, c, e, u1, u2)
                store(out, b, k + 1, x)
        return out

    kernel.__name__ = kernel.__qualname__ = name
    return numba.njit(cache=True)(kernel)


def effect_table(effects, b: int) -> np.ndarray | None:
    """The (B, len(EFFECT_COLUMNS)) table of the effects' in-equation terms, None when an effect has
    none that the kernel knows (or two effects claim one column that does not add up)."""
    table = {k: np.full(b, v) for k, v in EFFECT_COLUMNS.items()}
    seen: set[str] = set()
    for e in effects:
        terms = e.kernel_terms()
        if terms is None:
            return None
        for k, v in terms.items():
            if k in seen and k not in _ADDED:
                return None
            seen.add(k)
            v = np.broadcast_to(np.asarray(v, dtype=float), (b,))
            table[k] = table[k] + v if k in _ADDED else v.copy()
    return np.stack([table[k] for k in EFFECT_COLUMNS], axis=1)


def batch_effects(X0: np.ndarray, U: np.ndarray, C: np.ndarray, E: np.ndarray | None, dt: float, t0: float,
                  substeps: int) -> np.ndarray:
    """As :func:`batch_nominal`, with the effects' terms of the table E (B, len(EFFECT_COLUMNS)) from
    :func:`effect_table` (None: none), at plant times from t0 (s)."""
    kind = stage_kind(E)
    if kind not in _kernels:
        _kernels[kind] = _rk4_kernel(compiled_stage(kind), f"kernel_{kind}")
    out = np.empty((U.shape[0], U.shape[1] + 1, 7))
    table = np.zeros((U.shape[0], len(EFFECT_COLUMNS))) if E is None else np.ascontiguousarray(E, dtype=float)
    return _kernels[kind](np.ascontiguousarray(X0, dtype=float), U, np.ascontiguousarray(C, dtype=float), table,
                          float(dt), float(t0), int(substeps), out)


def batch_nominal(X0: np.ndarray, U: np.ndarray, C: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """Integrate the nominal model: X0 (B, 7), U (B, N, 2) in V (already clipped), C (B, 21).

    Returns the states at the sample times, shape (B, N+1, 7).
    """
    return batch_effects(X0, U, C, None, dt, 0.0, substeps)


def _play(v: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Play (backlash) over each row of v (B, N): y_0 = v_0, y_k = clip(y_(k-1), v_k - half, v_k + half)."""
    out = np.empty_like(v)
    for b in range(v.shape[0]):
        y = v[b, 0]
        for k in range(v.shape[1]):
            lo, hi = v[b, k] - half[b], v[b, k] + half[b]
            y = lo if y < lo else (hi if y > hi else y)
            out[b, k] = y
    return out


_play_kernels: dict[str, object] = {}  # the RK4 batch kernel of each stage kind, compiled when first needed


def play_series(v: np.ndarray, half: np.ndarray) -> np.ndarray:
    """:func:`_play` compiled by Numba when it is installed (the same loop in Python otherwise)."""
    global _play_kernel
    if _play_kernel is None:
        _play_kernel = numba.njit(cache=True)(_play) if numba is not None else _play
    return _play_kernel(v, half)
