"""How much delay an axis loop takes before it goes unstable: phase margin, crossover, delay margin.

A link between the rig and the controllers adds a delay the model does not have; each second of it
turns the loop's phase by ``-w`` rad at ``w`` rad/s. The loop ``L = C G`` (the controller as it runs:
the discrete filters of :class:`trms_control.controller.PIDController` at ``z = exp(j w dt)``, times the
axis's linearised plant and the zero-order hold's half sample) goes unstable with a delay ``tau``
when ``angle L(j wc) - wc tau`` reaches ``-pi`` at a gain crossover ``wc``; the smallest such ``tau``
over every crossover is the delay margin (``((angle L + pi) mod 2 pi) / wc``), the classic
``phase margin / crossover`` of a loop with one crossover.

The plant is the nominal model (:mod:`trms_sim.model`) linearised at the axis's operating point:
pitch at the set-point with the main rotor at its trim voltage, yaw with the beam there and the tail
rotor at rest; Coulomb friction is left out (it has no slope at rest). One axis at a time, the other
loop open: the coupling through the main rotor's reaction is a disturbance, not part of this loop.
Plain NumPy, no ROS; computed once per change of the gains (some tens of milliseconds).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from trms_control.controller import ControllerConfig, PIDController, _trim_voltage

__all__ = ["LoopMargins", "linearise_axis", "plant_response", "loop_margins", "GuardState", "DelayGuard"]

#: State order of the model: pitch, pitch rate, yaw, yaw rate, main rotor, tail rotor, cross filter.
_PITCH, _YAW = 0, 2


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one axis loop; ``delay_margin_s`` is inf for a loop that never crosses 0 dB."""

    axis: str
    crossover_rad_s: float  # where the delay margin is smallest (nan without a crossover)
    phase_margin_rad: float  # at that crossover
    delay_margin_s: float
    operating_pitch_rad: float

    def as_dict(self) -> dict[str, float | str]:
        """Plain dict (JSON, status messages)."""
        return dataclasses.asdict(self)


def linearise_axis(axis: str, params, pitch_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, b, c)`` of the axis's input voltage (V) -> angle (rad) at the operating point ``pitch_rad``."""
    from trms_sim.model import make_derivative

    if axis not in ("pitch", "yaw"):
        raise ValueError(f"axis: {axis!r} is not 'pitch' or 'yaw'")
    p = dataclasses.replace(params, B2psi=0.0, B2phi=0.0)  # Coulomb friction: no slope at rest
    u1 = _trim_voltage(pitch_rad, (p.a1, p.b1, p.Mg, p.k1, p.T10))
    tau1 = p.k1 * u1 / p.T10
    x0 = np.array([pitch_rad, 0.0, 0.0, 0.0, tau1, 0.0, tau1])
    u0 = np.array([u1, 0.0])
    f = make_derivative(p)

    def rhs(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.array(f(0.0, *(float(v) for v in x), float(u[0]), float(u[1])))

    n = x0.size
    A = np.zeros((n, n))
    for i in range(n):
        h = 1e-6 * max(1.0, abs(x0[i]))
        d = np.zeros(n)
        d[i] = h
        A[:, i] = (rhs(x0 + d, u0) - rhs(x0 - d, u0)) / (2 * h)
    k = 0 if axis == "pitch" else 1
    du = np.zeros(2)
    du[k] = 1e-6
    b = (rhs(x0, u0 + du) - rhs(x0, u0 - du)) / 2e-6
    c = np.zeros(n)
    c[_PITCH if axis == "pitch" else _YAW] = 1.0
    return A, b, c


def plant_response(A: np.ndarray, b: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``c (j w I - A)^-1 b`` at each w (rad/s)."""
    s = 1j * np.asarray(w, dtype=float)
    return np.array([c @ np.linalg.solve(si * np.eye(A.shape[0]) - A, b) for si in s.ravel()]).reshape(s.shape)


def loop_margins(config: ControllerConfig, axis: str, params, pitch_rad: float = 0.0, *, points: int = 600) -> LoopMargins:
    """The delay margin (s) of the axis loop with ``config`` on the model ``params`` (module docstring)."""
    A, b, c = linearise_axis(axis, params, pitch_rad)
    law = PIDController(config)

    def loop(w: np.ndarray) -> np.ndarray:
        return law.frequency_response(w) * plant_response(A, b, c, w) * np.exp(-0.5j * w * config.dt)  # hold: dt/2

    w = np.geomspace(1e-3, math.pi / config.dt * 0.999, points)  # up to the controller's Nyquist frequency
    with np.errstate(divide="ignore"):  # a law with no gain: |L| = 0, no crossover, an infinite margin
        mag = np.log(np.abs(loop(w)))
    best = (math.inf, math.nan, math.nan)
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        lo, hi = math.log(w[i]), math.log(w[i + 1])
        for _ in range(30):  # bisection on log w
            mid = 0.5 * (lo + hi)
            if (math.log(abs(loop(np.array([math.exp(mid)]))[0])) > 0) == (mag[i] > 0):
                lo = mid
            else:
                hi = mid
        wc = math.exp(0.5 * (lo + hi))
        pm = (float(np.angle(loop(np.array([wc]))[0])) + math.pi) % (2 * math.pi)
        if pm / wc < best[0]:
            best = (pm / wc, wc, pm if pm <= math.pi else pm - 2 * math.pi)
    return LoopMargins(axis, best[1], best[2], best[0], float(pitch_rad))


@dataclass(frozen=True)
class GuardState:
    """What :class:`DelayGuard` says: ``level`` ok, warning (the loop may oscillate) or rest (rotors to 0 V)."""

    level: str
    reason: str


class DelayGuard:
    """The link's loop delay against the loop's delay margin and a hard limit.

    ``warning`` once the delay has been past ``margin_s`` for ``persist`` reports in a row (one late datagram
    is not a slow link); ``rest`` once past ``limit_s`` as long; out of ``rest`` only after the delay has been
    within the margin for ``recover_s`` (the rig is not restarted by one good datagram). NaN (no link, or a
    gateway that does not measure it) changes nothing.
    """

    def __init__(self, margin_s: float, limit_s: float, *, persist: int = 5, recover_s: float = 2.0) -> None:
        if not limit_s > 0:
            raise ValueError(f"the delay limit must be a positive number of seconds, got {limit_s!r}")
        self.margin_s, self.limit_s, self.persist, self.recover_s = float(margin_s), float(limit_s), int(persist), float(recover_s)
        self.state = GuardState("ok", "")
        self._over = self._beyond = 0
        self._good_since: float | None = None
        self.delay_s = math.nan
        self.first_warning_s: float | None = None  # when (the caller's clock) the first warning or rest was raised

    def update(self, delay_s: float, now_s: float) -> GuardState:
        """Take one report of the loop delay (s) at ``now_s`` (any clock in s); the state after it."""
        if not math.isfinite(delay_s):
            return self.state
        self.delay_s = float(delay_s)
        self._over = self._over + 1 if delay_s > self.margin_s else 0
        self._beyond = self._beyond + 1 if delay_s > self.limit_s else 0
        if self.state.level == "rest":
            if delay_s <= self.margin_s:
                self._good_since = now_s if self._good_since is None else self._good_since
                if now_s - self._good_since >= self.recover_s:
                    self._good_since = None
                    self.state = GuardState("ok", "")
            else:
                self._good_since = None
            return self.state
        ms = 1e3
        if self._beyond >= self.persist:
            self.state = GuardState("rest", f"the link's loop delay {delay_s * ms:.0f} ms is past the limit {self.limit_s * ms:.0f} ms "
                                            f"(delay margin {self.margin_s * ms:.0f} ms): rotors at rest until it is within the "
                                            f"margin for {self.recover_s:g} s")
        elif self._over >= self.persist:
            self.state = GuardState("warning", f"the link's loop delay {delay_s * ms:.0f} ms is past this loop's delay margin "
                                               f"{self.margin_s * ms:.0f} ms: the loop may oscillate")
        elif self._over == 0:
            self.state = GuardState("ok", "")
        if self.state.level != "ok" and self.first_warning_s is None:
            self.first_warning_s = now_s
        return self.state
