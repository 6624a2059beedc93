"""Optional physical terms added to the nominal model, without touching its equations.

An :class:`Effect` can act at four places of the model, each a method with a neutral
default:

- :meth:`Effect.input_stage`: on the zero-order-held voltages, once per sample (dead zone,
  backlash, transport delay); it may keep state, cleared by :meth:`Effect.reset`;
- :meth:`Effect.rotor_gains`: factors on the rotor torques M1, M2 (asymmetric thrust,
  thrust drift);
- :meth:`Effect.cross_gain`: a factor on the main rotor's reaction torque on yaw;
- :meth:`Effect.extra_torques`: torques added to the pitch and yaw equations (cable,
  stopper; the missing terms of :mod:`trms_sim.terms`);
- :meth:`Effect.output_stage`: on the measured angles (sensor offset).

Effects named in a parameter file are looked up in :data:`EFFECTS`; every entry there is a
class whose constructor takes the file's parameters as keyword arguments. The vocabulary of
shared/spec/trms-model.md is defined below: ``dead_zone``, ``thrust_asymmetry``, ``backlash``,
``input_delay``, ``yaw_cable``, ``yaw_stopper``, ``thrust_drift``, ``sensor_offset``,
``cross_coupling``; in a file, e.g. ``effects: {yaw_cable: {stiffness_nm_per_rad: 0.05}}``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from .errors import ParameterFileError

__all__ = ["Effect", "ParameterSpec", "EFFECTS", "register_effect", "validate_effects", "build_effects", "effects_spec", "DeadZone",
           "ThrustAsymmetry", "Backlash", "InputDelay", "YawCable", "YawStopper", "ThrustDrift",
           "SaturatingThrustDrift", "SensorOffset", "CrossCoupling"]


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of an effect, declared once on its class: its unit, the bounds a fit may search
    (``bounds``), the value at which the effect does nothing (``neutral``, None where there is none: a
    rest angle, a stop's limit), the smallest departure from it that counts as the effect
    (``detection_limit``: below it a fit only soaks up other errors), and the coarse grid a fit starts
    from (``grid``; with ``grid_scale`` "yaw_span", fractions of the record's largest yaw angle).
    ``continuous`` is False for a parameter that acts in whole samples (a delay: no gradient)."""

    unit: str
    bounds: tuple[float, float]
    grid: tuple[float, ...]
    neutral: float | None = None
    detection_limit: float | None = None
    grid_scale: str = ""
    continuous: bool = True


def _grid(*parts: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.concatenate(parts))


def _specs(**specs: ParameterSpec) -> Mapping[str, ParameterSpec]:
    """An effect class's parameter declarations (read-only)."""
    return MappingProxyType(specs)


class Effect:
    """Base class of a model extension; every hook defaults to "no change"."""

    #: Vocabulary name of the effect (docs/model.md).
    name: ClassVar[str] = ""
    #: Channels the effect can act on (the first argument of the constructor when there is more than one).
    CHANNELS: ClassVar[tuple[str, ...]] = ()
    #: The parameters a diagnosis fits, by constructor keyword.
    PARAMETERS: ClassVar[Mapping[str, ParameterSpec]] = MappingProxyType({})

    def reset(self) -> None:
        """Clear any internal state (delay line, backlash position)."""

    def bind(self, values: Mapping[str, Any], dt: float) -> None:
        """Take what the effect's form needs from the model it is added to: the model's parameter values
        (``{name: float}``, or arrays (B,) for a batch; :func:`trms_sim.model.param_values`) and the sample period
        dt (s). The backlash's play sits after its rotor's lag and needs that lag; the other effects need nothing."""

    def input_stage(self, u: np.ndarray, t: float) -> np.ndarray:
        """Map commanded voltages ``u[..., 0:2]`` (V) to the voltages the rotors see, at time t (s)."""
        return u

    def input_series(self, u: np.ndarray, t: np.ndarray) -> np.ndarray:
        """:meth:`input_stage` over a whole record: ``u`` (B, N, 2) V at times ``t`` (N,) s, from a reset
        state; returns (B', N, 2) with B' the batch of the effect's parameters where B is 1. Effects
        override it with array code (the default calls :meth:`input_stage` per sample)."""
        self.reset()
        return np.stack([self.input_stage(u[:, k], float(t[k])) for k in range(u.shape[1])], axis=1)

    def rotor_gains(self, tau1: Any, tau2: Any, t: float) -> tuple[Any, Any] | None:
        """Factors on the main and tail rotor torques, or None for none."""
        return None

    def cross_gain(self) -> float | None:
        """Factor on the cross-reaction torque M_R, or None for none."""
        return None

    def extra_torques(
        self, psi: Any, dpsi: Any, phi: Any, dphi: Any, t: float, sign: Callable[[Any], Any], tau1: Any = 0.0, tau2: Any = 0.0
    ) -> tuple[Any, Any] | None:
        """Torques (N m) added to the pitch and yaw equations at the state (rotor states ``tau1``, ``tau2``), or None."""
        return None

    def output_stage(self, pitch: Any, yaw: Any) -> tuple[Any, Any]:
        """Map true angles (rad) to what the sensors read."""
        return pitch, yaw

    def parameters(self) -> dict[str, float]:
        """The effect's parameters, as written to a parameter file."""
        return {}

    def kernel_terms(self) -> dict[str, Any] | None:
        """What the effect adds inside the equations, as columns of the compiled kernel's effect table
        (:data:`trms_sim.fastpath.EFFECT_COLUMNS`), or None when it cannot be compiled. Effects that act only
        on the input, the output or the cross gain add nothing inside: ``{}``."""
        if type(self).rotor_gains is Effect.rotor_gains and type(self).extra_torques is Effect.extra_torques:
            return {}
        return None


#: Registry of the effects a parameter file may name.
EFFECTS: dict[str, type[Effect]] = {}


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: make an effect available to parameter files under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    EFFECTS[cls.name] = cls
    return cls


def build_effects(spec: Mapping[str, Any]) -> list[Effect]:
    """Instantiate the effects of a parameter file's ``effects`` mapping.

    Each entry is ``name: {parameter: value, ...}``, or ``name: [{...}, {...}]`` for the same
    effect on several channels (a dead zone on both rotors).
    """
    out: list[Effect] = []
    for name, entries in spec.items():
        cls = EFFECTS.get(name)
        if cls is None:
            known = ", ".join(sorted(EFFECTS)) or "none are defined yet"
            raise ParameterFileError(f"unknown effect {name!r} (known: {known})")
        for kwargs in entries if isinstance(entries, list) else [entries]:
            if not isinstance(kwargs, Mapping):
                raise ParameterFileError(f"effect {name!r}: parameters must be a mapping (or a list of mappings)")
            try:
                out.append(cls(**dict(kwargs)))
            except (TypeError, ValueError) as exc:
                raise ParameterFileError(f"effect {name!r}: {exc}") from None
    return out


def effects_spec(effects: list[Effect]) -> dict[str, Any]:
    """The ``effects`` mapping of a parameter file that builds ``effects`` again (the missing terms among them
    go to the file's ``terms``: :func:`trms_sim.terms.terms_spec`)."""
    spec: dict[str, Any] = {}
    for e in effects:
        if e.name not in EFFECTS:
            continue
        entry = e.parameters()
        if e.name in spec:
            prev = spec[e.name]
            spec[e.name] = [*prev, entry] if isinstance(prev, list) else [prev, entry]
        else:
            spec[e.name] = entry
    return spec


# ----------------------------------------------------------------------------------- the vocabulary
# Parameters are floats, or arrays (B,) when a batch simulation evaluates many candidates at once.

ROTORS = ("main", "tail")


def _rotor(channel: str) -> int:
    if channel not in ROTORS:
        raise ValueError(f"channel must be 'main' or 'tail', got {channel!r}")
    return ROTORS.index(channel)


def _value(v: Any, name: str, lo: float, hi: float) -> Any:
    arr = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < lo) or np.any(arr > hi):
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}], got {v!r}")
    return float(arr) if arr.ndim == 0 else arr


def _out(v: Any) -> Any:
    return float(v) if np.ndim(v) == 0 else np.asarray(v).tolist()


def _is_scalar(x: Any) -> bool:
    return isinstance(x, float | int)


@register_effect
class DeadZone(Effect):
    """A rotor gives no thrust until |u| exceeds ``threshold_v``; beyond, it sees |u| - threshold (continuous)."""

    name = "dead_zone"
    CHANNELS = ("main", "tail")
    PARAMETERS = _specs(threshold_v=ParameterSpec("V", (0.0, 1.5), _grid(np.linspace(0.03, 0.9, 12)), 0.0, 0.05))

    def __init__(self, channel: str, threshold_v: Any) -> None:
        self.channel, self.i = channel, _rotor(channel)
        self.threshold_v = _value(threshold_v, "threshold_v", 0.0, 2.5)

    def input_stage(self, u: np.ndarray, t: float) -> np.ndarray:
        out = np.array(u, dtype=float)
        v = out[..., self.i]
        out[..., self.i] = np.sign(v) * np.maximum(np.abs(v) - self.threshold_v, 0.0)
        return out

    def input_series(self, u: np.ndarray, t: np.ndarray) -> np.ndarray:
        th = np.reshape(self.threshold_v, (-1, 1))
        out = np.array(np.broadcast_to(u, (max(th.shape[0], u.shape[0]), *u.shape[1:])), dtype=float)
        v = out[..., self.i]
        out[..., self.i] = np.sign(v) * np.maximum(np.abs(v) - th, 0.0)
        return out

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel, "threshold_v": _out(self.threshold_v)}


@register_effect
class ThrustAsymmetry(Effect):
    """A rotor's torque is ``backward_gain`` times the model's when it spins backwards (tau < 0)."""

    name = "thrust_asymmetry"
    CHANNELS = ("main", "tail")
    PARAMETERS = _specs(backward_gain=ParameterSpec("-", (0.1, 3.0), _grid(np.linspace(0.3, 0.9, 6), np.linspace(1.1, 2.0, 6)),
                                                 1.0, 0.1))

    def __init__(self, channel: str, backward_gain: Any) -> None:
        self.channel, self.i = channel, _rotor(channel)
        self.backward_gain = _value(backward_gain, "backward_gain", 0.0, 5.0)

    def rotor_gains(self, tau1: Any, tau2: Any, t: float) -> tuple[Any, Any]:
        tau = tau1 if self.i == 0 else tau2
        g = (self.backward_gain if tau < 0 else 1.0) if _is_scalar(tau) else np.where(tau < 0, self.backward_gain, 1.0)
        return (g, 1.0) if self.i == 0 else (1.0, g)

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel, "backward_gain": _out(self.backward_gain)}

    def kernel_terms(self) -> dict[str, Any]:
        return {f"backward_gain_{self.channel}": self.backward_gain}


@register_effect
class Backlash(Effect):
    """Gear play of total ``width_v`` between the motor and its rotor: the rotor's state follows the motor's lag
    only when pushed past half the play, and holds still inside it.

    The play acts on the rotor's lag state (the torque variable tau of the spec), after the motor's first-order
    lag, not on the voltage: a mechanical play sits after the motor. ``width_v`` is its width in volts of the
    steady state (the play's width on tau is ``g * width_v`` with ``g = k / T0`` the lag's steady-state gain).
    The stage gives back the voltage whose zero-order-held lag has exactly the played state, so the equations
    stay as they are. It needs the model's lag (k, T1, T0 of its rotor) and sample period: :meth:`bind`
    (every simulator of the package binds its effects). It starts from the steady state of its first voltage."""

    name = "backlash"
    CHANNELS = ("main", "tail")
    PARAMETERS = _specs(width_v=ParameterSpec("V", (0.0, 2.0), _grid(np.linspace(0.05, 1.2, 12)), 0.0, 0.05))

    def __init__(self, channel: str, width_v: Any) -> None:
        self.channel, self.i = channel, _rotor(channel)
        self.width_v = _value(width_v, "width_v", 0.0, 2.5)
        self._lag: tuple[Any, Any, Any] | None = None
        self._dt = 0.01
        self._tau: Any = None
        self._y: Any = None

    def bind(self, values: Mapping[str, Any], dt: float) -> None:
        keys = ("k1", "T11", "T10") if self.i == 0 else ("k2", "T21", "T20")
        self._lag = tuple(values[k] for k in keys)  # type: ignore[assignment]
        self._dt = float(dt)

    def _step(self, dt: float) -> tuple[Any, Any, Any]:
        """The lag's exact ZOH step over dt (s): state factor a, input factor b, steady-state gain g."""
        if self._lag is None:
            raise RuntimeError("backlash: its play sits after the rotor's lag; bind(param_values(params), dt) it to the "
                               "model first (simulate, simulate_batch, PlantSimulator and the diagnosis do)")
        k, T1, T0 = (np.asarray(x, dtype=float) for x in self._lag)
        a = np.exp(-(T0 / T1) * dt)
        g = k / T0
        return a, g * (1.0 - a), g

    def reset(self) -> None:
        self._tau = self._y = None

    def input_stage(self, u: np.ndarray, t: float) -> np.ndarray:
        out = np.array(u, dtype=float)
        v = out[..., self.i]
        a, b, g = self._step(self._dt)
        half = 0.5 * g * self.width_v
        if self._tau is None:
            self._tau = self._y = g * v
        nxt = a * self._tau + b * v
        y = np.clip(self._y, nxt - half, nxt + half)
        out[..., self.i] = (y - a * self._y) / b
        self._tau, self._y = nxt, y
        return out

    def input_series(self, u: np.ndarray, t: np.ndarray) -> np.ndarray:
        dt = float(t[1] - t[0]) if t.size > 1 else self._dt
        a, b, g = self._step(dt)
        half = 0.5 * g * np.reshape(self.width_v, -1)
        rows = max(half.size, a.size, u.shape[0])
        out = np.array(np.broadcast_to(u, (rows, *u.shape[1:])), dtype=float)
        from .fastpath import rotor_play_series  # (Numba imported where it is used: see integrate.simulate_batch)

        out[..., self.i] = rotor_play_series(out[..., self.i], *(np.broadcast_to(x, rows) for x in (half, a, b, g)))
        return out

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel, "width_v": _out(self.width_v)}


@register_effect
class InputDelay(Effect):
    """A transport delay of ``delay_s`` (whole samples) between command and rotor on ``main``, ``tail`` or ``both``."""

    name = "input_delay"
    CHANNELS = ("main", "tail", "both")
    PARAMETERS = _specs(delay_s=ParameterSpec("s", (0.0, 1.0), (0.02, 0.04, 0.06, 0.08, 0.1, 0.13, 0.16, 0.2, 0.25, 0.3, 0.4, 0.5),
                                           0.0, 0.03, continuous=False))

    def __init__(self, channel: str, delay_s: Any) -> None:
        if channel not in (*ROTORS, "both"):
            raise ValueError(f"channel must be 'main', 'tail' or 'both', got {channel!r}")
        self.channel = channel
        self.cols = [0, 1] if channel == "both" else [_rotor(channel)]
        self.delay_s = _value(delay_s, "delay_s", 0.0, 5.0)
        self.reset()

    def reset(self) -> None:
        self._hist: list[np.ndarray] = []
        self._t: list[float] = []

    def input_stage(self, u: np.ndarray, t: float) -> np.ndarray:
        u = np.array(u, dtype=float)
        self._hist.append(u)
        self._t.append(t)
        k = len(self._hist) - 1
        dt = (self._t[-1] - self._t[0]) / k if k else 1.0
        lag = np.rint(np.asarray(self.delay_s) / dt).astype(int) if k else np.zeros(np.shape(self.delay_s), int)
        src = np.maximum(k - lag, 0)  # before the record: its first command
        out = u.copy()
        if np.ndim(src) == 0:
            out[..., self.cols] = self._hist[int(src)][..., self.cols]
        else:  # one delay per batch member: u is (B, 2)
            stack = np.stack(self._hist[int(src.min()):])  # (K, B, 2)
            rows = stack[src - int(src.min()), np.arange(u.shape[0])]
            out[:, self.cols] = rows[:, self.cols]
        return out

    def input_series(self, u: np.ndarray, t: np.ndarray) -> np.ndarray:
        n = u.shape[1]
        dt = (t[-1] - t[0]) / (n - 1) if n > 1 else 1.0
        lag = np.reshape(np.rint(np.asarray(self.delay_s) / dt).astype(int), (-1, 1))
        b = max(lag.shape[0], u.shape[0])
        out = np.array(np.broadcast_to(u, (b, *u.shape[1:])), dtype=float)
        src = np.maximum(np.arange(n)[None, :] - lag, 0)  # before the record: its first command
        src = np.broadcast_to(src, (b, n))
        rows = np.arange(b)[:, None]
        for c in self.cols:
            out[:, :, c] = out[rows, src, c]
        return out

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel, "delay_s": _out(self.delay_s)}


@register_effect
class YawCable(Effect):
    """The cable twists and pulls yaw back to ``rest_rad`` with ``stiffness_nm_per_rad``."""

    name = "yaw_cable"
    CHANNELS = ("yaw",)
    PARAMETERS = _specs(stiffness_nm_per_rad=ParameterSpec("N m/rad", (0.0, 2.0), _grid(np.geomspace(0.005, 0.3, 8)), 0.0, 0.005),
                        rest_rad=ParameterSpec("rad", (-10.0, 10.0), _grid(np.linspace(-1.0, 1.0, 5))))

    def __init__(self, stiffness_nm_per_rad: Any, rest_rad: Any = 0.0) -> None:
        self.stiffness_nm_per_rad = _value(stiffness_nm_per_rad, "stiffness_nm_per_rad", 0.0, 10.0)
        self.rest_rad = _value(rest_rad, "rest_rad", -100.0, 100.0)

    def extra_torques(self, psi, dpsi, phi, dphi, t, sign, tau1=0.0, tau2=0.0):
        return 0.0, -self.stiffness_nm_per_rad * (phi - self.rest_rad)

    def parameters(self) -> dict[str, Any]:
        return {"stiffness_nm_per_rad": _out(self.stiffness_nm_per_rad), "rest_rad": _out(self.rest_rad)}

    def kernel_terms(self) -> dict[str, Any]:
        k = np.asarray(self.stiffness_nm_per_rad)
        return {"cable_stiffness": k, "cable_stiffness_rest": k * np.asarray(self.rest_rad)}


@register_effect
class YawStopper(Effect):
    """Mechanical stops at +-``limit_rad`` of yaw: a stiff spring with damping beyond them."""

    name = "yaw_stopper"
    CHANNELS = ("yaw",)
    PARAMETERS = _specs(limit_rad=ParameterSpec("rad", (0.01, 2 * np.pi), _grid(np.linspace(0.5, 1.05, 12)), grid_scale="yaw_span"))

    def __init__(self, limit_rad: Any, stiffness_nm_per_rad: float = 20.0, damping_nms_per_rad: float = 0.5) -> None:
        self.limit_rad = _value(limit_rad, "limit_rad", 0.0, 100.0)
        self.stiffness_nm_per_rad = float(_value(stiffness_nm_per_rad, "stiffness_nm_per_rad", 0.0, 1e4))
        self.damping_nms_per_rad = float(_value(damping_nms_per_rad, "damping_nms_per_rad", 0.0, 1e3))

    def extra_torques(self, psi, dpsi, phi, dphi, t, sign, tau1=0.0, tau2=0.0):
        if _is_scalar(phi):
            lim = self.limit_rad
            excess = phi - lim if phi > lim else (phi + lim if phi < -lim else 0.0)
            return 0.0, (-self.stiffness_nm_per_rad * excess - self.damping_nms_per_rad * dphi) if excess else 0.0
        excess = phi - np.clip(phi, -self.limit_rad, self.limit_rad)
        return 0.0, np.where(excess != 0.0, -self.stiffness_nm_per_rad * excess - self.damping_nms_per_rad * dphi, 0.0)

    def parameters(self) -> dict[str, Any]:
        return {"limit_rad": _out(self.limit_rad), "stiffness_nm_per_rad": self.stiffness_nm_per_rad,
                "damping_nms_per_rad": self.damping_nms_per_rad}

    def kernel_terms(self) -> dict[str, Any]:
        return {"stop_limit": self.limit_rad, "stop_stiffness": self.stiffness_nm_per_rad, "stop_damping": self.damping_nms_per_rad}


@register_effect
class ThrustDrift(Effect):
    """A rotor's torque drifts in time (heating): factor ``1 + drift_per_min * t / 60``, linear; with
    ``saturation_per_min`` k > 0 it saturates, ``1 + drift_per_min / k * (1 - exp(-k t / 60))`` (a motor warming
    up to its running temperature: the same slope at the start, a time constant of 60 / k s)."""

    name = "thrust_drift"
    CHANNELS = ("main", "tail")
    PARAMETERS = _specs(drift_per_min=ParameterSpec("1/min", (-0.5, 0.5), _grid(np.linspace(-0.3, -0.03, 6), np.linspace(0.03, 0.3, 6)),
                                                 0.0, 0.02))

    def __init__(self, channel: str, drift_per_min: Any, time_offset_s: Any = 0.0, saturation_per_min: Any = 0.0) -> None:
        self.channel, self.i = channel, _rotor(channel)
        self.drift_per_min = _value(drift_per_min, "drift_per_min", -0.5, 0.5)
        # plant time of the simulation's t = 0 (a window of a longer record starts later), s
        self.time_offset_s = _value(time_offset_s, "time_offset_s", 0.0, 1e7)
        self.saturation_per_min = _value(saturation_per_min, "saturation_per_min", 0.0, 60.0)

    def _drift_time(self, s: Any) -> Any:
        """Plant time ``s`` (s) as the drift sees it: ``s`` for a linear drift, ``(1 - exp(-k s)) / k`` (k in 1/s)
        for one that saturates."""
        k = np.asarray(self.saturation_per_min, dtype=float) / 60.0
        if not np.any(k > 0):
            return s
        out = np.where(k > 0, -np.expm1(-k * s) / np.where(k > 0, k, 1.0), s)
        return float(out) if np.ndim(out) == 0 else out

    def rotor_gains(self, tau1: Any, tau2: Any, t: float) -> tuple[Any, Any]:
        g = 1.0 + self.drift_per_min * self._drift_time(t + self.time_offset_s) / 60.0
        g = max(g, 0.05) if _is_scalar(g) else np.maximum(g, 0.05)
        return (g, 1.0) if self.i == 0 else (1.0, g)

    def parameters(self) -> dict[str, Any]:
        out = {"channel": self.channel, "drift_per_min": _out(self.drift_per_min)}
        if np.any(np.asarray(self.time_offset_s) != 0):
            out["time_offset_s"] = _out(self.time_offset_s)
        if np.any(np.asarray(self.saturation_per_min) != 0):
            out["saturation_per_min"] = _out(self.saturation_per_min)
        return out

    def change_over(self, duration_s: float) -> Any:
        """The factor's change over the first ``duration_s`` seconds (a fraction: -0.1 is 10 % less thrust)."""
        return self.drift_per_min * self._drift_time(float(duration_s)) / 60.0

    def kernel_terms(self) -> dict[str, Any]:
        return {f"drift_{self.channel}": np.asarray(self.drift_per_min) / 60.0, f"drift_offset_{self.channel}": self.time_offset_s,
                f"drift_saturation_{self.channel}": np.asarray(self.saturation_per_min) / 60.0}


class SaturatingThrustDrift(ThrustDrift):
    """:class:`ThrustDrift` with its saturation fitted too (not in the registry: a parameter file names
    ``thrust_drift`` with ``saturation_per_min``). The diagnosis tries it where a linear drift sits beside its rotor's
    thrust gain: a drift that saturates is a line and a constant over a record."""

    PARAMETERS = _specs(drift_per_min=ThrustDrift.PARAMETERS["drift_per_min"],
                        # no neutral: at 0 it is the linear drift, not no effect
                        saturation_per_min=ParameterSpec("1/min", (0.0, 6.0), (0.1, 0.3, 0.6, 1.2, 2.4)))


@register_effect
class SensorOffset(Effect):
    """An angle sensor (``pitch`` or ``yaw``) reads ``offset_rad`` more than the true angle."""

    name = "sensor_offset"
    CHANNELS = ("pitch", "yaw")
    PARAMETERS = _specs(offset_rad=ParameterSpec("rad", (-1.0, 1.0), _grid(np.linspace(-0.25, -0.02, 6), np.linspace(0.02, 0.25, 6)),
                                              0.0, 0.01))

    def __init__(self, channel: str, offset_rad: Any) -> None:
        if channel not in ("pitch", "yaw"):
            raise ValueError(f"channel must be 'pitch' or 'yaw', got {channel!r}")
        self.channel = channel
        self.offset_rad = _value(offset_rad, "offset_rad", -3.2, 3.2)

    def output_stage(self, pitch: Any, yaw: Any) -> tuple[Any, Any]:
        off = self.offset_rad
        if np.ndim(off) == 1 and np.ndim(pitch) == 2:  # one offset per experiment of a batch (B, N + 1)
            off = np.asarray(off)[:, None]
        return (pitch + off, yaw) if self.channel == "pitch" else (pitch, yaw + off)

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel, "offset_rad": _out(self.offset_rad)}


@register_effect
class CrossCoupling(Effect):
    """The main rotor's reaction torque on yaw is ``gain`` times the model's."""

    name = "cross_coupling"
    CHANNELS = ("yaw",)
    PARAMETERS = _specs(gain=ParameterSpec("-", (0.0, 5.0), _grid(np.linspace(0.2, 0.85, 6), np.linspace(1.15, 2.5, 6)), 1.0, 0.1))

    def __init__(self, gain: Any) -> None:
        self.gain = _value(gain, "gain", 0.0, 10.0)

    def cross_gain(self) -> Any:
        return self.gain

    def parameters(self) -> dict[str, Any]:
        return {"gain": _out(self.gain)}


def validate_effects(spec: Mapping[str, Any]) -> None:
    """Raise :class:`ParameterFileError` when an ``effects`` mapping cannot be built."""
    build_effects(spec)
