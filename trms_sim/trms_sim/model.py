"""The nominal nonlinear TRMS model (docs/model.md): its state, coefficients and right-hand side.

State ``x = [pitch, pitch_rate, yaw, yaw_rate, tau_main, tau_tail, x_cross]`` in rad, rad/s and
dimensionless rotor/filter states; input ``u = [u_main, u_tail]`` in V, model convention
[-2.5, 2.5]. :func:`make_derivative` binds the parameters (floats, or arrays for a batch) and
optional effects into a fast closure; :func:`rhs` is the same right-hand side as a plain
``f(t, x, u, params)`` function in python-control's convention.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .effects import Effect
from .equations import N_COEFFICIENTS, equations, equations_numpy, sign_scalar
from .params import PARAMETER_UNITS, ModelParams, default_params

__all__ = [
    "STATE_NAMES",
    "INPUT_NAMES",
    "N_STATES",
    "U_LIMIT_V",
    "PITCH", "PITCH_RATE", "YAW", "YAW_RATE", "TAU_MAIN", "TAU_TAIL", "X_CROSS",
    "Derivative",
    "make_derivative",
    "coefficients",
    "cross_gain",
    "N_COEFFICIENTS",
    "param_values",
    "rhs",
    "clip_voltage",
    "equilibrium_pitch_locked_yaw",
    "rotor_steady_state",
]

STATE_NAMES = ("pitch", "pitch_rate", "yaw", "yaw_rate", "tau_main", "tau_tail", "x_cross")
INPUT_NAMES = ("u_main", "u_tail")
N_STATES = len(STATE_NAMES)
PITCH, PITCH_RATE, YAW, YAW_RATE, TAU_MAIN, TAU_TAIL, X_CROSS = range(N_STATES)
#: Rotor voltage limit of the model convention, V.
U_LIMIT_V = 2.5

#: ``f(t, psi, dpsi, phi, dphi, tau1, tau2, x_R, u1, u2) -> 7 derivatives``
Derivative = Callable[..., tuple]


def param_values(params: ModelParams | Mapping[str, Any] | Sequence[ModelParams] | None) -> dict[str, Any]:
    """Parameters as ``{name: float}``, or ``{name: array (B,)}`` for a sequence of parameter sets."""
    if params is None:
        params = default_params()
    if isinstance(params, ModelParams):
        return params.as_dict()
    if isinstance(params, Mapping):
        missing = [k for k in PARAMETER_UNITS if k not in params]
        if missing:
            raise ValueError(f"parameter mapping lacks {', '.join(missing)}")
        return {k: (np.asarray(params[k], dtype=float) if np.ndim(params[k]) else float(params[k]))
                for k in PARAMETER_UNITS}
    sets = list(params)
    return {k: np.array([getattr(p, k) for p in sets], dtype=float) for k in PARAMETER_UNITS}


def coefficients(
    params: ModelParams | Mapping[str, Any] | Sequence[ModelParams] | None = None,
    *,
    lock_pitch: bool = False,
    lock_yaw: bool = False,
    cross_gain: Any = 1.0,
) -> tuple:
    """Coefficients used by the equations: floats for one parameter set, arrays (B,) for many."""
    p = param_values(params)
    kc = p["kc"] * cross_gain
    return (
        p["a1"], p["b1"], p["a2"], p["b2"], p["Mg"], p["Kgy"],
        p["B1psi"], p["B2psi"], p["B1phi"], p["B2phi"],
        1.0 / p["I1"], 1.0 / p["I2"],
        p["k1"] / p["T11"], p["T10"] / p["T11"], p["k2"] / p["T21"], p["T20"] / p["T21"],
        1.0 / p["Tp"], kc * p["T0"] / p["Tp"], kc * (1.0 - p["T0"] / p["Tp"]),
        0.0 if lock_pitch else 1.0, 0.0 if lock_yaw else 1.0,
    )


def cross_gain(effects: Sequence[Effect]) -> Any:
    """The product of the effects' factors on the cross-reaction torque (1 for none; an array for a batch)."""
    cross: Any = 1.0
    for e in effects:
        g = e.cross_gain()
        if g is not None:
            cross = cross * np.asarray(g, dtype=float) if np.ndim(g) else cross * g
    return cross


def make_derivative(
    params: ModelParams | Mapping[str, Any] | Sequence[ModelParams] | None = None,
    *,
    effects: Sequence[Effect] = (),
    lock_pitch: bool = False,
    lock_yaw: bool = False,
    vectorised: bool = False,
) -> Derivative:
    """Return the model's right-hand side with parameters and options bound.

    Parameters
    ----------
    params
        One parameter set (floats) or, with ``vectorised=True``, a sequence of sets or a mapping
        of arrays of shape (B,): the states and inputs passed to the closure are then arrays (B,).
    effects
        Optional model extensions (:class:`trms_sim.effects.Effect`); the nominal equations
        below are not changed by them, only complemented.
    lock_pitch, lock_yaw
        Hold an axis (the thesis's "screwed" 1-DOF set-ups): its angle keeps its initial value
        and its rate is zero, so its acceleration is forced to zero.
    vectorised
        Use NumPy functions (for arrays) instead of :mod:`math` (for floats).
    """
    c = coefficients(params, lock_pitch=lock_pitch, lock_yaw=lock_yaw, cross_gain=cross_gain(effects))
    eq = equations_numpy if vectorised else equations
    sign = np.sign if vectorised else sign_scalar
    gain_effects = [e for e in effects if type(e).rotor_gains is not Effect.rotor_gains]
    torque_effects = [e for e in effects if type(e).extra_torques is not Effect.extra_torques]

    if not gain_effects and not torque_effects:
        def derivative(t, psi, dpsi, phi, dphi, tau1, tau2, xr, u1, u2):
            return eq(psi, dpsi, phi, dphi, tau1, tau2, xr, u1, u2, c, 1.0, 1.0, 0.0, 0.0)
        return derivative

    def derivative(t, psi, dpsi, phi, dphi, tau1, tau2, xr, u1, u2):
        g1 = g2 = 1.0
        for e in gain_effects:
            g = e.rotor_gains(tau1, tau2, t)
            if g is not None:
                g1, g2 = g1 * g[0], g2 * g[1]
        m_pitch = m_yaw = 0.0
        for e in torque_effects:
            m = e.extra_torques(psi, dpsi, phi, dphi, t, sign, tau1, tau2)
            if m is not None:
                m_pitch, m_yaw = m_pitch + m[0], m_yaw + m[1]
        return eq(psi, dpsi, phi, dphi, tau1, tau2, xr, u1, u2, c, g1, g2, m_pitch, m_yaw)

    return derivative


def rhs(t: float, x: Sequence[float], u: Sequence[float], params: ModelParams | Mapping[str, Any] | None = None) -> np.ndarray:
    """Nominal right-hand side ``dx/dt = f(t, x, u, params)`` (python-control's ``nlsys`` convention).

    ``u`` is clipped to [-2.5, 2.5] V, as the model's input stage does. Builds the closure on every
    call; for repeated evaluation use :func:`make_derivative`.
    """
    f = make_derivative(params)
    u1, u2 = clip_voltage(float(u[0])), clip_voltage(float(u[1]))
    return np.array(f(t, *(float(v) for v in x), u1, u2))


def clip_voltage(u: Any) -> Any:
    """Clip a voltage (V, scalar or array) to the model's range [-2.5, 2.5] V."""
    if isinstance(u, float):
        return -U_LIMIT_V if u < -U_LIMIT_V else (U_LIMIT_V if u > U_LIMIT_V else u)
    return np.clip(u, -U_LIMIT_V, U_LIMIT_V)


def equilibrium_pitch_locked_yaw(u_main: float, params: ModelParams | None = None) -> float:
    """Pitch equilibrium (rad) with yaw locked and constant main voltage: asin(M1(tau1_ss)/Mg)."""
    p = params or default_params()
    tau = p.k1 * clip_voltage(float(u_main)) / p.T10
    m1 = p.a1 * tau * abs(tau) + p.b1 * tau
    return math.asin(m1 / p.Mg)


def rotor_steady_state(u_main: float, u_tail: float, params: ModelParams | None = None) -> tuple[float, float, float]:
    """Rotor and cross-filter states ``(tau_main, tau_tail, x_cross)`` after the voltages (V) were held long."""
    p = params or default_params()
    tau1 = p.k1 * clip_voltage(float(u_main)) / p.T10
    return tau1, p.k2 * clip_voltage(float(u_tail)) / p.T20, tau1
