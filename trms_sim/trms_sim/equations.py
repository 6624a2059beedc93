"""The nominal TRMS equations (docs/model.md), written once for floats, NumPy arrays and Numba.

A leaf module: it imports nothing of the package, so that the model (:mod:`trms_sim.model`), the
compiled kernels (:mod:`trms_sim.fastpath`) and the closed loops of :mod:`trms_control.batch_loop`
all run this one function. :func:`equations` calls ``_sin``, ``_cos`` and ``_sgn`` as globals;
:func:`bind` gives the same code with them bound to NumPy's functions (arrays) or compiled ones.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable

import numpy as np

__all__ = ["equations", "equations_numpy", "bind", "sign_scalar", "N_COEFFICIENTS",
           "A1", "B1", "A2", "B2", "MG", "KGY", "B1PSI", "B2PSI", "B1PHI", "B2PHI", "INV_I1", "INV_I2", "K1_T11", "T10_T11",
           "K2_T21", "T20_T21", "INV_TP", "KC_DIRECT", "KC_FILTER", "PITCH_FREE", "YAW_FREE"]


def sign_scalar(v: float) -> float:
    """sign(v) of a float, with sign(0) = 0 (the spec's friction convention)."""
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


# Functions the equations call; :func:`bind` rebinds them for NumPy arrays or Numba.
_sin, _cos, _sgn = math.sin, math.cos, sign_scalar

#: Index of each coefficient in the tuple (or array row) built by :func:`trms_sim.model.coefficients`.
(A1, B1, A2, B2, MG, KGY, B1PSI, B2PSI, B1PHI, B2PHI, INV_I1, INV_I2, K1_T11,
 T10_T11, K2_T21, T20_T21, INV_TP, KC_DIRECT, KC_FILTER, PITCH_FREE, YAW_FREE) = range(21)
N_COEFFICIENTS = 21


def equations(psi, dpsi, phi, dphi, tau1, tau2, xr, u1, u2, c, g1, g2, m_pitch, m_yaw):
    """The seven derivatives of the state at one point: the only place the equations are written.

    ``c`` holds the coefficients of :func:`trms_sim.model.coefficients`; ``g1, g2`` are factors on the
    rotor torques and ``m_pitch, m_yaw`` torques (N m) added by effects and terms (1, 1, 0, 0 for the
    nominal model).
    """
    s_psi, c_psi = _sin(psi), _cos(psi)  # side by side: compiled, one sincos call (the same values as sin, cos)
    M1 = (c[A1] * tau1 * abs(tau1) + c[B1] * tau1) * g1        # main rotor torque
    M2 = (c[A2] * tau2 * abs(tau2) + c[B2] * tau2) * g2        # tail rotor torque
    M_G = c[KGY] * M1 * dphi * c_psi                              # gyroscopic torque
    M_Bpsi = c[B1PSI] * dpsi + c[B2PSI] * _sgn(dpsi)            # pitch friction
    M_Bphi = c[B1PHI] * dphi + c[B2PHI] * _sgn(dphi)            # yaw friction
    M_R = c[KC_DIRECT] * tau1 + c[KC_FILTER] * xr               # cross reaction (lead-lag)
    ddpsi = (M1 - c[MG] * s_psi - M_Bpsi - M_G + m_pitch) * c[INV_I1]
    ddphi = (M2 - M_Bphi - M_R + m_yaw) * c[INV_I2]
    return (
        dpsi * c[PITCH_FREE],
        ddpsi * c[PITCH_FREE],
        dphi * c[YAW_FREE],
        ddphi * c[YAW_FREE],
        c[K1_T11] * u1 - c[T10_T11] * tau1,
        c[K2_T21] * u2 - c[T20_T21] * tau2,
        (tau1 - xr) * c[INV_TP],
    )


def bind(fn: Callable, **names: object) -> Callable:
    """The same code as ``fn`` with some of its global names bound to other objects (NumPy's or compiled functions)."""
    return types.FunctionType(fn.__code__, {**fn.__globals__, **names}, fn.__name__)


#: :func:`equations` over NumPy arrays (states, inputs and coefficients of shape (B,)).
equations_numpy = bind(equations, _sin=np.sin, _cos=np.cos, _sgn=np.sign)
