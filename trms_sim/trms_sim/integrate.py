"""Fixed-step simulation of the TRMS: classical RK4 with sub-steps under a zero-order-held input.

The input sample ``u[k]`` (V) is held on ``[t_k, t_k + dt)``; each sample period is split into
``substeps`` RK4 steps. :func:`simulate` runs one experiment with plain floats (fast in CPython
for a single run); :func:`simulate_batch` advances many parameter sets and/or input sequences
together as NumPy arrays (offline tuning, diagnosis).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .effects import Effect
from .errors import SimulationInputError
from .model import N_STATES, PITCH, YAW, clip_voltage, coefficients, cross_gain, make_derivative, param_values
from .params import ModelParams

__all__ = ["Trajectory", "BatchTrajectory", "advance", "advance_batch", "simulate", "simulate_batch"]


@dataclass(frozen=True)
class Trajectory:
    """One simulated experiment.

    Attributes
    ----------
    t : (N+1,) sample times, s
    x : (N+1, 7) true states at the sample times (see :data:`trms_sim.model.STATE_NAMES`)
    u : (N, 2) voltages the rotors saw on each period (after clipping and input effects), V
    y : (N+1, 2) measured pitch and yaw (after output effects), rad
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray

    @property
    def pitch(self) -> np.ndarray:
        """Measured pitch, rad."""
        return self.y[:, 0]

    @property
    def yaw(self) -> np.ndarray:
        """Measured yaw, rad."""
        return self.y[:, 1]


@dataclass(frozen=True)
class BatchTrajectory:
    """Many experiments of equal length: ``x`` is (B, N+1, 7), ``u`` (B, N, 2), ``y`` (B, N+1, 2)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return self.x.shape[0]

    def __getitem__(self, i: int) -> Trajectory:
        return Trajectory(self.t, self.x[i], self.u[i], self.y[i])


def advance(f, x: Sequence[float], u1: float, u2: float, t: float, dt: float, substeps: int) -> list[float]:
    """Advance a scalar state over one sample period dt (s) with ``substeps`` RK4 steps."""
    h = dt / substeps
    hh, h6 = 0.5 * h, h / 6.0
    xs = list(x)
    for s in range(substeps):
        ts = t + s * h
        k1 = f(ts, *xs, u1, u2)
        k2 = f(ts + hh, *[a + hh * b for a, b in zip(xs, k1)], u1, u2)
        k3 = f(ts + hh, *[a + hh * b for a, b in zip(xs, k2)], u1, u2)
        k4 = f(ts + h, *[a + h * b for a, b in zip(xs, k3)], u1, u2)
        xs = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(xs, k1, k2, k3, k4)]
    return xs


def advance_batch(f, X: np.ndarray, u1: np.ndarray, u2: np.ndarray, t: float, dt: float, substeps: int) -> np.ndarray:
    """Advance states ``X`` of shape (7, B) over one sample period with ``substeps`` RK4 steps."""
    h = dt / substeps
    hh, h6 = 0.5 * h, h / 6.0
    for s in range(substeps):
        ts = t + s * h
        k1 = np.array(f(ts, *X, u1, u2))
        k2 = np.array(f(ts + hh, *(X + hh * k1), u1, u2))
        k3 = np.array(f(ts + hh, *(X + hh * k2), u1, u2))
        k4 = np.array(f(ts + h, *(X + h * k3), u1, u2))
        X = X + h6 * (k1 + 2.0 * (k2 + k3) + k4)
    return X


def _initial_state(x0: Any, lock_pitch: bool, lock_yaw: bool, batch: int | None) -> np.ndarray:
    shape = (N_STATES,) if batch is None else (batch, N_STATES)
    if x0 is None:
        x = np.zeros(shape)
    else:
        x = np.array(x0, dtype=float)
        if x.shape[-1] == 4:  # [pitch, pitch_rate, yaw, yaw_rate], rotors at rest
            x = np.concatenate([x, np.zeros((*x.shape[:-1], 3))], axis=-1)
        if x.shape[-1] != N_STATES:
            raise SimulationInputError(f"x0 must have 4 or 7 values per experiment, got shape {x.shape}")
        x = np.broadcast_to(x, shape).copy()
    if not np.all(np.isfinite(x)):
        raise SimulationInputError("x0 contains NaN or infinite values")
    if lock_pitch:
        x[..., 1] = 0.0
    if lock_yaw:
        x[..., 3] = 0.0
    return x


def _check_dt(dt: float, substeps: int) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise SimulationInputError(f"dt must be a positive number of seconds, got {dt!r}")
    if int(substeps) != substeps or substeps < 1:
        raise SimulationInputError(f"substeps must be a positive integer, got {substeps!r}")


def _output_stage(effects: Sequence[Effect], x: np.ndarray) -> np.ndarray:
    pitch, yaw = x[..., PITCH], x[..., YAW]
    for e in effects:
        pitch, yaw = e.output_stage(pitch, yaw)
    return np.stack([pitch, yaw], axis=-1)


def _input_effects(effects: Sequence[Effect]) -> list[Effect]:
    active = [e for e in effects if type(e).input_stage is not Effect.input_stage]
    for e in active:
        e.reset()
    return active


def simulate(
    u: Any,
    dt: float = 0.01,
    *,
    params: ModelParams | Mapping[str, float] | None = None,
    x0: Any = None,
    substeps: int = 1,
    effects: Sequence[Effect] = (),
    lock_pitch: bool = False,
    lock_yaw: bool = False,
    t0: float = 0.0,
) -> Trajectory:
    """Simulate one experiment.

    Parameters
    ----------
    u : array (N, 2)
        Main and tail voltage of each sample period, V; clipped to [-2.5, 2.5] V. NaN is refused.
    dt : float
        Sample period, s (the thesis's Ts = 0.01 s).
    x0 : array (4,) or (7,), optional
        Initial state; 4 values are [pitch, pitch_rate, yaw, yaw_rate] with rotors at rest.
    substeps : int
        RK4 steps per sample period.

    Examples
    --------
    >>> import numpy as np
    >>> tr = simulate(np.tile([1.0, 0.0], (6000, 1)), 0.01, lock_yaw=True)
    >>> round(float(tr.pitch[-1]), 2)
    0.38
    """
    _check_dt(dt, substeps)
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != 2:
        raise SimulationInputError(f"u must have shape (N, 2) [u_main, u_tail] in V, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise SimulationInputError(f"u contains NaN or infinite values at sample {int(np.argmax(~np.isfinite(u).all(1)))}")
    f = make_derivative(params, effects=effects, lock_pitch=lock_pitch, lock_yaw=lock_yaw)
    n = u.shape[0]
    u = clip_voltage(u)
    in_fx = _input_effects(effects)
    if in_fx:
        values = param_values(params)
        for e in in_fx:
            e.bind(values, dt)
    xs = _initial_state(x0, lock_pitch, lock_yaw, None).tolist()
    rows = [xs]
    applied = u.copy() if in_fx else u
    for k in range(n):
        t = t0 + k * dt
        uk = u[k]
        if in_fx:
            for e in in_fx:
                uk = e.input_stage(uk, t)
            applied[k] = uk
        xs = advance(f, xs, float(uk[0]), float(uk[1]), t, dt, substeps)
        rows.append(xs)
    x = np.array(rows)
    return Trajectory(t0 + dt * np.arange(n + 1), x, applied, _output_stage(effects, x))


def simulate_batch(
    u: Any,
    dt: float = 0.01,
    *,
    params: ModelParams | Sequence[ModelParams] | Mapping[str, Any] | None = None,
    x0: Any = None,
    substeps: int = 1,
    effects: Sequence[Effect] = (),
    lock_pitch: bool = False,
    lock_yaw: bool = False,
    t0: float = 0.0,
    batch: int | None = None,
    backend: str = "auto",
) -> BatchTrajectory:
    """Simulate B experiments together as arrays.

    ``u`` is (N, 2), shared by every experiment, or (B, N, 2); ``params`` is one set, a sequence of
    B sets, or a mapping of arrays (B,); ``x0`` is (7,)/(4,) or (B, 7)/(B, 4); an effect's parameter
    may be an array (B,). B is taken from
    whichever argument has it (or ``batch``), and every argument must agree on it. Each experiment's
    result equals :func:`simulate` with the same arguments to rounding.

    ``backend`` is ``"numba"`` (compiled kernel, nominal model only), ``"numpy"`` (array
    operations, any effects) or ``"auto"`` (Numba when there are no effects and it is installed).
    """
    if backend not in ("auto", "numba", "numpy"):
        raise SimulationInputError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    _check_dt(dt, substeps)
    u = np.asarray(u, dtype=float)
    if u.ndim not in (2, 3) or u.shape[-1] != 2:
        raise SimulationInputError(f"u must have shape (N, 2) or (B, N, 2) in V, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise SimulationInputError("u contains NaN or infinite values")
    sizes = {batch} if batch is not None else set()
    if u.ndim == 3:
        sizes.add(u.shape[0])
    if isinstance(params, Mapping):
        sizes.update(np.size(v) for v in params.values() if np.ndim(v))
    elif params is not None and not isinstance(params, ModelParams):
        params = list(params)
        sizes.add(len(params))
    if x0 is not None and np.ndim(x0) == 2:
        sizes.add(np.shape(x0)[0])
    for e in effects:  # an effect's parameter may be an array, one value per experiment
        sizes.update(len(v) for v in e.parameters().values() if isinstance(v, list))
    if len(sizes) > 1:
        raise SimulationInputError(f"batch sizes disagree between u, params and x0: {sorted(sizes)}")
    b = sizes.pop() if sizes else 1
    if isinstance(params, ModelParams) or params is None:
        params = [params] * b if params is not None else None
    u = clip_voltage(np.broadcast_to(u, (b, *u.shape[-2:])) if u.ndim == 2 else u)
    n = u.shape[1]
    X0 = _initial_state(x0, lock_pitch, lock_yaw, b)
    in_fx = [e for e in effects if type(e).input_stage is not Effect.input_stage]
    applied = u
    values = param_values(params) if in_fx else {}
    for e in in_fx:  # the input stages over the whole record, before the integration
        e.bind(values, dt)
        applied = e.input_series(np.broadcast_to(applied, (b, n, 2)), t0 + dt * np.arange(n))
    if in_fx:
        applied = np.ascontiguousarray(np.broadcast_to(applied, (b, n, 2)))
    from . import fastpath  # here, not at import: Numba takes a fifth of a second to import, and a node process
    # that never runs a batch (the simulator node, the bridge) need not pay it

    table = fastpath.effect_table(effects, b) if effects else None
    use_numba = backend == "numba" or (backend == "auto" and (not effects or table is not None) and fastpath.available())
    if use_numba:
        if effects and table is None:
            names = ", ".join(repr(e.name) for e in effects if e.kernel_terms() is None) or "two effects on one term"
            raise SimulationInputError(f"the numba backend runs the nominal model only, with the effects that give their kernel "
                                       f"terms (not {names}); use backend='numpy'")
        c = coefficients(params, lock_pitch=lock_pitch, lock_yaw=lock_yaw, cross_gain=cross_gain(effects))
        C = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (b,)) for v in c], axis=1)
        if table is None or not np.any(table != fastpath.NEUTRAL_ROW):
            x = fastpath.batch_nominal(X0, applied, C, dt, substeps)
        else:
            x = fastpath.batch_effects(X0, applied, C, table, dt, t0, substeps)
        return BatchTrajectory(t0 + dt * np.arange(n + 1), x, applied, _output_stage(effects, x))
    f = make_derivative(params, effects=effects, lock_pitch=lock_pitch, lock_yaw=lock_yaw, vectorised=True)
    X = X0.T.copy()  # (7, B)
    out = np.empty((n + 1, N_STATES, b))
    out[0] = X
    uT = np.ascontiguousarray(applied.transpose(1, 2, 0))  # (N, 2, B)
    for k in range(n):
        X = advance_batch(f, X, uT[k, 0], uT[k, 1], t0 + k * dt, dt, substeps)
        out[k + 1] = X
    x = out.transpose(2, 0, 1)
    return BatchTrajectory(t0 + dt * np.arange(n + 1), x, applied, _output_stage(effects, x))
