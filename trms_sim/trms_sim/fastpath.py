"""Compiled batch kernels for the model (Numba), used by :func:`trms_sim.simulate_batch` and the diagnosis.

The kernels compile the very same equation function as the Python and NumPy paths
(:func:`trms_sim.equations.equations`), with :mod:`math` bound for its globals, and run RK4 over every
experiment of a batch in machine code. The effects that act inside the equations (thrust asymmetry and
drift, yaw cable and stop, missing terms) come in as a table of their terms, one row per experiment
(:func:`effect_table`, from each effect's :meth:`~trms_sim.effects.Effect.kernel_terms`); an effect without
kernel terms takes the NumPy path. Every compiled function is defined at module level, so Numba caches
its machine code beside this file and a new process loads it instead of compiling again.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .equations import bind, equations

__all__ = ["available", "batch_nominal", "batch_effects", "batch_windows", "effect_table", "EFFECT_COLUMNS", "TERM_COLUMN",
           "NEUTRAL_ROW", "STAGES", "stage_kind", "stage_code", "stage", "rk4_step", "store", "rotor_play_series",
           "cache_depends_on", "lfilter_rows"]

#: Columns of the effect table (one row per experiment) and their neutral values: backward thrust
#: gains, linear thrust drifts (per s) and their time offsets (s), the cable's stiffness and
#: stiffness x rest angle (N m/rad, N m), the yaw stop's limit (rad), stiffness and damping, the
#: coefficients of the 14 functions of the missing-term library on pitch, then on yaw (N m), and the
#: drifts' saturation rates (1/s; 0: a linear drift).
EFFECT_COLUMNS = {"backward_gain_main": 1.0, "backward_gain_tail": 1.0, "drift_main": 0.0, "drift_tail": 0.0,
                  "drift_offset_main": 0.0, "drift_offset_tail": 0.0, "cable_stiffness": 0.0, "cable_stiffness_rest": 0.0,
                  "stop_limit": np.inf, "stop_stiffness": 0.0, "stop_damping": 0.0,
                  **{f"term_{eq}_{i}": 0.0 for eq in ("pitch", "yaw") for i in range(14)},
                  "drift_saturation_main": 0.0, "drift_saturation_tail": 0.0}
#: A table row of no effect.
NEUTRAL_ROW = np.array(list(EFFECT_COLUMNS.values()), dtype=float)
#: Where the missing terms' coefficients start in a table row (the order of :data:`trms_sim.terms.TERM_NAMES`).
TERM_COLUMN = list(EFFECT_COLUMNS).index("term_pitch_0")
N_TERM_FUNCTIONS = 14
_COLUMN = {k: j for j, k in enumerate(EFFECT_COLUMNS)}
_SATURATION_MAIN, _SATURATION_TAIL = _COLUMN["drift_saturation_main"], _COLUMN["drift_saturation_tail"]
_ADDED = ("cable_stiffness", "cable_stiffness_rest", *(k for k in EFFECT_COLUMNS if k.startswith("term_")))  # these add up
#: The stages a kernel runs: the nominal equations, with the effects' in-equation terms, and with missing terms too.
STAGES = ("nominal", "effects", "terms")

try:  # Numba is a pinned dependency; the NumPy path still works without it.
    import numba

    def _jit(fn):
        return numba.njit(cache=True)(fn)

    def _inline(fn):
        # inlined into its callers at Numba's level: the same operations in the same order (bit for bit the same
        # results) without a function call per RK4 stage (docs/performance.md has the cost it saves). Not cached on
        # its own: its callers' machine code holds it.
        return numba.njit(inline="always")(fn)
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None

    def _jit(fn):
        return fn

    _inline = _jit


def available() -> bool:
    """True when Numba can be imported."""
    return numba is not None


def _sign_branchless(v: float) -> float:
    """:func:`trms_sim.equations.sign_scalar`'s values (1, -1, and 0 for 0, -0 and NaN) without a branch: compiled into
    the kernels, where the branch had cost about a tenth of a step (docs/performance.md)."""
    return (v > 0.0) * 1.0 - (v < 0.0) * 1.0


_sgn = _inline(_sign_branchless)
_eq = _inline(bind(equations, _sin=math.sin, _cos=math.cos, _sgn=_sgn))


@_inline
def _effect_terms(x, t, e):  # pragma: no cover - compiled; the effects' terms of trms_sim.effects, from the table row e
    g1 = e[0] if x[4] < 0.0 else 1.0
    g2 = e[1] if x[5] < 0.0 else 1.0
    s1 = t + e[4]
    s2 = t + e[5]
    if e[_SATURATION_MAIN] > 0.0:  # a drift that saturates: its time, (1 - exp(-k s)) / k
        s1 = -math.expm1(-e[_SATURATION_MAIN] * s1) / e[_SATURATION_MAIN]
    if e[_SATURATION_TAIL] > 0.0:
        s2 = -math.expm1(-e[_SATURATION_TAIL] * s2) / e[_SATURATION_TAIL]
    g1 *= max(1.0 + e[2] * s1, 0.05)
    g2 *= max(1.0 + e[3] * s2, 0.05)
    m_yaw = -e[6] * x[2] + e[7]
    lim = e[8]
    if x[2] > lim or x[2] < -lim:
        excess = x[2] - lim if x[2] > lim else x[2] + lim
        m_yaw += -e[9] * excess - e[10] * x[3]
    return g1, g2, m_yaw


@_inline
def _term_sums(x, e, s, c, sp, cp):  # pragma: no cover - compiled; the library's functions at x, weighted by row e, summed
    # in order (the sine and cosine of psi and of phi given: s, c, sp, cp)
    dpsi, phi, dphi, t1, t2 = x[1], x[2], x[3], x[4], x[5]
    f = (1.0, s, c, dpsi * abs(dpsi), phi * phi * phi, sp, cp, dphi * abs(dphi), dphi * dphi * s * c, dpsi * dphi, t1,
         t1 * abs(t1), t2, t2 * abs(t2))
    mp = 0.0
    my = 0.0
    for i in range(N_TERM_FUNCTIONS):
        mp += e[TERM_COLUMN + i] * f[i]
        my += e[TERM_COLUMN + N_TERM_FUNCTIONS + i] * f[i]
    return mp, my


@_inline
def _all_term_torques(x, e):  # pragma: no cover - compiled; every function times its coefficient, summed in order
    return _term_sums(x, e, math.sin(x[0]), math.cos(x[0]), math.sin(x[2]), math.cos(x[2]))


@_jit
def _term_torques(x, e):  # pragma: no cover - compiled; the missing terms' torques (pitch, yaw), trms_sim.terms's order
    # _all_term_torques's values bit for bit, at a fraction of its cost: a model has one or two terms, so the sines and
    # cosines (most of the cost) are taken only where a function with a coefficient not zero needs them, and 0 stands
    # in for the others, whose products with their zero coefficients add exactly nothing to the same sums in the same
    # order. Only while every function is finite: a diverging trial (states beyond 1e100) takes every function, so that
    # 0 x inf poisons the sum as it does there. A compiled call, not inlined into each of the four stages (that would
    # triple the kernels' compile time; docs/performance.md).
    psi, dpsi, phi, dphi, t1, t2 = x[0], x[1], x[2], x[3], x[4], x[5]
    if not abs(psi) + abs(dpsi) + abs(phi) + abs(dphi) + abs(t1) + abs(t2) < 1e100:  # (NaN: False)
        return _all_term_torques(x, e)
    T, N = TERM_COLUMN, N_TERM_FUNCTIONS
    both = e[T + 8] != 0.0 or e[T + N + 8] != 0.0  # dphi^2 sin(psi) cos(psi)
    s = math.sin(psi) if both or e[T + 1] != 0.0 or e[T + N + 1] != 0.0 else 0.0
    c = math.cos(psi) if both or e[T + 2] != 0.0 or e[T + N + 2] != 0.0 else 0.0
    sp = math.sin(phi) if e[T + 5] != 0.0 or e[T + N + 5] != 0.0 else 0.0
    cp = math.cos(phi) if e[T + 6] != 0.0 or e[T + N + 6] != 0.0 else 0.0
    return _term_sums(x, e, s, c, sp, cp)


@_inline
def stage(x, t, c, e, u1, u2, kind):  # pragma: no cover - compiled
    """The seven derivatives at the state tuple ``x``: the nominal equations (``kind`` 0), with the effects' terms
    of the table row ``e`` (1), and with the missing terms too (2). One function for the open-loop kernels here and
    the closed loops of :mod:`trms_control.batch_loop`."""
    g1, g2, mp, my = 1.0, 1.0, 0.0, 0.0
    if kind != 0:
        g1, g2, my = _effect_terms(x, t, e)
        if kind == 2:
            mp, m_terms = _term_torques(x, e)
            my = my + m_terms
    # one call of the equations: inlined four times into each RK4 step, one copy each keeps compiling short
    return _eq(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u1, u2, c, g1, g2, mp, my)


@_inline
def _axpy(x, a, d):  # pragma: no cover - compiled; x + a d for the 7-state tuples
    return (x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3], x[4] + a * d[4], x[5] + a * d[5],
            x[6] + a * d[6])


@_inline
def _rk4_sum(x, h6, k1, k2, k3, k4):  # pragma: no cover - compiled; RK4's weighted sum of the four slopes
    return (x[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]), x[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            x[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]), x[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            x[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]), x[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            x[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]))


@_jit
def store(out, b, k, x):  # pragma: no cover - compiled
    """One sample's state tuple into ``out[b, k]``."""
    out[b, k, 0] = x[0]
    out[b, k, 1] = x[1]
    out[b, k, 2] = x[2]
    out[b, k, 3] = x[3]
    out[b, k, 4] = x[4]
    out[b, k, 5] = x[5]
    out[b, k, 6] = x[6]


def _rk4_step(x, t, h, c, e, u1, u2, kind):  # pragma: no cover - compiled
    """One RK4 step of h (s) from the state tuple ``x`` at time t under the voltages (u1, u2): the state after it.
    Written once for the open-loop kernels here and the closed loops of :mod:`trms_control.batch_loop`; the state
    is a tuple of 7 floats, which stays in registers."""
    hh = 0.5 * h
    k1 = stage(x, t, c, e, u1, u2, kind)
    k2 = stage(_axpy(x, hh, k1), t + hh, c, e, u1, u2, kind)
    k3 = stage(_axpy(x, hh, k2), t + hh, c, e, u1, u2, kind)
    k4 = stage(_axpy(x, h, k3), t + h, c, e, u1, u2, kind)
    return _rk4_sum(x, h / 6.0, k1, k2, k3, k4)


#: The RK4 step as a compiled function of its own, for the closed loops of :mod:`trms_control.batch_loop` (inlined
#: there, their long kernels would take seconds more to compile than the step saves them).
rk4_step = _jit(_rk4_step)
_rk4_inlined = _inline(_rk4_step)  # the same step inlined into this module's kernels


@_jit
def _batch_kernel(X0, U, C, E, dt, t0, substeps, kind, out):  # pragma: no cover - compiled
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
                x = _rk4_inlined(x, t0 + k * dt + s * h, h, c, e, u1, u2, kind)
            store(out, b, k + 1, x)
    return out


@_jit
def _window_kernel(X0, U, row, start, length, C, E, dt, substeps, kind, out):  # pragma: no cover - compiled
    nb = X0.shape[0]
    h = dt / substeps
    for b in range(nb):
        c = C[b]
        e = E[b]
        r = row[b]
        k0 = start[b]
        x = (X0[b, 0], X0[b, 1], X0[b, 2], X0[b, 3], X0[b, 4], X0[b, 5], X0[b, 6])
        out[b, 0, 0] = x[0]
        out[b, 0, 1] = x[2]
        for k in range(length - 1):
            u1 = U[r, k0 + k, 0]
            u2 = U[r, k0 + k, 1]
            for s in range(substeps):
                x = _rk4_inlined(x, k * dt + s * h, h, c, e, u1, u2, kind)
            out[b, k + 1, 0] = x[0]
            out[b, k + 1, 1] = x[2]
    return out


def stage_kind(table: np.ndarray | None) -> str:
    """The stage a table of effect rows needs: ``nominal`` (no table), ``terms`` (a missing term's coefficient
    somewhere), else ``effects``."""
    if table is None:
        return "nominal"
    if np.any(table[:, TERM_COLUMN:TERM_COLUMN + 2 * N_TERM_FUNCTIONS] != 0.0):
        return "terms"
    return "effects"


def stage_code(table: np.ndarray | None) -> int:
    """The ``kind`` argument of :func:`stage` for a table (0, 1, 2: see :func:`stage_kind`)."""
    return STAGES.index(stage_kind(table))


def effect_table(effects, b: int) -> np.ndarray | None:
    """The (B, len(EFFECT_COLUMNS)) table of the effects' in-equation terms, None when an effect has
    none that the kernel knows (or two effects claim one column that does not add up)."""
    table = np.tile(NEUTRAL_ROW, (b, 1))
    seen: set[str] = set()
    for e in effects:
        terms = e.kernel_terms()
        if terms is None:
            return None
        for k, v in terms.items():
            if k in seen and k not in _ADDED:
                return None
            seen.add(k)
            j = _COLUMN[k]  # an effect names only the table's columns
            v = np.broadcast_to(np.asarray(v, dtype=float), (b,))
            table[:, j] = table[:, j] + v if k in _ADDED else v
    return table


def _table(E: np.ndarray | None, b: int) -> np.ndarray:
    return np.zeros((b, len(EFFECT_COLUMNS))) if E is None else np.ascontiguousarray(E, dtype=float)


def batch_effects(X0: np.ndarray, U: np.ndarray, C: np.ndarray, E: np.ndarray | None, dt: float, t0: float,
                  substeps: int) -> np.ndarray:
    """As :func:`batch_nominal`, with the effects' terms of the table E (B, len(EFFECT_COLUMNS)) from
    :func:`effect_table` (None: none), at plant times from t0 (s)."""
    out = np.empty((U.shape[0], U.shape[1] + 1, 7))
    return _batch_kernel(np.ascontiguousarray(X0, dtype=float), U, np.ascontiguousarray(C, dtype=float), _table(E, U.shape[0]),
                         float(dt), float(t0), int(substeps), stage_code(E), out)


def batch_nominal(X0: np.ndarray, U: np.ndarray, C: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """Integrate the nominal model: X0 (B, 7), U (B, N, 2) in V (already clipped), C (B, 21).

    Returns the states at the sample times, shape (B, N+1, 7).
    """
    return batch_effects(X0, U, C, None, dt, 0.0, substeps)


def batch_windows(X0: np.ndarray, U: np.ndarray, row: np.ndarray, start: np.ndarray, length: int, C: np.ndarray,
                  E: np.ndarray | None, dt: float, substeps: int = 1) -> np.ndarray:
    """Pitch and yaw (B, length, 2), rad, of B windows of one record: member b from the state X0[b] (B, 7) at
    sample ``start[b]`` of the voltages ``U[row[b]]`` (U: (R, N, 2) V, already clipped), with the coefficients
    C[b] (B, 21) and the effect table E[b] (None: the nominal equations), each window's time from 0 s. The same
    steps in the same order as :func:`batch_effects` on the windows' inputs cut out, bit for bit, without cutting
    them out or storing the other states (the input of a window's last sample is not needed)."""
    b = X0.shape[0]
    out = np.empty((b, int(length), 2))
    return _window_kernel(np.ascontiguousarray(X0, dtype=float), np.ascontiguousarray(U, dtype=float),
                          np.ascontiguousarray(row, dtype=np.int64), np.ascontiguousarray(start, dtype=np.int64), int(length),
                          np.ascontiguousarray(C, dtype=float), _table(E, b), float(dt), int(substeps), stage_code(E), out)


@_jit
def _rotor_play(v, half, a, b, g):  # pragma: no cover - compiled
    out = np.empty_like(v)
    for r in range(v.shape[0]):
        tau = g[r] * v[r, 0]  # the lag's steady state of the first voltage, the play centred on it
        y = tau
        for k in range(v.shape[1]):
            nxt = a[r] * tau + b[r] * v[r, k]
            lo, hi = nxt - half[r], nxt + half[r]
            z = lo if y < lo else (hi if y > hi else y)
            out[r, k] = (z - a[r] * y) / b[r]
            tau, y = nxt, z
    return out


def rotor_play_series(v: np.ndarray, half: np.ndarray, a: np.ndarray, b: np.ndarray, g: np.ndarray) -> np.ndarray:
    """A play on a first-order lag's state, given back as the voltage that drives the lag to the played state.

    Per row r of v (B, N) V: the lag's state tau_(k+1) = a tau_k + b v_k (a zero-order-held lag's exact step,
    from its steady state g v_0), its played state y_(k+1) = clip(y_k, tau_(k+1) - half, tau_(k+1) + half), and
    the voltage u_k = (y_(k+1) - a y_k) / b, so that the same lag driven by u has the state y exactly. ``half``,
    ``a``, ``b``, ``g`` are (B,)."""
    f = [np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), v.shape[:1])) for x in (half, a, b, g)]
    return _rotor_play(np.ascontiguousarray(v, dtype=float), *f)


@_jit
def _lfilter_rows(b, a, x, g, out):  # pragma: no cover - compiled
    # out[p] = g[p] x[p, 0] + lfilter(b[p], a[p], x[p] - x[p, 0]): scipy.signal.lfilter's direct form II transposed
    # (its DOUBLE_filt, orders 1 and 2, a[0] == 1), the same operations in the same order as that NumPy expression
    for p in range(x.shape[0]):
        x0 = x[p, 0]
        ss = g[p] * x0
        z0 = 0.0
        z1 = 0.0
        if b.shape[1] == 2:
            b0, b1, a1 = b[p, 0], b[p, 1], a[p, 1]
            for n in range(x.shape[1]):
                xn = x[p, n] - x0
                yn = z0 + b0 * xn
                z0 = xn * b1 - yn * a1
                out[p, n] = ss + yn
        else:
            b0, b1, b2, a1, a2 = b[p, 0], b[p, 1], b[p, 2], a[p, 1], a[p, 2]
            for n in range(x.shape[1]):
                xn = x[p, n] - x0
                yn = z0 + b0 * xn
                z0 = z1 + xn * b1 - yn * a1
                z1 = xn * b2 - yn * a2
                out[p, n] = ss + yn


def lfilter_rows(b: np.ndarray, a: np.ndarray, x: np.ndarray, gain: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``gain[p] * x[p, 0] + scipy.signal.lfilter(b[p], a[p], x[p] - x[p, 0])`` for every row p of x (P, N) at once:
    a linear filter started in its steady state (``gain``, its DC gain, the rotors' case), each row with its own
    coefficients b, a (P, 2) or (P, 3) (first or second order, a[:, 0] == 1), bit for bit the same values as that
    NumPy and SciPy expression, in one compiled call instead of one per row. ``out`` (P, N), possibly a strided
    view, receives the result."""
    b = np.ascontiguousarray(b, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    x = np.asarray(x, dtype=float)
    if b.shape != a.shape or b.ndim != 2 or b.shape[1] not in (2, 3) or b.shape[0] != x.shape[0] or not np.all(a[:, 0] == 1.0):
        raise ValueError(f"lfilter_rows: coefficients {b.shape} and {a.shape} for {x.shape} rows: (P, 2) or (P, 3) with a[:, 0] == 1")
    out = np.empty(x.shape) if out is None else out
    _lfilter_rows(b, a, x, np.ascontiguousarray(gain, dtype=float), out)
    return out


def cache_depends_on(sources: Iterable[str | Path], *kernels) -> bool:
    """Forget the cached machine code of ``kernels`` when a file in ``sources`` changed since it was written.

    Numba invalidates a cached function when its own file changes, not when a function it compiles in from
    another file does (a limitation its documentation states): an edit of :mod:`trms_sim.equations` would
    otherwise leave the kernels here, and the closed loops of :mod:`trms_control.batch_loop`, running the old
    equations. A digest of ``sources`` is kept beside the cache (``<module>.depends.sha256``); where it differs,
    each kernel's cache index is emptied, so the next call compiles and caches again. True when it flushed.
    Call it at import, after the kernels are defined and before they are first called.
    """
    caches = [k._cache for k in kernels if getattr(getattr(k, "_cache", None), "_cache_path", None)]
    if not caches:  # no Numba, or caching off
        return False
    digest = hashlib.sha256()
    for src in sources:
        digest.update(Path(src).read_bytes())
    module = kernels[0].py_func.__module__.rsplit(".", 1)[-1]
    stamp = Path(caches[0]._cache_path) / f"{module}.depends.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return False
        for cache in caches:
            cache.flush()
        stamp.write_text(digest.hexdigest())
    except OSError:  # a cache directory we cannot write: Numba then compiles without caching anyway
        return False
    return True


cache_depends_on([Path(__file__).with_name("equations.py")], store, rk4_step, _batch_kernel, _window_kernel, _rotor_play,
                 _lfilter_rows)
