"""The windowed simulation of a record: windows re-initialised from the measured state.

The record is cut into windows of ``window_s``; each window is simulated from the measured pitch,
yaw and their rates (the record's rate columns, or a Savitzky-Golay derivative: the pitch's where its column
is late, :data:`RATE_FROM_ANGLE_IF_LATE`), with the rotor
states given by the rotor dynamics (linear in the input the rotors see) integrated exactly over the
whole record. A single open-loop replay of a long record is meaningless (yaw integrates, pitch is
lightly damped); windows keep every stretch informative and make the windows the independent units
of the statistics.

With ``fit_rates`` (an experiment, not the default: ``diagnose(..., fit_initial_rates=True)``, measured
in docs/validation.md: better held out, worse on the development seeds) each window's initial rates are
estimated too, as MATLAB's ``compare`` estimates initial conditions: the measured rate (a rig's filtered
differences, or the encoder's derivative) is noisier than the angle it starts, and its error is a whole
window's error (truth-plant seed 175: the true parameters leave 27 times the noise's cost in pitch from the
measured rates, 2 times with them fitted). Each simulated window is moved by its least-squares step in its
two initial rates, linearised once per record (``rate_sensitivity``: how each window's outputs move with its
initial pitch and yaw rates at the record's parameters). The angles stay as measured: a step in an initial
angle also fits a sensor offset or a friction.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import signal

from trms_identification.datasets import Dataset
from trms_sim import fastpath, simulate_batch
from trms_sim.effects import Effect, SensorOffset, ThrustDrift
from trms_sim.errors import SimulationInputError
from trms_sim.model import clip_voltage, coefficients, cross_gain
from trms_sim.params import ModelParams

__all__ = ["OUTPUTS", "RATE_FROM_ANGLE_IF_LATE", "RATE_LAG_S", "ROTOR_KEYS", "Windows", "angle_rate", "rate_lag_s", "zoh", "fits",
           "rms", "noise_ratios", "gain", "explainable", "ABOVE_NOISE_MIN", "distinct_inputs", "repeat_effect"]

OUTPUTS = ("pitch", "yaw")
#: The outputs whose windows start from their angle's derivative (a local parabola's slope over 21 samples: centred,
#: no lag) where the record's rate column lags it by more than :data:`RATE_LAG_S` (:func:`rate_lag_s`); elsewhere, and
#: for the other outputs always, from the rate column where there is one. A rig's rate is often filtered differences
#: (the truth plant's: a 20 ms first-order filter, 22-31 ms late), and the lightly damped pitch carries its initial
#: rate's error through a whole window as a swing, which a friction or a thrust factor then takes up (truth-plant
#: seed 389, a clean closed-loop record at 1 mrad: a pitch friction x 0.71 named from the rig's rate, nothing from
#: the angle's). The real rig's rates are not late (0.8-1.0 ms early) and stay its start. The yaw's windows are off
#: from a late column too (the test's rig: 29 times the noise's cost at the true parameters, 3 from the angle), but
#: both rates from the angles did worse on the development seeds (52/60 against 53: yaw groups named falsely on
#: seeds 42, 59), so the yaw keeps its column until its thresholds are set again on the angle's rate
#: (docs/validation.md).
RATE_FROM_ANGLE_IF_LATE = ("pitch",)
#: A rate column later than this (s) behind its angle's derivative is late (:data:`RATE_FROM_ANGLE_IF_LATE`).
RATE_LAG_S = 0.01
#: The step (rad/s) of the initial rates by which their sensitivities are taken (finite differences).
RATE_STEP = 0.01
#: Added to the normal equations of a window's initial-rate fit (normalised units): keeps a locked axis's fit
#: (a rate held at zero: no sensitivity) at zero; four orders below the smallest diagonal met (3e-3, yaw).
RATE_RIDGE = 1e-6
#: The parameters of the rotor and cross-reaction filters (the rotor states depend on these only).
ROTOR_KEYS = ("k1", "T11", "T10", "k2", "T21", "T20", "Tp")


def angle_rate(ds: Dataset, i: int) -> np.ndarray:
    """Output i's rate (rad/s) from its angle: a local parabola's slope over 21 samples (centred: no lag)."""
    return signal.savgol_filter(ds.y[:, i], 21, 2, deriv=1, delta=ds.dt)


def rate_lag_s(ds: Dataset, i: int, max_lag_s: float = 0.05, angle: np.ndarray | None = None) -> float:
    """How late (s, negative: early) output i's rate column is behind its angle's derivative (``angle``: that
    derivative where it has been taken, :func:`angle_rate`): the lag of their cross-correlation's peak within
    +-``max_lag_s``, refined between samples by a parabola."""
    a = angle_rate(ds, i) if angle is None else angle
    c = np.asarray(ds.extras[f"{OUTPUTS[i]}_rate"], float)
    a, c = a - a.mean(), c - c.mean()
    k_max, n = max(2, round(max_lag_s / ds.dt)), a.size
    r = np.array([np.dot(a[:n - k], c[k:]) if k >= 0 else np.dot(a[-k:], c[:n + k]) for k in range(-k_max, k_max + 1)])
    j = int(np.argmax(r))
    frac = 0.0
    if 0 < j < r.size - 1 and (den := r[j - 1] - 2.0 * r[j] + r[j + 1]) != 0.0:
        frac = 0.5 * (r[j - 1] - r[j + 1]) / den
    return float((j - k_max + frac) * ds.dt)


class Windows:
    """The windowed simulation of one dataset at one parameter set (see the module docstring)."""

    def __init__(self, ds: Dataset, params: ModelParams, window_s: float, lock_pitch: bool, lock_yaw: bool,
                 starts: np.ndarray | None = None, length: int | None = None,
                 schedule: dict[str, np.ndarray] | None = None, fit_rates: bool = False) -> None:
        self.ds, self.params, self.lock_pitch, self.lock_yaw = ds, params, lock_pitch, lock_yaw
        self.L = max(10, round(window_s / ds.dt)) if length is None else int(length)
        n = ds.t.size
        # the rotor states at the record's start are unknown (taken as the steady state of its first
        # voltages): leave out three of the slowest rotor/filter time constants
        burn = round(min(3.0 * max(params.T11 / params.T10, params.T21 / params.T20, params.Tp), 10.0) / ds.dt)
        if np.ptp(ds.u[:burn + 1], axis=0).max() == 0.0 and np.ptp(ds.y[:burn + 1], axis=0).max() < 0.01:
            burn = 0  # a record that starts with the rig held at rest: its rotor states are known
        self.starts = np.arange(burn, n - self.L - 1, self.L) if starts is None else np.asarray(starts)
        self.u = clip_voltage(ds.u)
        rate = {}
        self.rate_source: dict[str, str] = {}  # per output: "column" (the record's rate) or "angle" (its derivative)
        for i, name in enumerate(OUTPUTS):
            col = f"{name}_rate"
            column = col in ds.extras and np.all(np.isfinite(ds.extras[col]))
            angle = None  # the angle's derivative, taken once where the column's lag is measured
            if column and name in RATE_FROM_ANGLE_IF_LATE and n > 21:
                angle = angle_rate(ds, i)
                column = not rate_lag_s(ds, i, angle=angle) > RATE_LAG_S
            if column:  # the rig's rate, smoothed by a local line
                rate[name] = signal.savgol_filter(ds.extras[col], 11, 1)
            else:  # from the angle: a local parabola's slope
                rate[name] = angle_rate(ds, i) if angle is None else angle
            self.rate_source[name] = "column" if column else "angle"
        self.rate = rate
        idx = self.starts[:, None] + np.arange(self.L)[None, :]
        self.y_win = ds.y[idx]  # (W, L, 2)
        ref = self.y_win[:, :1, :]
        self.energy = np.sum((self.y_win - ref) ** 2, axis=(0, 1)) + 1e-12  # per output, for normalisation
        self.idx = idx
        # what depends on the record and the windows alone, shared with every Windows derived by at() and
        # with_schedule(): the rotor states per rotor parameter set, the measured windows per selection, the fits
        self._rotor_cache: dict[tuple[float, ...], np.ndarray] = {}
        self._measured: dict[tuple[str, tuple[int, ...], bytes], np.ndarray] = {}
        self.fits: dict[str, Any] = {}  # fitting.py's results by kind and inputs (fitting.Remembered)
        self._set_schedule(schedule)
        self.rate_sensitivity: np.ndarray | None = None  # (W, L, 2, 2): None while it is taken, or with fit_rates off
        self._rate_fit: dict[tuple[str, tuple[int, ...], bytes], tuple[np.ndarray, np.ndarray]] = {}
        if fit_rates:
            self.rate_sensitivity = self._rate_sensitivities()

    def _rate_sensitivities(self) -> np.ndarray:
        """(W, L, 2, 2) how each window's pitch and yaw (rad) move with its initial pitch and yaw rates (rad/s):
        finite differences at this record's parameters and schedule, with no effect."""
        every = np.arange(self.starts.size)
        y0 = self.simulate([], 1, every)[0]
        out = np.zeros((*y0.shape, 2))
        measured = self.rate
        for a, name in enumerate(OUTPUTS):
            self.rate = {**measured, name: measured[name] + RATE_STEP}
            try:
                out[..., a] = (self.simulate([], 1, every)[0] - y0) / RATE_STEP
            finally:
                self.rate = measured
        return out

    def _rates_fitted(self, y: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """``y`` (P, Wsel, L, 2) moved by each window's least-squares step in its initial rates (see the module)."""
        if self.rate_sensitivity is None:
            return y

        def fit() -> tuple[np.ndarray, np.ndarray]:
            sens = self.rate_sensitivity[windows]  # (Wsel, L, 2 outputs, 2 rates)
            scaled = sens / self.energy[None, None, :, None]
            normal = np.einsum("wloa,wlob->wab", sens, scaled) + RATE_RIDGE * np.eye(2)
            return sens, np.einsum("wab,wlob->walo", np.linalg.inv(normal), scaled)

        sens, gain = _per_selection(self._rate_fit, windows, fit)  # gain (Wsel, 2 rates, L, 2 outputs): a window's
        # step in its rates per unit of error
        e = self.measured(windows)[None] - y
        step = np.einsum("walo,pwlo->pwa", gain, e)
        return y + np.einsum("wloa,pwa->pwlo", sens, step)

    def _set_schedule(self, schedule: dict[str, np.ndarray] | None) -> None:
        # a rig changed within the record: factors (W,) per window on parameters of the equations (not the rotors')
        self.schedule = {k: np.asarray(v, float) for k, v in (schedule or {}).items()}
        for k, v in self.schedule.items():
            if k in ROTOR_KEYS or k not in self.params.as_dict() or v.shape != self.starts.shape:
                raise ValueError(f"schedule: {k!r} must be a parameter of the equations with one factor per window "
                                 f"({self.starts.size}), not {v.shape}")

    def _derived(self, params: ModelParams, schedule: dict[str, np.ndarray] | None) -> Windows:
        """The same windows of the same record at ``params`` and ``schedule``: the record's windows, rates and
        caches shared, not computed again."""
        new = object.__new__(Windows)
        new.__dict__.update(self.__dict__)
        new.params = params
        new._set_schedule(schedule)
        return new

    def at(self, params: ModelParams) -> Windows:
        """The same windows of the same record at other parameters."""
        return self._derived(params, self.schedule)

    def with_schedule(self, schedule: dict[str, np.ndarray] | None) -> Windows:
        """The same windows of the same record at the same parameters, moved per window by ``schedule``."""
        return self._derived(self.params, schedule)

    def key(self) -> tuple:
        """What distinguishes this simulation from the others derived from the same record (its parameters and
        schedule), exactly: with the other inputs, a key of :attr:`fits`."""
        return (tuple(float(v).hex() for v in self.params.as_dict().values()), tuple((k, v.tobytes()) for k, v in self.schedule.items()))

    def measured(self, windows: np.ndarray) -> np.ndarray:
        """(Wsel, L, 2) the measured pitch and yaw of the windows ``windows`` (read-only, kept per selection)."""
        def take() -> np.ndarray:
            y = self.y_win[windows]
            y.flags.writeable = False
            return y

        return _per_selection(self._measured, windows, take)

    def _rotor_of(self, values: tuple[float, ...]) -> np.ndarray:
        """(N, 3) rotor states of the record's own voltages for the rotor parameters ``values`` (ROTOR_KEYS
        order), computed once per value set: most trial parameter sets leave the rotors alone, and the
        filters run over the whole record."""
        if values not in self._rotor_cache:
            if len(self._rotor_cache) > 64:
                self._rotor_cache.clear()
            self._rotor_cache[values] = self._rotor_rows([values], self.u[None])[0]
        return self._rotor_cache[values]

    def rotor_states(self, u_eff: np.ndarray) -> np.ndarray:
        """(P, N, 3) exact rotor/cross-filter states for inputs (P, N, 2) held per sample, from the steady state of u[0]."""
        own = self.params.as_dict()
        return self._rotor_rows([tuple(own[k] for k in ROTOR_KEYS)] * u_eff.shape[0], u_eff)

    def _rotor_rows(self, rows: list[tuple[float, ...]], u_eff: np.ndarray) -> np.ndarray:
        """(P, N, 3) rotor/cross-filter states of inputs (P, N, 2), member p with the rotor parameters ``rows[p]``
        (ROTOR_KEYS order): each filter the ZOH discretisation of its transfer function, all members filtered in
        one compiled call (:func:`trms_sim.fastpath.lfilter_rows`, the same values as ``scipy.signal.lfilter``)."""
        dt = self.ds.dt
        out = np.empty((*u_eff.shape[:2], 3))
        # column -> per member: the steady-state gain a / b, the ZOH numerator and denominator, the input column
        gains, nums, dens = ([[], [], []] for _ in range(3))
        for k1, T11, T10, k2, T21, T20, Tp in rows:
            for col, (k, T1, T0) in enumerate(((k1, T11, T10), (k2, T21, T20))):
                a, b = k / T1, T0 / T1
                num, den = zoh((a,), (1.0, b), dt)
                gains[col].append(a / b)
                nums[col].append(np.squeeze(num))
                dens[col].append(den)
            # x_cross follows tau_main through 1 / (Tp s + 1): exact for tau_main of the ZOH-driven rotor
            a, b = k1 / T11, T10 / T11
            num, den = zoh((a / Tp,), (1.0, b + 1.0 / Tp, b * (1.0 / Tp)), dt)  # (s + b)(s + 1/Tp), as np.polymul has it
            gains[2].append(a / b)
            nums[2].append(np.squeeze(num))
            dens[2].append(den)
        for col, src in enumerate((0, 1, 0)):  # each from the steady state of the first voltage
            fastpath.lfilter_rows(np.array(nums[col]), np.array(dens[col]), u_eff[:, :, src], np.array(gains[col]), out=out[:, :, col])
        return out

    def simulate(self, effects: list[Effect], p_count: int, windows: np.ndarray,
                 overrides: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Outputs (P, Wsel, L, 2) of the windows ``windows`` for P parameter values carried by ``effects``
        (or by ``overrides``, model parameters (P,) that leave the rotor dynamics alone)."""
        in_fx = [e for e in effects if type(e).input_stage is not Effect.input_stage]
        other = [e for e in effects if type(e).input_stage is Effect.input_stage]
        n = self.ds.t.size
        member = np.arange(p_count)  # member -> its row of u_eff
        if in_fx:  # the voltages the rotors see: one row per distinct set of the input effects' parameters
            distinct, rows_of = distinct_inputs(in_fx, p_count)
            u_eff = self.u[None] if rows_of is not None else np.broadcast_to(self.u, (p_count, n, 2))
            own = self.params.as_dict()
            for e in distinct:  # (a backlash's play after the lag of the model as it stands, not of a trial's overrides)
                e.bind(own, self.ds.dt)
                u_eff = e.input_series(u_eff, self.ds.t)
            member = member if rows_of is None else rows_of
        else:
            u_eff = np.broadcast_to(self.u, (p_count, n, 2))
        rotor_keys = set(ROTOR_KEYS) & set(overrides or {})
        own = self.params.as_dict()
        cols = [np.broadcast_to(np.asarray(overrides[k], float), (p_count,)) if k in rotor_keys else np.full(p_count, own[k])
                for k in ROTOR_KEYS]
        rows = [tuple(float(c[i]) for c in cols) for i in range(p_count)]  # each parameter value's rotor parameters
        if not in_fx:  # the record's voltages: one rotor model per distinct set of rotor parameters
            if len(set(rows)) == 1:
                rotor = np.broadcast_to(self._rotor_of(rows[0]), (p_count, n, 3))
            else:
                rotor = np.stack([self._rotor_of(r) for r in rows])
        elif rotor_keys:  # one rotor model per parameter value
            rotor = self._rotor_rows(rows, u_eff[member])
        else:  # the record's rotor parameters: one rotor model per row of u_eff (member p's: row member[p])
            rotor = self.rotor_states(u_eff)
        rotor_row = member if in_fx and not rotor_keys else np.arange(p_count)
        offsets = np.zeros((p_count, 2))
        for e in other:
            if isinstance(e, SensorOffset):
                offsets[:, 0 if e.channel == "pitch" else 1] += e.offset_rad
        w = windows.size
        s = self.starts[windows]
        x0 = np.empty((p_count, w, 7))
        x0[..., 0] = self.ds.y[s, 0][None, :] - offsets[:, :1]
        x0[..., 1] = self.rate["pitch"][s][None, :]
        x0[..., 2] = self.ds.y[s, 1][None, :] - offsets[:, 1:]
        x0[..., 3] = self.rate["yaw"][s][None, :]
        x0[..., 4:] = rotor[rotor_row[:, None], s[None, :], :]
        batch_fx = [repeat_effect(e, w) for e in other]
        for e in batch_fx:
            if isinstance(e, ThrustDrift):  # its time is the record's, not the window's
                e.time_offset_s = np.tile(self.ds.t[s] - self.ds.t[0], p_count)
        b = p_count * w
        table = fastpath.effect_table(batch_fx, b) if batch_fx else None
        if batch_fx and table is None:  # an effect the compiled kernels do not know: the general batch simulation
            return self._rates_fitted(self._simulate_general(u_eff[member], x0, batch_fx, p_count, windows, overrides), windows)
        x0 = x0.reshape(b, 7)
        if self.lock_pitch:
            x0[:, 1] = 0.0
        if self.lock_yaw:
            x0[:, 3] = 0.0
        if not np.all(np.isfinite(x0)):
            raise SimulationInputError("x0 contains NaN or infinite values")
        values: dict[str, Any] = dict(own)  # floats where every member has the record's value (the same arithmetic)
        for k, v in (overrides or {}).items():
            values[k] = np.broadcast_to(np.asarray(v, float), (p_count,))
        C = self._coefficients(values, other, p_count, windows)
        E = None if table is None or not np.any(table != fastpath.NEUTRAL_ROW) else table
        if in_fx:
            U, row = u_eff, np.repeat(member, w)
        else:
            U, row = self.u[None], np.zeros(b, np.int64)
        y = fastpath.batch_windows(x0, U, row, np.tile(s, p_count), self.L, C, E, self.ds.dt)
        if any(type(e).output_stage is not Effect.output_stage for e in batch_fx):  # a sensor's reading
            pitch, yaw = y[..., 0], y[..., 1]
            for e in batch_fx:
                pitch, yaw = e.output_stage(pitch, yaw)
            y = np.stack([pitch, yaw], axis=-1)
        y = y.reshape(p_count, w, self.L, 2)
        y = y if math.isfinite(y.sum()) else np.where(np.isfinite(y), y, 1e3)  # (a sum: one pass where all is finite)
        return self._rates_fitted(y, windows)

    def _coefficients(self, values: dict[str, np.ndarray], other: list[Effect], p_count: int, windows: np.ndarray) -> np.ndarray:
        """(P * Wsel, coefficients) the equations' coefficients of each member and window: the values (P,) of each
        parameter, times the window's factor where a schedule moves it."""
        gain = cross_gain(other)

        def of(vals: dict[str, np.ndarray]) -> np.ndarray:
            c = coefficients(vals, lock_pitch=self.lock_pitch, lock_yaw=self.lock_yaw, cross_gain=gain)
            out = np.empty((p_count, len(c)))  # (P, K): each coefficient a float for every member, or one value per member
            for j, v in enumerate(c):
                out[:, j] = v
            return out

        w = windows.size
        if not self.schedule:
            return np.repeat(of(values), w, axis=0)
        levels = np.stack([self.schedule[k][windows] for k in self.schedule], axis=1)  # (Wsel, scheduled)
        C = None
        for level in np.unique(levels, axis=0):  # one coefficient set per distinct factor set (before and after)
            c = of({**values, **{k: values[k] * f for k, f in zip(self.schedule, level)}})
            if C is None:
                C = np.empty((p_count, w, c.shape[1]))
            C[:, np.all(levels == level, axis=1), :] = c[:, None, :]
        return C.reshape(p_count * w, -1)

    def _simulate_general(self, u_eff: np.ndarray, x0: np.ndarray, batch_fx: list[Effect], p_count: int, windows: np.ndarray,
                          overrides: dict[str, np.ndarray] | None) -> np.ndarray:
        """:meth:`simulate` by :func:`trms_sim.simulate_batch` on the windows' inputs cut out (any effect)."""
        w = windows.size
        u_win = u_eff[:, self.idx[windows], :]  # (P, W, L, 2)
        params: Any = self.params
        if overrides or self.schedule:
            params = {k: np.full(p_count * w, v) for k, v in self.params.as_dict().items()}
            for k, v in (overrides or {}).items():
                params[k] = np.repeat(np.asarray(v, float), w)
            for k, f in self.schedule.items():
                params[k] = params[k] * np.tile(f[windows], p_count)
        tr = simulate_batch(u_win.reshape(p_count * w, self.L, 2), self.ds.dt, params=params, x0=x0.reshape(p_count * w, 7),
                            effects=batch_fx, lock_pitch=self.lock_pitch, lock_yaw=self.lock_yaw, batch=p_count * w)
        y = tr.y[:, :self.L, :].reshape(p_count, w, self.L, 2)
        return np.where(np.isfinite(y), y, 1e3)

    def costs(self, y: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """(P, Wsel) normalised squared error per window (pitch and yaw weighted by their energy)."""
        e = y - self.measured(windows)[None]
        with np.errstate(over="ignore"):  # a run-away simulation: an infinite cost, no candidate
            return np.sum(e ** 2 / self.energy, axis=(2, 3))

    def noise_cost(self, windows: np.ndarray, noise: dict[str, float]) -> float:
        """The cost white measurement noise of ``noise`` (rad per output) alone gives over ``windows``."""
        return float(self.noise_costs(windows, noise).sum())

    def noise_costs(self, windows: np.ndarray, noise: dict[str, float]) -> np.ndarray:
        """(2,) the cost white measurement noise of ``noise`` (rad per output) alone gives each output over ``windows``."""
        n = windows.size * self.L
        return np.array([n * noise[o] ** 2 / self.energy[i] for i, o in enumerate(OUTPUTS)])

    def output_costs(self, y: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """(P, 2) the normalised squared error of pitch and of yaw over the windows."""
        e = y - self.measured(windows)[None]
        return np.sum(e ** 2 / self.energy, axis=(1, 2))


def _per_selection(cache: dict[tuple[str, tuple[int, ...], bytes], Any], windows: np.ndarray, compute: Callable[[], Any]) -> Any:
    """What ``compute`` gives for the window selection ``windows``, kept in ``cache`` by the selection's exact
    indices (the cache is emptied when it holds more than 16 selections)."""
    w = np.asarray(windows)
    key = (w.dtype.str, w.shape, w.tobytes())
    value = cache.get(key)
    if value is None:
        if len(cache) > 16:
            cache.clear()
        value = cache[key] = compute()
    return value


@functools.lru_cache(maxsize=256)
def zoh(num: tuple[float, ...], den: tuple[float, ...], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of num/den (cached: the rotor models repeat across candidates). The
    rotor models, a constant over a monic first- or second-order denominator with real distinct poles,
    in closed form from the sampled step response (a least-squares fit of a lag asks for a new one at
    every evaluation, and a matrix exponential costs a hundred times more); anything else by
    :func:`scipy.signal.cont2discrete`."""
    if len(num) == 1 and den[0] == 1.0:
        c = num[0]
        if len(den) == 2 and den[1] > 0.0:  # c / (s + b)
            pole = math.exp(-den[1] * dt)
            return np.array([[0.0, c / den[1] * (1.0 - pole)]]), np.array([1.0, -pole])
        if len(den) == 3 and den[2] > 0.0 and den[1] ** 2 - 4.0 * den[2] > 1e-12 * den[1] ** 2:  # c / ((s + b)(s + q)), b != q
            root = math.sqrt(den[1] ** 2 - 4.0 * den[2])
            b, q = (den[1] + root) / 2.0, (den[1] - root) / 2.0
            pb, pq = math.exp(-b * dt), math.exp(-q * dt)
            # step response c/(b q) + B e^(-b t) + C e^(-q t), times (1 - z^-1)
            a0, b0, c0 = c / (b * q), c / (b * (b - q)), c / (q * (q - b))
            n1 = -a0 * (pb + pq) - b0 * (1.0 + pq) - c0 * (1.0 + pb)
            n0 = a0 * pb * pq + b0 * pq + c0 * pb
            return np.array([[0.0, n1, n0]]), np.array([1.0, -(pb + pq), pb * pq])
    n, d, _ = signal.cont2discrete((list(num), list(den)), dt, method="zoh")
    return n, d


def distinct_inputs(effects: list[Effect], p_count: int) -> tuple[list[Effect], np.ndarray | None]:
    """Input effects carrying P members' parameters, as effects carrying each distinct set of them once, and the
    row of each member (P,): members with the same parameters see the same voltages, computed once for them (the
    same values, row by row). Effects whose parameters do not come one per member are returned as they are, with
    no row map (None)."""
    columns: list[np.ndarray] = []
    for e in effects:
        for v in e.parameters().values():
            if isinstance(v, list) and len(v) > 1:
                if len(v) != p_count:  # no row map: every member's voltages as the effects give them
                    return effects, None
                columns.append(np.asarray(v, float))
    if not columns:
        return effects, np.zeros(p_count, np.int64)
    _, first, member = np.unique(np.column_stack(columns), axis=0, return_index=True, return_inverse=True)

    def pick(v: Any) -> Any:
        return np.asarray(v, float)[first] if isinstance(v, list) and len(v) > 1 else v

    return [type(e)(**{k: pick(v) for k, v in e.parameters().items()}) for e in effects], np.asarray(member, np.int64).reshape(-1)


def repeat_effect(e: Effect, w: int) -> Effect:
    """The effect with each array parameter repeated over w windows (P values -> P*w batch members; a term's
    coefficients too)."""
    def rep(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: rep(x) for k, x in v.items()}
        return np.repeat(np.asarray(v, float), w) if isinstance(v, list) else v

    return type(e)(**{k: rep(v) for k, v in e.parameters().items()})


def fits(win: Windows, y: np.ndarray, windows: np.ndarray) -> dict[str, float]:
    """Validation fit (MATLAB compare: 100 (1 - ||y - yhat|| / ||y - mean y||)) per output over the windows."""
    meas = win.measured(windows)
    out = {}
    for i, name in enumerate(OUTPUTS):
        num = np.linalg.norm(meas[..., i] - y[..., i])
        den = np.linalg.norm(meas[..., i] - np.mean(meas[..., i]))
        out[name] = float(100.0 * (1.0 - num / den)) if den > 0 else float("nan")
    return out


def rms(win: Windows, y: np.ndarray, windows: np.ndarray) -> list[float]:
    """RMS error of the simulated ``y`` against the measurement over ``windows``, per output (rad)."""
    meas = win.measured(windows)
    return [float(np.sqrt(np.mean((meas[..., i] - y[..., i]) ** 2))) for i in range(len(OUTPUTS))]


def noise_ratios(win: Windows, y: np.ndarray, windows: np.ndarray, noise: dict[str, float]) -> list[float]:
    """:func:`rms` per output over the data's ``noise`` on it (rad over rad): how far from the noise a model is left."""
    return [r / noise[o] for r, o in zip(rms(win, y, windows), OUTPUTS)]


#: The least share of the error that :func:`gain` counts as above the noise: a gain is at most 1 / 0.6 times its
#: share of the whole error. With a quarter, an account near its noise took a yaw group for a tail delay's remainder
#: (the hidden-cause suite ``noisy`` 152: 5 % of the whole error was 16 % of what was above the noise); a yaw inertia
#: 6 % low beside a main thrust drift needs 1.4 times (truth-plant seed 27).
ABOVE_NOISE_MIN = 0.6


def explainable(total: float, above: float) -> float:
    """What of an error ``total`` a model can still explain: the part ``above`` the noise, counted as at least
    :data:`ABOVE_NOISE_MIN` of the error (the one place of that rule: :func:`gain`, backward elimination)."""
    return max(above, ABOVE_NOISE_MIN * total)


def gain(before: np.ndarray, after: np.ndarray, floor: np.ndarray | None = None) -> float:
    """How much a change lowers the error, from the windows' costs of both outputs (``before``, ``after``: (W, 2)
    or (2,) after summing the windows): the share of the total error it removes. (Taking instead the larger of that
    and one output's share let a change in yaw that moves much pass on a small total: tried on the hidden-cause
    suites, it named an extra tail delay and yaw cable beside a main backlash and missed a pitch parameter.)
    With ``floor`` (2,), the cost the data's noise alone gives each output (:meth:`Windows.noise_costs`), the
    share of the error above the noise, what a model can still explain; that above-noise part counted as at
    least :data:`ABOVE_NOISE_MIN` of the error, so that an account at its noise is not judged by what is chance."""
    b, a = np.asarray(before, float), np.asarray(after, float)
    if b.ndim == 2:
        b, a = b.sum(axis=0), a.sum(axis=0)
    total = float(b.sum())
    if floor is not None:
        total = explainable(total, float(np.sum(b - floor)))
    return float((b.sum() - a.sum()) / max(total, 1e-12))
