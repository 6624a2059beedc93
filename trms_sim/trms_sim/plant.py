"""A steppable simulated plant and the command checks a real plant's driver would make.

This is what the simulator node wraps (the node only owns topics, parameters and timing):
:class:`CommandGate` checks rotor commands as they arrive, :class:`PlantSimulator` advances the
model one sample period at a time under a zero-order hold and produces sensor readings with
optional seeded noise and encoder quantisation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .effects import Effect
from .errors import SimulationInputError
from .integrate import _initial_state, advance
from .model import N_STATES, U_LIMIT_V, make_derivative
from .params import ModelConfig, ModelParams
from .terms import model_effects

__all__ = ["CommandGate", "GateStatus", "PlantSimulator", "Reading", "CHANNELS"]

CHANNELS = ("main", "tail")

FLAG_CLIPPED = 1
FLAG_REJECTED = 2
FLAG_COMMAND_TIMEOUT = 4


@dataclass
class GateStatus:
    """What happened to one submitted value."""

    accepted: bool
    clipped: bool
    warn: bool  # first rejection of a burst: log it


class CommandGate:
    """Checks rotor voltage commands (V) per channel, as the real plant's safety would.

    - a NaN or infinite value is rejected and counted; the last good value holds; ``warn`` is
      True only for the first rejection of a burst (a good value ends the burst);
    - a value outside [-2.5, 2.5] V is clipped and counted;
    - a channel with no accepted command for longer than ``timeout_s`` (s) reads 0 V.
    """

    def __init__(self, timeout_s: float = 0.5, limit_v: float = U_LIMIT_V) -> None:
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise SimulationInputError(f"command timeout must be a positive number of seconds, got {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self.limit_v = float(limit_v)
        self.reset()

    def reset(self) -> None:
        """Forget every command and counter."""
        self._value = [0.0, 0.0]
        self._time: list[float | None] = [None, None]
        self._in_burst = [False, False]
        self.rejected = 0
        self.clipped = 0
        self._flags = 0

    def submit(self, channel: int, value: float, t: float) -> GateStatus:
        """Offer a command for channel 0 (main) or 1 (tail) at time t (s)."""
        if not math.isfinite(value):
            self.rejected += 1
            self._flags |= FLAG_REJECTED
            warn = not self._in_burst[channel]
            self._in_burst[channel] = True
            return GateStatus(False, False, warn)
        self._in_burst[channel] = False
        clipped = abs(value) > self.limit_v
        if clipped:
            self.clipped += 1
            self._flags |= FLAG_CLIPPED
            value = math.copysign(self.limit_v, value)
        self._value[channel] = float(value)
        self._time[channel] = t
        return GateStatus(True, clipped, False)

    def output(self, t: float) -> tuple[float, float, int]:
        """Voltages to apply at time t (s) and the flags raised since the last call."""
        flags, self._flags = self._flags, 0
        u = []
        for ch in (0, 1):
            last = self._time[ch]
            if last is None or t - last > self.timeout_s + 1e-9:
                u.append(0.0)
                if last is not None:
                    flags |= FLAG_COMMAND_TIMEOUT
            else:
                u.append(self._value[ch])
        return u[0], u[1], flags

    def last_time(self, channel: int) -> float | None:
        """Time (s) of the last accepted command on a channel, or None."""
        return self._time[channel]


@dataclass(frozen=True)
class Reading:
    """One sample of the simulated plant: sensor angles (noise, quantisation, offsets applied) and true states."""

    t: float
    pitch: float
    pitch_rate: float
    yaw: float
    yaw_rate: float
    state: tuple[float, ...]
    u_main: float
    u_tail: float


class PlantSimulator:
    """The TRMS advanced one sample period at a time (RK4 with sub-steps, zero-order-held input).

    Parameters
    ----------
    model : ModelConfig or ModelParams
        Parameters and effects (a parameter file's content) or bare parameters.
    dt : float
        Sample period, s.
    substeps : int
        RK4 steps per period.
    x0 : sequence of 4 or 7 floats
        Initial state (see :func:`trms_sim.simulate`).
    noise_std_rad : (float, float)
        Standard deviation of white sensor noise on pitch and yaw, rad.
    quantum_rad : float
        Encoder resolution, rad (0 = none); readings are rounded to multiples of it.
    seed : int
        Seed of the noise generator; a reset restarts the same noise sequence.
    """

    def __init__(
        self,
        model: ModelConfig | ModelParams,
        *,
        dt: float = 0.01,
        substeps: int = 1,
        x0: Sequence[float] | None = None,
        lock_pitch: bool = False,
        lock_yaw: bool = False,
        noise_std_rad: tuple[float, float] = (0.0, 0.0),
        quantum_rad: float = 0.0,
        seed: int = 0,
    ) -> None:
        if isinstance(model, ModelParams):
            model = ModelConfig(params=model)
        if not (dt > 0 and math.isfinite(dt)):
            raise SimulationInputError(f"dt must be a positive number of seconds, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise SimulationInputError(f"substeps must be a positive integer, got {substeps!r}")
        if any(not (s >= 0 and math.isfinite(s)) for s in noise_std_rad) or not (quantum_rad >= 0):
            raise SimulationInputError("noise standard deviations and the encoder quantum must be >= 0 rad")
        self.config = model
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.lock_pitch, self.lock_yaw = bool(lock_pitch), bool(lock_yaw)
        self.noise_std_rad = (float(noise_std_rad[0]), float(noise_std_rad[1]))
        self.quantum_rad = float(quantum_rad)
        self.seed = int(seed)
        self.effects: list[Effect] = model_effects(model)
        self._input_effects = [e for e in self.effects if type(e).input_stage is not Effect.input_stage]
        for e in self._input_effects:  # (what an effect's form takes from the model: the backlash, its rotor's lag)
            e.bind(model.params.as_dict(), self.dt)
        self._f = make_derivative(model.params, effects=self.effects, lock_pitch=lock_pitch, lock_yaw=lock_yaw)
        self._x0 = _initial_state(x0, self.lock_pitch, self.lock_yaw, None)
        self.reset()

    def reset(self, x0: Sequence[float] | None = None) -> None:
        """Return to time 0 and the initial state (the configured one, or ``x0``)."""
        x = self._x0 if x0 is None else _initial_state(x0, self.lock_pitch, self.lock_yaw, None)
        self._x = x.tolist()
        self.t = 0.0
        self.k = 0
        self._u = (0.0, 0.0)
        self._rng = np.random.default_rng(self.seed)
        for e in self.effects:
            e.reset()
        self._reading = self._measure()

    @property
    def state(self) -> tuple[float, ...]:
        """True state [pitch, pitch_rate, yaw, yaw_rate, tau_main, tau_tail, x_cross]."""
        return tuple(self._x)

    def step(self, u_main: float, u_tail: float) -> Reading:
        """Hold (u_main, u_tail) V over one period, advance, and return the reading at the new time."""
        u = np.clip([float(u_main), float(u_tail)], -U_LIMIT_V, U_LIMIT_V)
        for e in self._input_effects:
            u = e.input_stage(u, self.t)
        self._u = (float(u[0]), float(u[1]))
        self._x = advance(self._f, self._x, self._u[0], self._u[1], self.t, self.dt, self.substeps)
        self.k += 1
        self.t = self.k * self.dt
        if not all(math.isfinite(v) for v in self._x):
            raise SimulationInputError(f"the simulation diverged at t = {self.t:.3f} s (state {self._x})")
        self._reading = self._measure()
        return self._reading

    def reading(self) -> Reading:
        """Sensor reading at the current sample; the same object however often it is asked for."""
        return self._reading

    def _measure(self) -> Reading:
        """Draw the sensor reading of the current state: one noise draw per sample."""
        x = self._x
        pitch, yaw = x[0], x[2]
        for e in self.effects:
            pitch, yaw = e.output_stage(pitch, yaw)
        sp, sy = self.noise_std_rad
        if sp or sy:
            n = self._rng.standard_normal(2)
            pitch, yaw = pitch + sp * n[0], yaw + sy * n[1]
        q = self.quantum_rad
        if q:
            pitch, yaw = q * round(pitch / q), q * round(yaw / q)
        return Reading(self.t, float(pitch), x[1], float(yaw), x[3], tuple(x[:N_STATES]), *self._u)
