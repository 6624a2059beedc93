"""The controller law ``C(s) = Kp + Ki / s^lambda + Kd s^mu``, discrete, saturated, bumpless.

- IOPID is ``lambda = mu = 1`` exactly: an exact integrator and a filtered derivative
  ``Kd s / (Tf s + 1)``, no approximation.
- FOPID keeps an exact integrator: ``Ki / s^lambda = Ki * (1/s) * s^(1 - lambda)``, with
  ``s^(1 - lambda)`` an Oustaloup filter (FOMCON's way); ``s^mu`` is the filtered derivative times
  ``s^(mu - 1)`` (or ``s^mu`` alone for mu < 1).
- The output is saturated to [u_min, u_max] V, with back-calculation or conditional integration
  anti-windup; the derivative can act on the measurement; a change of any setting at run time is
  bumpless (the integrator absorbs the jump the new settings would cause).
- Optional feed-forward: a static pitch trim (the voltage that holds the set-point against
  gravity) and a yaw decoupling term proportional to the main rotor's command.

Every filter is discretised with Tustin at the controller's sample time. Construction and
:meth:`PIDController.configure` validate a :class:`ControllerConfig` and raise
:class:`ControllerConfigError` naming the field.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .fractional import DiscreteFilter, discretize, oustaloup

__all__ = ["Mode", "AntiWindup", "Method", "ControllerConfig", "ControllerConfigError", "ControlOutput", "PIDController"]


class Mode(enum.StrEnum):
    """Controller kind."""

    IOPID = "iopid"
    FOPID = "fopid"


class AntiWindup(enum.StrEnum):
    """How the integrator is kept from winding up while the output is saturated."""

    BACK_CALCULATION = "back_calculation"
    CONDITIONAL_INTEGRATION = "conditional_integration"
    NONE = "none"


class Method(enum.StrEnum):
    """Approximation of the fractional powers."""

    OUSTALOUP = "oustaloup"
    REFINED = "refined"


class ControllerConfigError(ValueError):
    """A controller setting is invalid; the message names the field."""


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of one axis controller (gains dimensioned V/rad, V/(rad s^(-lambda)), ...).

    ``lam`` is the integral order (ROS parameter ``lambda``), ``mu`` the derivative order; both in
    (0, 2]. ``dt`` is the sample time in s, ``wb, wh`` the approximation band in rad/s, ``order`` the
    Oustaloup order N. ``d_filter_tf`` is the derivative filter time constant in s (0 = none, only
    allowed when mu < 1, where the Oustaloup band already limits the gain). ``tracking_tf`` is the
    back-calculation time constant in s (0 = sqrt(Td Ti), or Ti without derivative, as
    control_toolbox). ``pitch_trim`` adds the static voltage that holds the pitch set-point
    (needs ``trim_params``: a1, b1, Mg, k1, T10 of the model); ``yaw_decoupling`` (V/V) adds
    ``-yaw_decoupling * u_main`` on the tail channel.
    """

    mode: Mode = Mode.IOPID
    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    lam: float = 1.0
    mu: float = 1.0
    dt: float = 0.01
    wb: float = 1e-3
    wh: float = 1e3
    order: int = 5
    method: Method = Method.OUSTALOUP
    u_min: float = -2.5
    u_max: float = 2.5
    antiwindup: AntiWindup = AntiWindup.BACK_CALCULATION
    tracking_tf: float = 0.0
    d_filter_tf: float = 0.01
    derivative_on_measurement: bool = False
    pitch_trim: bool = False
    trim_params: tuple[float, float, float, float, float] | None = None  # a1, b1, Mg, k1, T10
    yaw_decoupling: float = 0.0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", Mode(self.mode))
            object.__setattr__(self, "method", Method(self.method))
            object.__setattr__(self, "antiwindup", AntiWindup(self.antiwindup))
        except ValueError as exc:
            raise ControllerConfigError(str(exc)) from None
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ControllerConfigError(f"{f.name} must be finite, got {v!r}")
        for name in ("kp", "ki", "kd"):
            if getattr(self, name) < 0:
                raise ControllerConfigError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name, ros_name in (("lam", "lambda"), ("mu", "mu")):
            v = getattr(self, name)
            if not 0.0 < v <= 2.0:
                raise ControllerConfigError(f"{ros_name} must lie in (0, 2], got {v!r}")
        if not self.dt > 0:
            raise ControllerConfigError(f"dt must be > 0 s, got {self.dt!r}")
        if not 0 < self.wb < self.wh:
            raise ControllerConfigError(f"the band needs 0 < wb < wh (rad/s), got wb={self.wb!r}, wh={self.wh!r}")
        if int(self.order) != self.order or self.order < 1:
            raise ControllerConfigError(f"order must be a positive integer, got {self.order!r}")
        if not self.u_min < self.u_max:
            raise ControllerConfigError(f"u_min must be < u_max, got {self.u_min!r} >= {self.u_max!r}")
        if self.tracking_tf < 0 or self.d_filter_tf < 0:
            raise ControllerConfigError("tracking_tf and d_filter_tf must be >= 0 s")
        if self.d_filter_tf == 0 and self.effective_mu >= 1.0:
            raise ControllerConfigError("d_filter_tf must be > 0 s when mu >= 1 (an unfiltered derivative is not causal)")
        if self.pitch_trim and self.trim_params is None:
            raise ControllerConfigError("pitch_trim needs trim_params (a1, b1, Mg, k1, T10 of the model)")

    @property
    def effective_lam(self) -> float:
        """The integral order in force (1 for IOPID)."""
        return 1.0 if self.mode is Mode.IOPID else self.lam

    @property
    def effective_mu(self) -> float:
        """The derivative order in force (1 for IOPID)."""
        return 1.0 if self.mode is Mode.IOPID else self.mu

    def replace(self, **changes: Any) -> ControllerConfig:
        """A validated copy with some settings changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class ControlOutput:
    """One controller update: the command (V) and its parts."""

    u: float
    u_unsaturated: float
    p: float
    i: float
    d: float
    ff: float
    saturated: bool
    error: float


class _Tustin:
    """First-order section run per sample: ``(b0 + b1 q^-1) / (1 + a1 q^-1)``."""

    __slots__ = ("a1", "b0", "b1", "s")

    def __init__(self, b0: float, b1: float, a1: float) -> None:
        self.b0, self.b1, self.a1, self.s = b0, b1, a1, 0.0

    def step(self, x: float) -> float:
        y = self.b0 * x + self.s
        self.s = self.b1 * x - self.a1 * y
        return y

    def reset(self, x: float, y: float) -> None:
        self.s = self.b1 * x - self.a1 * y

    def freqresp(self, zi: np.ndarray) -> np.ndarray:
        """Response at ``zi = exp(-j w dt)``."""
        return (self.b0 + self.b1 * zi) / (1.0 + self.a1 * zi)


def _filtered_derivative(tf: float, dt: float) -> _Tustin:
    """Tustin of s / (tf s + 1)."""
    c = 2.0 / dt
    a0 = tf * c + 1.0
    return _Tustin(c / a0, -c / a0, (1.0 - tf * c) / a0)


def _integrator(dt: float) -> _Tustin:
    """Tustin of 1/s."""
    return _Tustin(dt / 2.0, dt / 2.0, -1.0)


class _Chain:
    """s^q as exact pieces (filtered derivatives or an integrator) times an Oustaloup filter."""

    def __init__(self, q: float, cfg: ControllerConfig, *, derivative_filter: bool) -> None:
        if q >= 1.0:
            n = math.floor(q)
        elif q <= -1.0:
            n = -1
        else:
            n = 0
        frac = q - n
        self.exact: list[_Tustin] = []
        if n > 0:
            self.exact = [_filtered_derivative(cfg.d_filter_tf, cfg.dt) for _ in range(n)]
        elif n < 0:
            self.exact = [_integrator(cfg.dt)]
        elif derivative_filter and q > 0 and cfg.d_filter_tf > 0:
            # mu < 1: Kd s^mu / (tf s + 1) written as a low-pass after s^mu
            c = 2.0 / cfg.dt
            a0 = cfg.d_filter_tf * c + 1.0
            self.exact = [_Tustin(1.0 / a0, 1.0 / a0, (1.0 - cfg.d_filter_tf * c) / a0)]
        self.frac: DiscreteFilter | None = None
        if abs(frac) > 1e-12:
            approx = oustaloup(frac, cfg.wb, cfg.wh, cfg.order, refined=cfg.method is Method.REFINED and 0 < frac < 1)
            self.frac = discretize(approx, cfg.dt)

    def step(self, x: float) -> float:
        if self.frac is not None:
            x = self.frac.step(x)
        for f in self.exact:
            x = f.step(x)
        return x

    def freqresp(self, w: np.ndarray, dt: float) -> np.ndarray:
        """Response of the chain at w (rad/s), as it runs (z = exp(j w dt))."""
        zi = np.exp(-1j * w * dt)
        h = self.frac.freqresp(w) if self.frac is not None else np.ones(w.shape, dtype=complex)
        for f in self.exact:
            h = h * f.freqresp(zi)
        return h

    def reset(self, x: float) -> None:
        """Steady state for a constant input x (derivatives at rest, integrators at zero)."""
        if self.frac is not None:
            self.frac.reset(x)
            x = self.frac.dc_gain * x
        for f in self.exact:
            y = x if f.a1 != -1.0 and abs(f.b0 + f.b1) > 1e-15 else 0.0  # low-pass passes x; others give 0
            f.reset(x, y)
            x = y


def _trim_voltage(setpoint: float, p: tuple[float, float, float, float, float]) -> float:
    """Main voltage (V) whose steady rotor torque balances gravity at pitch ``setpoint`` (rad)."""
    a1, b1, mg, k1, t10 = p
    m = mg * math.sin(setpoint)
    if a1 > 0:
        tau = math.copysign((-b1 + math.sqrt(b1 * b1 + 4.0 * a1 * abs(m))) / (2.0 * a1), m)
    else:
        tau = m / b1
    return tau * t10 / k1


class PIDController:
    """One axis's IOPID or FOPID, updated once per sample."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.reset()

    def _build(self) -> None:
        cfg = self.config
        self._int = _integrator(cfg.dt)
        self._int_pre = _Chain(1.0 - cfg.effective_lam, cfg, derivative_filter=False)
        self._der = _Chain(cfg.effective_mu, cfg, derivative_filter=True)
        if cfg.tracking_tf > 0:
            self._tt = cfg.tracking_tf
        elif cfg.ki > 0 and cfg.kp > 0:
            ti = cfg.kp / cfg.ki
            self._tt = math.sqrt(ti * cfg.kd / cfg.kp) if cfg.kd > 0 else ti
        else:
            self._tt = 1.0

    def reset(self) -> None:
        """Clear every state: integrator, fractional memory, previous output."""
        self._build()
        self._offset = 0.0  # added to the integral term by bumpless transfers
        self._aw = 0.0  # u_sat - u_unsat of the previous update
        self._last: ControlOutput | None = None
        self._last_inputs = (0.0, 0.0)  # error and derivative input of the last update
        self._bumpless = False

    def configure(self, config: ControllerConfig) -> None:
        """Take new settings at run time without a jump in the output.

        The filters are rebuilt at the steady state of the last inputs, and on the next update the
        integral term absorbs whatever jump the new settings would cause.
        """
        self.config = config
        self._build()
        e, d_in = self._last_inputs
        self._int_pre.reset(e)
        self._der.reset(d_in)
        self._bumpless = self._last is not None

    def frequency_response(self, w: np.ndarray) -> np.ndarray:
        """The law's linear response from the error to the output at w (rad/s): ``kp + ki I(z) + kd D(z)``, the
        discrete filters as they run (``z = exp(j w dt)``); with the derivative on the measurement it is the same
        in the feedback loop. Limits, anti-windup and feed-forward are not in it."""
        cfg = self.config
        w = np.asarray(w, dtype=float)
        zi = np.exp(-1j * w * cfg.dt)
        i = self._int.freqresp(zi) * self._int_pre.freqresp(w, cfg.dt)
        return cfg.kp + cfg.ki * i + cfg.kd * self._der.freqresp(w, cfg.dt)

    @property
    def last(self) -> ControlOutput | None:
        """The most recent output."""
        return self._last

    def update(self, setpoint: float, measurement: float, *, u_main: float = 0.0) -> ControlOutput:
        """One sample: set-point and measurement in rad, ``u_main`` in V (for yaw decoupling)."""
        cfg = self.config
        e = setpoint - measurement
        p = cfg.kp * e
        d_in = -measurement if cfg.derivative_on_measurement else e
        d = cfg.kd * self._der.step(d_in)
        ff = 0.0
        if cfg.pitch_trim:
            ff += _trim_voltage(setpoint, cfg.trim_params)
        if cfg.yaw_decoupling:
            ff -= cfg.yaw_decoupling * u_main
        v = cfg.ki * self._int_pre.step(e)
        last = self._last
        hold = (cfg.antiwindup is AntiWindup.CONDITIONAL_INTEGRATION and last is not None and last.saturated
                and (last.u_unsaturated - last.u) * v > 0)  # saturated, and the error pushes further
        if cfg.antiwindup is AntiWindup.BACK_CALCULATION:
            v += self._aw / self._tt
        i = last.i if hold else self._int.step(v) + self._offset
        if self._bumpless:
            jump = last.u_unsaturated - (p + i + d + ff)
            self._offset += jump
            i += jump
            self._bumpless = False
        u_unsat = p + i + d + ff
        u = min(max(u_unsat, cfg.u_min), cfg.u_max)
        self._aw = u - u_unsat
        self._last_inputs = (e, d_in)
        out = ControlOutput(u, u_unsat, p, i, d, ff, u != u_unsat, e)
        self._last = out
        return out
