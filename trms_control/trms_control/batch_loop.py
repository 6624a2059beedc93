"""Closed loops of a whole population of controllers at once, the controller law included.

A tuner evaluates a swarm or a population per iteration; run one Python loop per candidate and
the interpreter, not the arithmetic, sets the pace. Here every candidate's law is laid out as
arrays (:func:`law_table`, taken from :class:`trms_control.controller.PIDController` itself, so the
same Oustaloup sections, derivative filter, integrator, limits and anti-windup), and one compiled
kernel (Numba; the same code runs as Python without it) closes the loop of every candidate:

- :func:`closed_loop_linear`: around a discrete linear model (``LoopModel``'s ZOH matrices), one axis;
- :func:`closed_loop_nonlinear`: around the nonlinear TRMS model (RK4, both axes, coupling, the
  controllers as the nodes run them: pitch trim, yaw decoupling from the last main command, the
  effects acting inside the equations of an extended model).

The result equals the one-at-a-time loop to rounding (tested), so tuned gains behave on the nodes as
they did in the search.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from trms_sim import equations as _equations
from trms_sim import fastpath as _fastpath
from trms_sim.fastpath import EFFECT_COLUMNS, stage_code
from trms_sim.fastpath import rk4_step as _rk4_step
from trms_sim.fastpath import store as _store

from .controller import AntiWindup, ControllerConfig, ControllerConfigError, PIDController

__all__ = ["LawTable", "law_table", "closed_loop_linear", "closed_loop_nonlinear", "available"]

try:
    import numba

    def _jit(fn):  # module-level functions: Numba caches their machine code beside this file
        return numba.njit(cache=True)(fn)

    def _inline(fn):  # inlined into its compiled callers (the same operations, no call per sample); cached with them
        return numba.njit(inline="always")(fn)
except ImportError:  # pragma: no cover - numba is a pinned dependency
    numba = None

    def _jit(fn):
        return fn

    _inline = _jit

AW_CODES = {AntiWindup.NONE: 0, AntiWindup.BACK_CALCULATION: 1, AntiWindup.CONDITIONAL_INTEGRATION: 2}


def available() -> bool:
    """True when the kernels are compiled (Numba importable)."""
    return numba is not None


@dataclass
class LawTable:
    """The laws of B candidates of one axis as arrays (see :func:`law_table`)."""

    scalars: np.ndarray  # (B, 8): kp, ki, kd, tracking tf, u_min, u_max, anti-windup code, yaw decoupling
    ipre: np.ndarray  # (B, S, 5): sections of s^(1-lambda) (Oustaloup part then exact part), identity-padded
    der: np.ndarray  # (B, S, 5): sections of s^mu (with the derivative filter)
    gains: np.ndarray  # (B, 2): the Oustaloup gains of ipre and der
    integ: np.ndarray  # (B, 3): the exact integrator's Tustin section b0, b1, a1
    derivative_on_measurement: bool
    dt: float

    @property
    def size(self) -> int:
        return self.scalars.shape[0]


def _sections(chain) -> tuple[list[tuple[float, ...]], float]:
    secs: list[tuple[float, ...]] = []
    gain = 1.0
    if chain.frac is not None:
        secs += [tuple(s) for s in chain.frac.sections]
        gain = chain.frac.gain
    secs += [(f.b0, f.b1, 0.0, f.a1, 0.0) for f in chain.exact]
    return secs, gain


def law_table(configs: Sequence[ControllerConfig | None], *, skip_invalid: bool = False) -> Any:
    """The laws of ``configs`` (one axis, one sample time) as arrays; ControllerConfigError names a bad one.

    ``skip_invalid``: return ``(table, ok)`` instead, an invalid (or None) config's row holding a valid
    one's law and ``ok`` False there; the table is None when no config is valid.
    """
    ctrls: list[PIDController | None] = []
    for c in configs:  # validates and builds every filter exactly as the node does
        try:
            ctrls.append(None if c is None else PIDController(c))
        except ControllerConfigError:
            if not skip_invalid:
                raise
            ctrls.append(None)
    if skip_invalid:
        ok = np.array([c is not None for c in ctrls])
        if not ok.any():
            return None, ok
        good = next(i for i, c in enumerate(ctrls) if c is not None)
        configs = [c if ctrls[i] is not None else configs[good] for i, c in enumerate(configs)]
        ctrls = [c if c is not None else ctrls[good] for c in ctrls]
        return _table(configs, ctrls), ok
    if not ctrls:
        raise ValueError("no candidates")
    return _table(configs, ctrls)


def _table(configs: Sequence[ControllerConfig], ctrls: Sequence[PIDController]) -> LawTable:
    dts = {c.dt for c in configs}
    dom = {c.derivative_on_measurement for c in configs}
    if len(dts) != 1 or len(dom) != 1:
        raise ValueError("all candidates of a batch need one sample time and one derivative_on_measurement")
    chains = [(_sections(c._int_pre), _sections(c._der)) for c in ctrls]
    width = max(max(len(a[0]), len(b[0])) for a, b in chains) or 1
    ident = (1.0, 0.0, 0.0, 0.0, 0.0)
    b = len(ctrls)
    ipre = np.tile(np.array(ident), (b, width, 1))
    der = ipre.copy()
    gains = np.ones((b, 2))
    scal = np.zeros((b, 8))
    integ = np.zeros((b, 3))
    for i, (c, ctrl, ((ps, pg), (ds, dg))) in enumerate(zip(configs, ctrls, chains)):
        if ps:
            ipre[i, :len(ps)] = ps
        if ds:
            der[i, :len(ds)] = ds
        gains[i] = (pg, dg)
        scal[i] = (c.kp, c.ki, c.kd, ctrl._tt, c.u_min, c.u_max, AW_CODES[c.antiwindup], c.yaw_decoupling)
        integ[i] = (ctrl._int.b0, ctrl._int.b1, ctrl._int.a1)
    return LawTable(scal, ipre, der, gains, integ, dom.pop(), dts.pop())


# --- the kernels (compiled by Numba when available) ---------------------------------------------------

@_inline
def _cascade(sec, gain, st, x):  # pragma: no cover - compiled
    """One sample through a cascade of second-order sections in transposed direct form II (state st (S, 2))."""
    u = gain * x
    for j in range(sec.shape[0]):
        y = sec[j, 0] * u + st[j, 0]
        st[j, 0] = sec[j, 1] * u - sec[j, 3] * y + st[j, 1]
        st[j, 1] = sec[j, 2] * u - sec[j, 4] * y
        u = y
    return u


def _law_one(b, e, d_in, ff, sc, ipre, der, gains, integ, sp, sd, mem):  # pragma: no cover - compiled
    """_law for candidate b with its states in row 0 of sp, sd, mem (one candidate's memory at a time)."""
    kp, ki, kd, tt, umin, umax, aw = sc[b, 0], sc[b, 1], sc[b, 2], sc[b, 3], sc[b, 4], sc[b, 5], sc[b, 6]
    p = kp * e
    d = kd * _cascade(der[b], gains[b, 1], sd[0], d_in)
    v = ki * _cascade(ipre[b], gains[b, 0], sp[0], e)
    hold = aw == 2 and mem[0, 5] > 0.0 and mem[0, 2] != mem[0, 3] and (mem[0, 3] - mem[0, 2]) * v > 0.0
    if aw == 1:
        v += mem[0, 1] / tt
    if hold:
        i = mem[0, 4]
    else:
        i = integ[b, 0] * v + mem[0, 0]
        mem[0, 0] = integ[b, 1] * v - integ[b, 2] * i
    uu = p + i + d + ff
    u = min(max(uu, umin), umax)
    mem[0, 1] = u - uu
    mem[0, 2] = u
    mem[0, 3] = uu
    mem[0, 4] = i
    mem[0, 5] = 1.0
    return u


_law_one_inlined = _inline(_law_one)  # in the linear loop, where it is most of each sample's work
_law_one = _jit(_law_one)


@_jit
def _linear(A, Bv, Cv, r, sc, ipre, der, gains, integ, dom, y_out, u_out):  # pragma: no cover - compiled
    nb, n = y_out.shape
    nx = A.shape[0]
    x = np.zeros(nx)
    xn = np.zeros(nx)
    for b in range(nb):
        sp = np.zeros((1, ipre.shape[1], 2))
        sd = np.zeros((1, der.shape[1], 2))
        mem = np.zeros((1, 6))
        for j in range(nx):
            x[j] = 0.0
        diverged = False
        for k in range(n):
            yk = 0.0
            for j in range(nx):
                yk += Cv[j] * x[j]
            if diverged or not math.isfinite(yk) or abs(yk) > 1e6 * (1.0 + abs(r[k])):
                diverged = True
                y_out[b, k] = np.nan
                u_out[b, k] = np.nan
                continue
            e = r[k] - yk
            d_in = -yk if dom else e
            uk = _law_one_inlined(b, e, d_in, 0.0, sc, ipre, der, gains, integ, sp, sd, mem)
            y_out[b, k] = yk
            u_out[b, k] = uk
            for j in range(nx):
                acc = Bv[j] * uk
                for m in range(nx):
                    acc += A[j, m] * x[m]
                xn[j] = acc
            for j in range(nx):
                x[j] = xn[j]
    return y_out


@_jit
def _sane(x):  # pragma: no cover - compiled; every state finite and below 1e6 (a diverging loop stops there)
    for v in (x[0], x[1], x[2], x[3], x[4], x[5], x[6]):
        if not math.isfinite(v) or abs(v) > 1e6:
            return False
    return True


@_jit
def _nonlinear(x0, C, E, dt, substeps, kind, rp, ry, ffp, lp, ly, dom_p, dom_y, dead, states, volts):  # pragma: no cover - compiled
    """The closed loops around the compiled RK4 step of the plant (:func:`trms_sim.fastpath.rk4_step`); ``dead``: the
    rotors' dead zones (V), between the command and the plant."""
    scp, ipp, dep, gap, inp = lp
    scy, ipy, dey, gay, iny = ly
    nb, n = volts.shape[0], volts.shape[1]
    h = dt / substeps
    for b in range(nb):
        spp = np.zeros((1, ipp.shape[1], 2))
        sdp = np.zeros((1, dep.shape[1], 2))
        mp = np.zeros((1, 6))
        spy = np.zeros((1, ipy.shape[1], 2))
        sdy = np.zeros((1, dey.shape[1], 2))
        my = np.zeros((1, 6))
        x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6])
        u1_prev = 0.0
        bad = False
        for k in range(n):
            _store(states, b, k, x)
            if bad:
                volts[b, k, 0] = np.nan
                volts[b, k, 1] = np.nan
                continue
            ep = rp[k] - x[0]
            ey = ry[k] - x[2]
            u1 = _law_one(b, ep, -x[0] if dom_p else ep, ffp[k], scp, ipp, dep, gap, inp, spp, sdp, mp)
            u2 = _law_one(b, ey, -x[2] if dom_y else ey, -scy[b, 7] * u1_prev, scy, ipy, dey, gay, iny, spy, sdy, my)
            volts[b, k, 0] = u1
            volts[b, k, 1] = u2
            u1_prev = u1
            if dead[0] > 0.0:
                u1 = max(u1 - dead[0], 0.0) if u1 > 0.0 else min(u1 + dead[0], 0.0)
            if dead[1] > 0.0:
                u2 = max(u2 - dead[1], 0.0) if u2 > 0.0 else min(u2 + dead[1], 0.0)
            for s in range(substeps):
                x = _rk4_step(x, k * dt + s * h, h, C, E, u1, u2, kind)
            if not _sane(x):
                bad = True
    return states


def closed_loop_linear(A: np.ndarray, B: np.ndarray, C: np.ndarray, laws: LawTable, setpoint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outputs y (B, n) and commands u (B, n) of every candidate's loop around x+ = A x + B u, y = C x, from rest.

    ``setpoint`` (n,) is the reference at each sample (rad); a diverging loop gives NaN from there on.
    """
    k = _linear
    r = np.ascontiguousarray(setpoint, dtype=float)
    y = np.empty((laws.size, r.size))
    u = np.empty((laws.size, r.size))
    k(np.ascontiguousarray(A, float), np.ascontiguousarray(np.ravel(B), float), np.ascontiguousarray(np.ravel(C), float), r,
      laws.scalars, laws.ipre, laws.der, laws.gains, laws.integ, laws.derivative_on_measurement, y, u)
    return y, u


def closed_loop_nonlinear(params_row: np.ndarray, x0: np.ndarray, pitch: LawTable, yaw: LawTable, r_pitch: np.ndarray,
                          r_yaw: np.ndarray, ff_pitch: np.ndarray, *, dt: float, substeps: int = 1,
                          effect_row: np.ndarray | None = None, dead_zone_v: tuple[float, float] = (0.0, 0.0)
                          ) -> tuple[np.ndarray, np.ndarray]:
    """States (B, n, 7) and voltages (B, n, 2) of every candidate pair (pitch law b, yaw law b) around the nonlinear model.

    ``params_row`` is the model's packed parameters (:func:`trms_sim.model.pack` of one parameter set),
    ``x0`` the initial 7-state, ``r_*`` the set-points (rad) and ``ff_pitch`` the pitch trim (V) at
    each sample; the yaw law's decoupling acts on the previous main command (as the state the node
    hears carries it). ``effect_row``: the in-equation effects' table row
    (:func:`trms_sim.fastpath.effect_table`), None for the nominal equations; ``dead_zone_v``: the main and tail
    rotors' dead zones (V) between the commands (the voltages returned) and the plant.
    """
    if pitch.size != yaw.size:
        raise ValueError(f"pitch and yaw need as many candidates, got {pitch.size} and {yaw.size}")
    if abs(pitch.dt - dt) > 1e-12 or abs(yaw.dt - dt) > 1e-12:
        raise ValueError(f"the controllers' sample time must be the loop's {dt:g} s")
    if numba is None:  # pragma: no cover - numba is pinned
        raise RuntimeError("the nonlinear batch loop needs numba")
    kind = 0 if effect_row is None else stage_code(np.asarray(effect_row, float)[None])
    n = len(r_pitch)
    states = np.empty((pitch.size, n, 7))
    volts = np.empty((pitch.size, n, 2))
    e = np.zeros(len(EFFECT_COLUMNS)) if effect_row is None else np.ascontiguousarray(effect_row, float)
    lp = (pitch.scalars, pitch.ipre, pitch.der, pitch.gains, pitch.integ)
    ly = (yaw.scalars, yaw.ipre, yaw.der, yaw.gains, yaw.integ)
    _nonlinear(np.ascontiguousarray(x0, float), np.ascontiguousarray(params_row, float), e, float(dt), int(substeps), kind,
               np.ascontiguousarray(r_pitch, float), np.ascontiguousarray(r_yaw, float), np.ascontiguousarray(ff_pitch, float),
               lp, ly, pitch.derivative_on_measurement, yaw.derivative_on_measurement, np.asarray(dead_zone_v, float), states, volts)
    return states, volts


# the nonlinear loop compiles in trms_sim's RK4 step and equations: its cache goes when either file changes
_fastpath.cache_depends_on([_fastpath.__file__, _equations.__file__], _nonlinear)
