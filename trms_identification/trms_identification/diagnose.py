"""Discrepancy diagnosis: where the nominal model departs from measured data, which physical effect
of the vocabulary (shared/spec/trms-model.md) explains it, with what parameters, and how much better
the extended model predicts.

Simulation scheme: *windows re-initialised from the measured state*. The record is cut into windows
of ``window_s`` (5 s); each window is simulated from the measured pitch, yaw and their rates (the
record's rate columns, or a Savitzky-Golay derivative), with the rotor states given by the rotor
dynamics (linear in the input the rotors see) integrated exactly over the whole record. A single
open-loop replay of a long record is meaningless (yaw integrates, pitch is lightly damped); windows
keep every stretch informative and make the windows the independent units of the statistics.

Candidates: every effect of the vocabulary on each channel it can act on, and every physical group of
the spec's parameters that may simply be wrong for a rig (:data:`PARAMETER_GROUPS`: gravity torque,
pitch inertia, pitch friction, gyroscopic term, yaw inertia, yaw friction, the cross reaction's
lead-lag, main and tail rotor lag, main and tail thrust gain), named ``parameter`` with the channel
it belongs to. Both kinds compete in one forward selection on the same data and the same test.

Split: windows alternate between estimation (even) and validation (odd). An effect is fitted on the
estimation windows by grids of its parameters (a grid, then finer grids around the best; every
window of every grid value in one batch simulation); a parameter group by least squares on log
factors (:func:`scipy.optimize.least_squares`, every Jacobian column from one batch simulation),
together with the groups and the effects' continuous parameters already selected. A candidate is
accepted when, on the validation windows, it lowers the normalised squared error in a one-sided
Wilcoxon signed-rank test over windows at level ``alpha`` (the window, not the sample, is the unit:
output-error residuals are correlated within a window, so a sample-level F-test would be invalid), by
at least ``min_gain`` of the error of the model so far, beyond a detection limit (an effect's
parameters beyond :data:`DETECTION_LIMITS`; a group's factors at least 3 % off and off the nominal
values in a window-clustered Wald test). A candidate with a large gain that the validation windows
alone cannot vouch for (an effect met in a few windows: a yaw stop, a rotor reversal) gets a second
fold: fitted on the validation windows, tested on the estimation ones, and the test runs over every
window, each judged by a fit that did not see it. An effect on a rotor whose thrust gain or lag is
already accepted is fitted jointly with that group (its grids with the group at the nominal values,
and again halfway between the nominal and the accepted values, then both by least squares from each
start), so that a group that soaked up the effect (a thrust gain lowered for a dead zone or a drift)
does not hide it. A new group whose fit does not leave the nominal values is probed 5 % on either side
and refitted from a better probe (the windowed cost has kinks finer than the Jacobian's step). An
accepted delay (whole samples: no gradient) gets its grid again when a group joins it.
Accepted candidates are added one at a time (up to
``max_effects`` effects and ``max_groups`` groups), the best first; after each, everything accepted is
refitted together by least squares, so that a grid's resolution is not left for a parameter to soak
up. Backward elimination then takes out whatever the others explain as well (an effect that a
parameter change explains as well is not named, and the other way round), and a same-axis group
replaces an accepted item when it is simpler and as good, or as simple and better; an effect that no
single group replaces is tried against two groups of its axis (a pitch encoder's scale error is a
thrust gain and a lighter beam at once). A replacement must itself pass the test against the model
without what it replaces. When the selected model (everything refitted together on the estimation
windows) leaves the error above 1.5 ``stop_factor`` times the noise, the whole search runs again without
its first choice, and that path is kept when it lowers the validation error significantly and by at
least ``min_gain`` for each term more (greedy selection can take for one term what two explain far
better). At the end everything selected is refitted together on all windows (an
effect refitted to within its detection limit is dropped); 95 % intervals of the parameters come from the
window-clustered (sandwich) covariance of the least-squares fit; a group whose factors are then not
significantly off the nominal values is dropped; groups whose estimates are correlated above 0.9
and are not each significant alone are one finding that says the data cannot tell them apart. The
reported gains are validation-window fits with and without each finding.

The first windows (three of the slowest rotor time constants) are left out, unless the record starts
with the rig held still under constant voltages: the rotor states at the record's start are taken
as the steady state of its first voltages. Forward selection stops when the
validation error of the model so far is within ``stop_factor`` (2) times the data's noise.

A record that changed halfway (a mass put on the beam during the run) is not one model: where every
window from some time on costs the nominal model :data:`CHANGE_COST_RATIO` times more than every window
before it, or less (:func:`change_point`), the diagnosis says so beside its findings.

Verdicts: ``explained`` (at least one effect or group accepted), ``none`` (nothing accepted and the nominal
model's validation error is within ``noise_factor`` times the data's noise), ``unexplained`` (nothing
accepted, error above the noise), ``not_identifiable`` (too few windows, or no rotor excited).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, signal, stats

from trms_identification.datasets import Dataset
from trms_sim import simulate_batch
from trms_sim.effects import (
    Backlash,
    CrossCoupling,
    DeadZone,
    Effect,
    InputDelay,
    SensorOffset,
    ThrustAsymmetry,
    ThrustDrift,
    YawCable,
    YawStopper,
)
from trms_sim.model import clip_voltage
from trms_sim.params import PARAMETER_UNITS, ModelParams, default_params, params_from_mapping

__all__ = ["Candidate", "ParameterGroup", "PARAMETER_GROUPS", "Finding", "Diagnosis", "CALIBRATED", "calibrate", "candidates",
           "parameter_groups", "diagnose", "noise_level", "pure_simulation_rms"]

#: Parameters the grey-box calibration fits. The motor gains k stay (degenerate with b1, b2), and so do
#: the inertias I1, I2: each axis's equation divided by a constant moves the same, so only torques per
#: inertia can be told from motion; the inertias come from the nominal set or a tape measure and a
#: scale (:mod:`trms_sim.first_principles`).
CALIBRATED = ("T11", "T21", "b1", "a1", "Mg", "B1psi", "B2psi", "b2", "a2", "B1phi", "B2phi", "kc", "Kgy")
SIGNED = ("kc",)  # the direction of the cross reaction differs between rigs

OUTPUTS = ("pitch", "yaw")
NOISE_FLOOR_RAD = 1e-4
#: Smallest departure from "no effect" that is taken as an effect (below it a fit only soaks up other errors).
DETECTION_LIMITS = {"threshold_v": (0.0, 0.05), "backward_gain": (1.0, 0.1), "width_v": (0.0, 0.05), "delay_s": (0.0, 0.03),
                    "stiffness_nm_per_rad": (0.0, 0.005), "limit_rad": (None, None), "drift_per_min": (0.0, 0.02),
                    "offset_rad": (0.0, 0.01), "gain": (1.0, 0.1), "rest_rad": (None, None)}
#: Share of the samples inside a dead zone below which its finding says the data shows only its voltage offset.
DEAD_ZONE_MIN_INSIDE = 0.01
DELAY_GRID_S = np.array([0.02, 0.04, 0.06, 0.08, 0.1, 0.13, 0.16, 0.2, 0.25, 0.3, 0.4, 0.5])
UNITS = {"threshold_v": "V", "backward_gain": "-", "width_v": "V", "delay_s": "s", "stiffness_nm_per_rad": "N m/rad",
         "rest_rad": "rad", "limit_rad": "rad", "drift_per_min": "1/min", "offset_rad": "rad", "gain": "-"}


@dataclass(frozen=True)
class Candidate:
    """One effect on one channel, with the grid of each fitted parameter."""

    effect: str
    channel: str
    grids: dict[str, np.ndarray]  # parameter -> coarse grid
    bounds: dict[str, tuple[float, float]]
    build: Any  # dict[str, array] -> Effect

    @property
    def key(self) -> str:
        return f"{self.effect}:{self.channel}"


def _rotor_candidates(ds: Dataset) -> list[Candidate]:
    out = []
    for i, ch in enumerate(("main", "tail")):
        if not np.std(ds.u[:, i]) > 1e-3:
            continue  # an unexcited rotor: nothing about it can be told
        out += [
            Candidate("dead_zone", ch, {"threshold_v": np.linspace(0.03, 0.9, 12)}, {"threshold_v": (0.0, 1.5)},
                      lambda p, ch=ch: DeadZone(ch, p["threshold_v"])),
            Candidate("thrust_asymmetry", ch, {"backward_gain": np.r_[np.linspace(0.3, 0.9, 6), np.linspace(1.1, 2.0, 6)]},
                      {"backward_gain": (0.1, 3.0)}, lambda p, ch=ch: ThrustAsymmetry(ch, p["backward_gain"])),
            Candidate("backlash", ch, {"width_v": np.linspace(0.05, 1.2, 12)}, {"width_v": (0.0, 2.0)},
                      lambda p, ch=ch: Backlash(ch, p["width_v"])),
            Candidate("input_delay", ch, {"delay_s": DELAY_GRID_S}, {"delay_s": (0.0, 1.0)},
                      lambda p, ch=ch: InputDelay(ch, p["delay_s"])),
            Candidate("thrust_drift", ch, {"drift_per_min": np.r_[np.linspace(-0.3, -0.03, 6), np.linspace(0.03, 0.3, 6)]},
                      {"drift_per_min": (-0.5, 0.5)}, lambda p, ch=ch: ThrustDrift(ch, p["drift_per_min"])),
        ]
    return out


def candidates(ds: Dataset) -> list[Candidate]:
    """Every candidate of the vocabulary that the data can speak to."""
    out = _rotor_candidates(ds)
    if np.std(ds.u[:, 0]) > 1e-3 and np.std(ds.u[:, 1]) > 1e-3:
        out.append(Candidate("input_delay", "both", {"delay_s": DELAY_GRID_S}, {"delay_s": (0.0, 1.0)},
                             lambda p: InputDelay("both", p["delay_s"])))
    yaw_span = float(np.max(np.abs(ds.yaw)))
    if 0.05 < yaw_span < 2 * math.pi:  # a yaw that went round has met no stop
        out.append(Candidate("yaw_stopper", "yaw", {"limit_rad": np.linspace(0.5, 1.05, 12) * yaw_span},
                             {"limit_rad": (0.01, 2 * math.pi)}, lambda p: YawStopper(p["limit_rad"])))
    out += [
        Candidate("yaw_cable", "yaw", {"stiffness_nm_per_rad": np.geomspace(0.005, 0.3, 8), "rest_rad": np.linspace(-1.0, 1.0, 5)},
                  {"stiffness_nm_per_rad": (0.0, 2.0), "rest_rad": (-10.0, 10.0)},
                  lambda p: YawCable(p["stiffness_nm_per_rad"], p["rest_rad"])),
        Candidate("sensor_offset", "pitch", {"offset_rad": np.r_[np.linspace(-0.25, -0.02, 6), np.linspace(0.02, 0.25, 6)]},
                  {"offset_rad": (-1.0, 1.0)}, lambda p: SensorOffset("pitch", p["offset_rad"])),
        Candidate("sensor_offset", "yaw", {"offset_rad": np.r_[np.linspace(-0.25, -0.02, 6), np.linspace(0.02, 0.25, 6)]},
                  {"offset_rad": (-1.0, 1.0)}, lambda p: SensorOffset("yaw", p["offset_rad"])),
        Candidate("cross_coupling", "yaw", {"gain": np.r_[np.linspace(0.2, 0.85, 6), np.linspace(1.15, 2.5, 6)]}, {"gain": (0.0, 5.0)},
                  lambda p: CrossCoupling(p["gain"])),
    ]
    return out


@dataclass(frozen=True)
class ParameterGroup:
    """A physical group of the spec's parameters that may be wrong for a rig (a cause named ``parameter``).

    Each entry of ``free`` is one factor, fitted in log space, on the spec parameters it names (the
    thrust gain scales ``a1`` and ``b1`` together)."""

    name: str
    channel: str
    free: tuple[tuple[str, ...], ...]

    @property
    def key(self) -> str:
        return f"parameter:{self.name}"

    @property
    def effect(self) -> str:
        return "parameter"


#: The parameter groups the diagnosis tests as causes. The cross reaction's gain ``kc`` is the
#: vocabulary's ``cross_coupling``; the group here is the shape of its lead-lag filter.
PARAMETER_GROUPS = (
    ParameterGroup("gravity", "pitch", (("Mg",),)),
    ParameterGroup("pitch_inertia", "pitch", (("I1",),)),
    ParameterGroup("pitch_friction", "pitch", (("B1psi",), ("B2psi",))),
    ParameterGroup("gyroscopic", "pitch", (("Kgy",),)),
    ParameterGroup("yaw_inertia", "yaw", (("I2",),)),
    ParameterGroup("yaw_friction", "yaw", (("B1phi",), ("B2phi",))),
    ParameterGroup("cross_reaction", "yaw", (("T0",), ("Tp",))),
    ParameterGroup("main_lag", "main", (("T11",),)),
    ParameterGroup("main_thrust", "main", (("a1", "b1"),)),
    ParameterGroup("tail_lag", "tail", (("T21",),)),
    ParameterGroup("tail_thrust", "tail", (("a2", "b2"),)),
)
#: Smallest factor on a parameter that is taken as a change (log), and the search bounds of a factor (log).
PARAMETER_DETECTION_LOG = math.log(1.03)
PARAMETER_BOUND_LOG = math.log(20.0)
PARAMETER_PROBE_LOG = math.log(1.05)
#: The search runs again without its first choice when the selected model leaves more than this (times
#: ``stop_factor`` times the noise) and more than ``SECOND_PATH_SHARE`` of the nominal model's validation cost.
SECOND_PATH_NOISE = 1.5
SECOND_PATH_SHARE = 0.03
#: The nominal model's error changes at a boundary between windows when every window on one side costs at
#: least this many times more than every window on the other, with this many windows on each side at least
#: (what a diagnosis of that side alone needs: three to estimate, three to validate).
CHANGE_COST_RATIO = 5.0
CHANGE_MIN_WINDOWS = 6


def parameter_groups(ds: Dataset, params: ModelParams, *, lock_pitch: bool = False, lock_yaw: bool = False) -> list[ParameterGroup]:
    """The parameter groups the data can speak to (an axis that moves, a rotor that is excited; no
    factor on a parameter that is zero)."""
    main = bool(np.std(ds.u[:, 0]) > 1e-3)
    tail = bool(np.std(ds.u[:, 1]) > 1e-3)
    values = params.as_dict()
    out = []
    for g in PARAMETER_GROUPS:
        if (g.channel == "pitch" and lock_pitch) or (g.channel == "yaw" and lock_yaw):
            continue
        if g.channel in ("main", "tail") and not (main if g.channel == "main" else tail):
            continue
        if (g.name == "cross_reaction" and not main) or (g.name == "gyroscopic" and (lock_yaw or not main)):
            continue
        free = tuple(names for names in g.free if all(values[n] != 0.0 for n in names))
        if free:
            out.append(ParameterGroup(g.name, g.channel, free))
    return out


def noise_level(y: np.ndarray) -> float:
    """Standard deviation (rad) of the measurement noise on y: white noise from the second differences
    (robustly), and at least the encoder's quantisation noise q / sqrt(12) (q: the smallest step seen)
    and :data:`NOISE_FLOOR_RAD` (resampled or filtered records hide their noise)."""
    d2 = np.diff(y, 2)
    white = 1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0)
    steps = np.abs(np.diff(y))
    steps = steps[steps > 1e-12]
    quantum = float(np.min(steps)) if steps.size else 0.0
    return float(max(white, quantum / math.sqrt(12.0), NOISE_FLOOR_RAD))


@dataclass
class Finding:
    """An accepted effect."""

    effect: str
    channel: str
    parameters: dict[str, dict[str, Any]]  # name -> {"value": v, "unit": u}
    gain: dict[str, float]  # validation fit points per output, against the model without it
    evidence: str
    p_value: float
    group: str = ""  # the parameter group(s) of a ``parameter`` finding
    at_bound: list[str] = field(default_factory=list)  # its parameters whose factor ended at the search's bound


@dataclass
class Diagnosis:
    """Everything :func:`diagnose` found."""

    verdict: str
    findings: list[Finding]
    fit_nominal: dict[str, float]
    fit_extended: dict[str, float]
    scheme: str
    split: str
    tested: list[dict[str, Any]] = field(default_factory=list)
    reason: str = ""
    noise_rad: dict[str, float] = field(default_factory=dict)
    rms_nominal_rad: dict[str, float] = field(default_factory=dict)
    departures: list[dict[str, Any]] = field(default_factory=list)
    elapsed_s: float = 0.0
    effects: list[Effect] = field(default_factory=list, repr=False)
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False)  # t, measured, nominal, extended (validation windows)
    params: ModelParams | None = None  # the corrected parameters (the given ones where no group was accepted)
    dropped: list[str] = field(default_factory=list)  # groups not significantly off, effects within their limits, at the final refit
    change: dict[str, Any] | None = None  # where the nominal model's error changes within the record (see change_point)


class _Windows:
    """The windowed simulation of one dataset (see the module docstring)."""

    def __init__(self, ds: Dataset, params: ModelParams, window_s: float, lock_pitch: bool, lock_yaw: bool,
                 starts: np.ndarray | None = None, length: int | None = None) -> None:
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
        for i, name in enumerate(OUTPUTS):
            col = f"{name}_rate"
            if col in ds.extras and np.all(np.isfinite(ds.extras[col])):  # the rig's rate, smoothed by a local line
                rate[name] = signal.savgol_filter(ds.extras[col], 11, 1)
            else:  # from the angle: a local parabola's slope
                rate[name] = signal.savgol_filter(ds.y[:, i], 21, 2, deriv=1, delta=ds.dt)
        self.rate = rate
        idx = self.starts[:, None] + np.arange(self.L)[None, :]
        self.y_win = ds.y[idx]  # (W, L, 2)
        ref = self.y_win[:, :1, :]
        self.energy = np.sum((self.y_win - ref) ** 2, axis=(0, 1)) + 1e-12  # per output, for normalisation
        self.idx = idx
        self._rotor_cache: dict[tuple[float, ...], np.ndarray] = {}

    def _rotor_of(self, values: tuple[float, ...]) -> np.ndarray:
        """(N, 3) rotor states of the record's own voltages for the rotor parameters ``values`` (ROTOR_KEYS
        order), computed once per value set: most trial parameter sets leave the rotors alone, and the
        filters run over the whole record."""
        if values not in self._rotor_cache:
            if len(self._rotor_cache) > 64:
                self._rotor_cache.clear()
            self._rotor_cache[values] = self._rotor_states_at(values, self.u[None])[0]
        return self._rotor_cache[values]

    def _rotor_states_at(self, values: tuple[float, ...], u_eff: np.ndarray) -> np.ndarray:
        """:meth:`rotor_states` with the rotor parameters ``values`` (ROTOR_KEYS order) instead of the window's."""
        own = self.params
        self.params = own.replace(**dict(zip(ROTOR_KEYS, values)))
        try:
            return self.rotor_states(u_eff)
        finally:
            self.params = own

    def rotor_states(self, u_eff: np.ndarray) -> np.ndarray:
        """(P, N, 3) exact rotor/cross-filter states for inputs (P, N, 2) held per sample, from the steady state of u[0]."""
        p, dt = self.params, self.ds.dt
        out = np.empty((*u_eff.shape[:2], 3))
        for col, (k, T1, T0) in enumerate(((p.k1, p.T11, p.T10), (p.k2, p.T21, p.T20))):
            a, b = k / T1, T0 / T1
            num, den = _zoh((a,), (1.0, b), dt)
            v = u_eff[:, :, col]
            ss = (a / b) * v[:, :1]
            out[:, :, col] = ss + signal.lfilter(np.squeeze(num), den, v - v[:, :1], axis=1)
        # x_cross follows tau_main through 1 / (Tp s + 1): exact for tau_main of the ZOH-driven rotor
        a, b = p.k1 / p.T11, p.T10 / p.T11
        num, den = _zoh((a / p.Tp,), tuple(np.polymul([1.0, b], [1.0, 1.0 / p.Tp])), dt)
        v = u_eff[:, :, 0]
        out[:, :, 2] = (a / b) * v[:, :1] + signal.lfilter(np.squeeze(num), den, v - v[:, :1], axis=1)
        return out

    def simulate(self, effects: list[Effect], p_count: int, windows: np.ndarray,
                 overrides: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Outputs (P, Wsel, L, 2) of the windows ``windows`` for P parameter values carried by ``effects``
        (or by ``overrides``, model parameters (P,) that leave the rotor dynamics alone)."""
        in_fx = [e for e in effects if type(e).input_stage is not Effect.input_stage]
        other = [e for e in effects if type(e).input_stage is Effect.input_stage]
        n = self.ds.t.size
        if in_fx:
            u_eff = np.broadcast_to(self.u, (p_count, n, 2))
            for e in in_fx:
                u_eff = e.input_series(u_eff, self.ds.t)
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
            rotor = np.stack([self._rotor_states_at(r, u_eff[i:i + 1])[0] for i, r in enumerate(rows)])
        else:
            rotor = self.rotor_states(u_eff)  # (P, N, 3)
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
        x0[..., 4:] = rotor[:, s, :]
        u_win = u_eff[:, self.idx[windows], :]  # (P, W, L, 2)
        batch_fx = [_repeat(e, w) for e in other]
        for e in batch_fx:
            if isinstance(e, ThrustDrift):  # its time is the record's, not the window's
                e.time_offset_s = np.tile(self.ds.t[s] - self.ds.t[0], p_count)
        params: Any = self.params
        if overrides:
            params = {k: np.full(p_count * w, v) for k, v in self.params.as_dict().items()}
            for k, v in overrides.items():
                params[k] = np.repeat(np.asarray(v, float), w)
        tr = simulate_batch(u_win.reshape(p_count * w, self.L, 2), self.ds.dt, params=params, x0=x0.reshape(p_count * w, 7),
                            effects=batch_fx, lock_pitch=self.lock_pitch, lock_yaw=self.lock_yaw, batch=p_count * w)
        y = tr.y[:, :self.L, :].reshape(p_count, w, self.L, 2)
        return np.where(np.isfinite(y), y, 1e3)

    def costs(self, y: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """(P, Wsel) normalised squared error per window (pitch and yaw weighted by their energy)."""
        e = y - self.y_win[windows][None]
        return np.sum(e ** 2 / self.energy, axis=(2, 3))


@functools.lru_cache(maxsize=256)
def _zoh(num: tuple[float, ...], den: tuple[float, ...], dt: float) -> tuple[np.ndarray, np.ndarray]:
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


def _repeat(e: Effect, w: int) -> Effect:
    """The effect with each array parameter repeated over w windows (P values -> P*w batch members)."""
    params = {k: (np.repeat(np.asarray(v, float), w) if isinstance(v, list) else v) for k, v in e.parameters().items()}
    return type(e)(**params)


def _fit_candidate(win: _Windows, cand: Candidate, base: list[Effect], est: np.ndarray) -> tuple[dict[str, float], float]:
    """Grid, then a finer grid around the best: the parameters minimising the estimation cost."""
    names = list(cand.grids)
    grids = [cand.grids[n] for n in names]
    best_p, best_c = None, np.inf
    for _round in range(3 if len(names) == 1 else 5):
        mesh = np.meshgrid(*grids, indexing="ij")
        flat = {n: m.ravel() for n, m in zip(names, mesh)}
        p_count = mesh[0].size
        effects = [*base, cand.build(flat)]
        c = win.costs(win.simulate(effects, p_count, est), est).sum(axis=1)
        i = int(np.argmin(c))
        if c[i] < best_c:
            best_c, best_p = float(c[i]), {n: float(flat[n][i]) for n in names}
        new = []
        for n, g in zip(names, grids):
            v = best_p[n]
            step = (np.max(g) - np.min(g)) / max(len(g) - 1, 1)
            lo, hi = cand.bounds[n]
            new.append(np.unique(np.clip(np.linspace(v - step, v + step, 7 if len(names) == 1 else 5), lo, hi)))
        grids = new
    return best_p, best_c


def _fits(win: _Windows, y: np.ndarray, windows: np.ndarray) -> dict[str, float]:
    """Validation fit (MATLAB compare: 100 (1 - ||y - yhat|| / ||y - mean y||)) per output over the windows."""
    meas = win.y_win[windows]
    out = {}
    for i, name in enumerate(OUTPUTS):
        num = np.linalg.norm(meas[..., i] - y[..., i])
        den = np.linalg.norm(meas[..., i] - np.mean(meas[..., i]))
        out[name] = float(100.0 * (1.0 - num / den)) if den > 0 else float("nan")
    return out


@dataclass
class _Fit:
    """A least-squares fit of log factors on parameters (and of effects' parameters): the solution, the
    residuals there and their Jacobian (columns: the factors, then the effects' parameters)."""

    free: list[tuple[str, ...]]
    x: np.ndarray  # the log factors
    fun: np.ndarray
    jac: np.ndarray
    cost: float
    at_bound: list[bool]
    effect_values: list[dict[str, float]] = field(default_factory=list)  # the refitted parameters of the effect slots

    def log_factors(self) -> dict[str, float]:
        return {n: float(v) for names, v in zip(self.free, self.x) for n in names}


def _overrides(base: dict[str, float], free: list[tuple[str, ...]], X: np.ndarray) -> dict[str, np.ndarray]:
    """Model parameters (P,) for log factors X (P, k) on the parameter tuples ``free``."""
    return {n: base[n] * np.exp(X[:, j]) for j, names in enumerate(free) for n in names}


def _residuals(win: _Windows, effects: list[Effect], windows: np.ndarray, overrides: dict[str, np.ndarray] | None,
               p_count: int) -> np.ndarray:
    """(P, R) residuals (model minus measurement, each output over the square root of its energy) of the windows.
    A model far off (a trial step of the least-squares fit to an unstable set) is held to :data:`RESIDUAL_CAP`
    in size, so that its sum of squares stays finite: the step is rejected all the same, without an overflow."""
    y = win.simulate(effects, p_count, windows, overrides=overrides)
    r = ((y - win.y_win[windows][None]) / np.sqrt(win.energy)).reshape(p_count, -1)
    huge = np.isfinite(r) & (np.abs(r) > RESIDUAL_CAP)
    return np.where(huge, np.sign(r) * RESIDUAL_CAP, r) if huge.any() else r


#: Largest residual size :func:`_residuals` gives (squares summed over a record stay far below the float range).
RESIDUAL_CAP = 1e100


#: The parameters of the rotor and cross-reaction filters (the rotor states depend on these only).
ROTOR_KEYS = ("k1", "T11", "T10", "k2", "T21", "T20", "Tp")

#: Effect parameters that the joint least-squares refit leaves to the grids (whole samples: no gradient).
_GRID_ONLY = frozenset({"delay_s"})


def _lsq(win: _Windows, effects: list[Effect], windows: np.ndarray, free: list[tuple[str, ...]], x0: np.ndarray | None = None,
         bound: float = PARAMETER_BOUND_LOG, max_nfev: int = 40,
         slots: list[tuple[Candidate, dict[str, float]]] = ()) -> _Fit:
    """Log factors on the parameter tuples ``free`` (relative to ``win.params``), and the continuous
    parameters of the effects in ``slots`` (candidate, fitted values; the other ``effects`` stay as
    they are), minimising the windowed squared error by :func:`scipy.optimize.least_squares`; every
    Jacobian column comes from one batch simulation."""
    base = win.params.as_dict()
    k = len(free)
    names = [[n for n in p if n not in _GRID_ONLY] for _c, p in slots]
    lo = [-bound] * k + [c.bounds[n][0] for (c, _p), ns in zip(slots, names) for n in ns]
    hi = [bound] * k + [c.bounds[n][1] for (c, _p), ns in zip(slots, names) for n in ns]
    scale = np.r_[np.ones(k), [max(abs(p[n]), 0.01 * (c.bounds[n][1] - c.bounds[n][0])) for (c, p), ns in zip(slots, names) for n in ns]]
    start = np.r_[np.zeros(k) if x0 is None else np.asarray(x0, float), [p[n] for (_c, p), ns in zip(slots, names) for n in ns]]
    lo, hi = np.array(lo, float), np.array(hi, float)
    start = np.clip(start, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    h = 1e-4 * scale

    def model(X: np.ndarray) -> tuple[dict[str, np.ndarray] | None, list[Effect]]:
        fx, j = list(effects), k
        for (c, p), ns in zip(slots, names):
            fx.append(c.build({**{n: np.full(X.shape[0], v) for n, v in p.items()}, **{n: X[:, j + i] for i, n in enumerate(ns)}}))
            j += len(ns)
        return (_overrides(base, free, X[:, :k]) if k else None), fx

    last: list[tuple[np.ndarray, np.ndarray]] = []  # the residuals of fun's last point: the Jacobian's base

    def fun(x: np.ndarray) -> np.ndarray:
        over, fx = model(x[None])
        r = _residuals(win, fx, windows, over, 1)[0]
        last[:] = [(x.copy(), r)]
        return r

    def jac(x: np.ndarray) -> np.ndarray:
        # least_squares asks for the Jacobian where it has just evaluated fun: that point is not simulated again
        known = x.size > 0 and bool(last) and np.array_equal(last[0][0], x)  # (no variables: the base point alone)
        X = x[None] + np.diag(h) if known else np.vstack([x[None], x[None] + np.diag(h)])
        over, fx = model(X)
        r = _residuals(win, fx, windows, over, X.shape[0])
        if known:  # a row of a batch is the same arithmetic as a simulation alone (bit for bit: tested)
            r = np.vstack([last[0][1][None], r])
        return ((r[1:] - r[0]) / h[:, None]).T

    res = optimize.least_squares(fun, start, jac=jac, bounds=(lo, hi), method="trf", max_nfev=max_nfev, xtol=1e-6, ftol=1e-8,
                                 x_scale=scale)
    J = res.jac if res.jac is not None else jac(res.x)
    fitted, j = [], k
    for (_c, p), ns in zip(slots, names):
        fitted.append({**p, **{n: float(res.x[j + i]) for i, n in enumerate(ns)}})
        j += len(ns)
    return _Fit(list(free), res.x[:k], res.fun, np.asarray(J), float(np.sum(res.fun ** 2)),
                [bool(abs(v) > 0.99 * bound) for v in res.x[:k]], fitted)


def _covariance(fit: _Fit, n_windows: int) -> np.ndarray:
    """Window-clustered (sandwich) covariance of the log factors (with the effects' parameters fitted
    beside them counted): residuals are correlated within a window (output error), the windows are the
    independent units."""
    jac = fit.jac
    k = jac.shape[1]
    J = jac.reshape(n_windows, -1, k)
    r = fit.fun.reshape(n_windows, -1)
    g = np.einsum("wnk,wn->wk", J, r)
    bread = np.linalg.pinv(jac.T @ jac)
    n = fit.x.size
    return (bread @ (g.T @ g) @ bread * n_windows / max(n_windows - k, 1))[:n, :n]


def _wald_p(x: np.ndarray, cov: np.ndarray) -> float:
    """p-value of "all these log factors are 0" (the nominal values) under the covariance."""
    try:
        q = float(x @ np.linalg.solve(cov, x))
    except np.linalg.LinAlgError:
        q = float(x @ np.linalg.pinv(cov) @ x)
    return float(stats.chi2.sf(q, x.size))


class _Model:
    """The model under selection: log factors on the parameters of accepted groups and accepted effects."""

    def __init__(self, win0: _Windows) -> None:
        self.win0 = win0
        self.groups: list[ParameterGroup] = []
        self.logf: dict[str, float] = {}
        self.effects: list[tuple[Candidate, dict[str, float], Effect]] = []
        self._win = win0

    @property
    def free(self) -> list[tuple[str, ...]]:
        return [names for g in self.groups for names in g.free]

    @property
    def x(self) -> np.ndarray:
        return np.array([self.logf.get(names[0], 0.0) for names in self.free])

    @property
    def effect_list(self) -> list[Effect]:
        return [e for _, _, e in self.effects]

    def params(self) -> ModelParams:
        base = self.win0.params.as_dict()
        return params_from_mapping({k: v * math.exp(self.logf.get(k, 0.0)) for k, v in base.items()})

    def window(self) -> _Windows:
        """The windowed simulation at the current parameters (same windows as the base)."""
        if not self.logf:
            return self.win0
        params = self.params()
        if self._win.params != params:
            w0 = self.win0
            self._win = _Windows(w0.ds, params, 0.0, w0.lock_pitch, w0.lock_yaw, starts=w0.starts, length=w0.L)
        return self._win

    @property
    def size(self) -> int:
        """How many groups and effects are selected."""
        return len(self.groups) + len(self.effects)

    @property
    def names(self) -> list[str]:
        """The selected groups' names and effects' keys (for progress lines)."""
        return [g.name for g in self.groups] + [c.key for c, _, _ in self.effects]

    def regrid_effects(self, windows: np.ndarray, only: frozenset[str] | None = None) -> list[int]:
        """Each effect's parameters by its grids again on ``windows``, given the others as they stand (in order,
        in place; with ``only``, just the effects that have one of those parameters): the indices that moved.
        Whole-sample delays have no gradient, so a least-squares fit alone leaves them where a grid put them."""
        moved = []
        for i, (cand, q, _e) in enumerate(self.effects):
            if only is not None and not only & set(q):
                continue
            others = [e for j, (_, _, e) in enumerate(self.effects) if j != i]
            p, _ = _fit_candidate(self.window(), cand, others, windows)
            if p != q:
                moved.append(i)
            self.effects[i] = (cand, p, cand.build(p))
        return moved

    def copy(self) -> _Model:
        m = _Model(self.win0)
        m.groups, m.logf, m.effects = list(self.groups), dict(self.logf), list(self.effects)
        return m

    def at_nominal(self, groups: list[ParameterGroup], fraction: float = 0.0) -> _Model:
        """A copy with the factors of ``groups`` back at the nominal values (the groups stay selected), or
        ``fraction`` of the way (in log) from the nominal to their present values."""
        names = {n for g in groups for t in g.free for n in t}
        m = self.copy()
        m.logf = {k: (v * fraction if k in names else v) for k, v in m.logf.items() if fraction or k not in names}
        return m

    def refit_parameters(self, windows: np.ndarray, *, effects: bool = False) -> _Fit | None:
        """The accepted groups' factors refitted together given the effects (with ``effects``: together
        with the effects' continuous parameters, one least-squares fit of everything)."""
        if not self.groups and not (effects and self.effects):
            self.logf = {}
            return None
        slots = [(c, p) for c, p, _e in self.effects] if effects else []
        fixed = [] if effects else self.effect_list
        fit = _lsq(self.win0, fixed, windows, self.free, self.x, slots=slots)
        self.logf = fit.log_factors()
        if effects:
            self.effects = [(c, p, c.build(p)) for (c, _p, _e), p in zip(self.effects, fit.effect_values)]
        return fit

    def y(self, windows: np.ndarray) -> np.ndarray:
        return self.window().simulate(self.effect_list, 1, windows)[0]


def _without(model: _Model, item: Any, est: np.ndarray, *, refit: bool = True) -> _Model:
    """The model without one accepted group or effect, the remaining groups refitted on ``est`` (or left as they are)."""
    if isinstance(item, ParameterGroup):
        m = model.at_nominal([item])
        m.groups = [g for g in m.groups if g is not item]
    else:
        m = model.copy()
        m.effects = [t for t in m.effects if t[0] is not item]
    if m.groups and refit:
        m.refit_parameters(est)
    return m


def diagnose(ds: Dataset, *, params: ModelParams | None = None, window_s: float = 5.0, alpha: float = 0.05,
             min_gain: float = 0.10, max_effects: int = 2, max_groups: int = 5, noise_factor: float = 5.0, stop_factor: float = 2.0,
             parameters: bool = True, lock_pitch: bool = False, lock_yaw: bool = False, progress: bool = False) -> Diagnosis:
    """Diagnose ``ds`` against the nominal model ``params`` (see the module docstring): effects of the
    vocabulary and, with ``parameters``, wrong parameter groups compete in one forward selection."""
    started = time.monotonic()
    params = params or default_params()
    scheme = f"windows of {window_s:g} s re-initialised from the measured state (angles, rates; rotor states from the input)"
    win = _Windows(ds, params, window_s, lock_pitch, lock_yaw)
    w = win.starts.size
    est, val = np.arange(0, w, 2), np.arange(1, w, 2)
    split = f"{w} windows: even ones ({est.size}) estimate, odd ones ({val.size}) validate"
    excited = [ch for i, ch in enumerate(("main", "tail")) if np.std(ds.u[:, i]) > 1e-3]
    if val.size < 3 or est.size < 3:
        return Diagnosis("not_identifiable", [], {}, {}, scheme, split, reason=f"{ds.t[-1] - ds.t[0]:.1f} s of data give {w} windows "
                         f"of {window_s:g} s; at least 6 are needed", elapsed_s=time.monotonic() - started, params=params)
    if not excited:
        return Diagnosis("not_identifiable", [], {}, {}, scheme, split, reason="neither rotor's voltage changes: no excitation",
                         elapsed_s=time.monotonic() - started, params=params)
    noise = {name: noise_level(ds.y[:, i]) for i, name in enumerate(OUTPUTS)}
    every = np.arange(w)
    y_nom = win.simulate([], 1, every)  # every window once (a window's rows are the same alone or in a batch)
    y_nom_val = y_nom[0][val]
    fit_nominal = _fits(win, y_nom_val, val)
    rms_nom = dict(zip(OUTPUTS, _rms(win, y_nom_val, val)))
    every_candidate: list[Any] = [*candidates(ds), *(parameter_groups(ds, params, lock_pitch=lock_pitch, lock_yaw=lock_yaw)
                                                     if parameters else [])]
    search = dict(alpha=alpha, min_gain=min_gain, max_effects=max_effects, max_groups=max_groups, parameters=parameters,
                  stop_factor=stop_factor, progress=progress)
    model, tested, first = _search(win, every_candidate, est, val, noise, y_nom_val, params, **search)
    polished = _polish(model, est)  # judged with everything refitted together; the final refit starts from the selection's values
    left, share = _left(polished, win, val, noise, y_nom_val) if first is not None else (0.0, 0.0)
    path = 1  # the search path whose model is kept
    if left > SECOND_PATH_NOISE * stop_factor and share > SECOND_PATH_SHARE:
        # greedy selection can take a first step that an account of two terms beats by far (a cross reaction's
        # lead-lag for a faster tail rotor with a thrust drift): with the error still above the noise and a
        # sizeable share of the nominal model's left unexplained, the search again without its first choice; that
        # path is kept when it explains the validation windows better (paired test, and by at least min_gain for
        # each term more). A right account can leave the error far above the noise (a loop that saturates, a
        # beam that loops over: what no candidate models), but it leaves a small share of the nominal error.
        if progress:
            print(f"  {model.names} leave {left:.3g} times the noise and {100 * share:.2g} % of the nominal cost: "
                  f"the search again without {first}", flush=True)
        alt, tested_alt, _ = _search(win, every_candidate, est, val, noise, y_nom_val, params, exclude=frozenset({first}), **search)
        alt = _polish(alt, est)
        c_m, c_a = (win.costs((m.y(val) if m.size else y_nom_val)[None], val)[0] for m in (polished, alt))
        d = c_m - c_a
        extra = max(1, alt.size - model.size)  # each term more pays its min_gain
        better = alt.size > 0 and _paired_test(d)[1] < alpha and c_a.sum() <= (1.0 - min_gain) ** extra * c_m.sum()
        for t in tested_alt:
            t["path"] = 2
        tested += tested_alt
        if progress:
            print(f"  second path {alt.names}: "
                  f"{'kept' if better else 'not kept'} (validation cost {c_a.sum():.4g} against {c_m.sum():.4g})", flush=True)
        if better:
            model, path = alt, 2
    model, cov, dropped = _final_refit(model, np.arange(w), alpha)
    effects = model.effect_list
    y_ext_val = model.y(val) if (effects or model.groups) else y_nom_val
    fit_extended = _fits(win, y_ext_val, val)
    findings = [*_effect_findings(model, val, y_ext_val, fit_extended, y_nom_val),
                *_group_findings(model, cov, val, y_ext_val, fit_extended, y_nom_val, alpha)]
    _admission(findings, tested, path, alpha)
    findings.sort(key=lambda f: -max(f.gain.values()))
    if findings:
        verdict = "explained"
    else:
        within = all(rms_nom[o] <= noise_factor * noise[o] for o in OUTPUTS)
        verdict = "none" if within else "unexplained"
    departures = _departures(win, y_nom_val, val, noise)
    rms_w = np.sqrt(np.mean((y_nom[0] - win.y_win[every]) ** 2, axis=1))  # (windows, outputs), rad
    change = change_point(win.costs(y_nom, every)[0], ds.t[win.idx[:, 0]], ds.t[win.idx[:, -1]], rms_w)
    series = {"t": ds.t[win.idx[val]].ravel(), "measured": win.y_win[val].reshape(-1, 2), "nominal": y_nom_val.reshape(-1, 2),
              "extended": y_ext_val.reshape(-1, 2), "u": ds.u[win.idx[val]].reshape(-1, 2)}
    return Diagnosis(verdict, findings, {k: round(v, 2) for k, v in fit_nominal.items()},
                     {k: round(v, 2) for k, v in fit_extended.items()}, scheme, split, tested, "",
                     noise, rms_nom, departures, time.monotonic() - started, effects, series, model.params(), dropped, change)


def _admission(findings: list[Finding], tested: list[dict[str, Any]], path: int, alpha: float) -> None:
    """Say in a finding's evidence when it was accepted by the test over both folds: its validation windows
    alone (a short record: three windows cannot go below p = 0.125) do not pass, which the p of the evidence,
    taken after the final refit, would leave unexplained."""
    for f in findings:
        if f.p_value < alpha:
            continue
        keys = {f"parameter:{g}" for g in f.group.split("+")} if f.effect == "parameter" else {f"{f.effect}:{f.channel}"}
        p = [t["p_value"] for t in tested if t.get("path", 1) == path and t["folds"] == 2 and t["p_value"] < alpha
             and (f"parameter:{t['group']}" if t["effect"] == "parameter" else f"{t['effect']}:{t['channel']}") in keys]
        if p:
            f.evidence += (f"; accepted by the test over both folds (fitted on either half of the windows, judged on "
                           f"the other: p = {min(p):.2g})")


def _search(win: _Windows, every_candidate: list[Any], est: np.ndarray, val: np.ndarray, noise: dict[str, float],
            y_nom_val: np.ndarray, params: ModelParams, *, alpha: float, min_gain: float, max_effects: int, max_groups: int,
            parameters: bool, stop_factor: float, progress: bool, exclude: frozenset[str] = frozenset()
            ) -> tuple[_Model, list[dict[str, Any]], str | None]:
    """Forward selection (the best candidate of each round that passes the validation test), then backward
    elimination and same-axis replacement: the selected model, every candidate tested, and the key of the
    first one accepted. Candidates in ``exclude`` are not tried."""
    cost_nom_val = win.costs(y_nom_val[None], val)[0]
    pool = [c for c in every_candidate if c.key not in exclude]
    first = None
    model = _Model(win)
    tested: list[dict[str, Any]] = []
    current_val_cost = cost_nom_val
    for _round in range(max_effects + (max_groups if parameters else 0)):
        # stop when what is left is noise (before the first round too: then there is nothing to explain)
        y_cur = model.y(val) if (model.effects or model.groups) else y_nom_val
        if all(r <= stop_factor * noise[o] for r, o in zip(_rms(win, y_cur, val), OUTPUTS)):
            break
        results = []
        base = model.effect_list
        taken = {c.key for c, _, _ in model.effects} | {g.key for g in model.groups}
        taken |= {c.effect for c, _, _ in model.effects if c.effect in ("yaw_cable", "yaw_stopper")}
        cur_win = model.window()
        cur_est_cost = None  # the model so far on the estimation windows (for a second fold, when one is needed)
        for cand in pool:
            if cand.key in taken or cand.effect in taken:
                continue
            if isinstance(cand, ParameterGroup):
                if len(model.groups) >= max_groups:
                    continue
                trial, fit = _with(model, cand, est)
                own = fit.x[len(model.free):]
                yv = trial.y(val)
                cov = _covariance(fit, est.size)[len(model.free):, len(model.free):]
                beyond = bool(np.max(np.abs(own)) > PARAMETER_DETECTION_LOG and _wald_p(own, cov) < alpha)
                p = {n: float(params.as_dict()[n] * math.exp(v)) for names, v in zip(cand.free, own) for n in names}
                item = (cand, trial)
            else:
                if len(model.effects) >= max_effects:
                    continue
                joint = _with_effect(model, cand, est)
                if joint is None:
                    p, _ = _fit_candidate(cur_win, cand, base, est)
                    eff = cand.build(p)
                    yv = cur_win.simulate([*base, eff], 1, val)[0]
                    item = (cand, eff)
                else:
                    p = joint.effects[-1][1]
                    yv = joint.y(val)
                    item = (cand, joint)
                beyond = _beyond_limits(p)
            cv = win.costs(yv[None], val)[0]
            d = current_val_cost - cv
            rel = float(d.sum() / max(current_val_cost.sum(), 1e-12))
            _, p_val = _paired_test(d)
            results.append([rel, p_val, beyond, item, p, cv, d])
            tested.append({"effect": cand.effect, "channel": cand.channel, "round": _round + 1,
                           **({"group": cand.name} if isinstance(cand, ParameterGroup) else {}),
                           "parameters": {k: round(v, 6) for k, v in p.items()}, "relative_gain": round(rel, 4), "p_value": p_val,
                           "folds": 1})
            results[-1].append(tested[-1])
            if progress:
                print(f"  round {_round + 1}: {cand.key:28s} gain {100 * rel:6.1f} %  p = {p_val:.2g}", flush=True)
        # a large gain the validation windows alone cannot vouch for (an effect met in a few windows: a yaw
        # stop, a reversal): the second fold, fitted on the validation windows and tested on the estimation
        # ones, and the test over every window, each judged by a fit that did not see it. Only for the
        # candidates that would win the round (a larger gain than every one that passes), the largest first.
        best_ok = max((r[0] for r in results if r[1] < alpha and r[0] >= min_gain and r[2]), default=-np.inf)
        for r in sorted((r for r in results if r[0] >= min_gain and r[2] and not r[1] < alpha and r[0] > best_ok),
                        key=lambda r: -r[0]):
            cand, what = r[3]
            if cur_est_cost is None:
                cur_est_cost = win.costs(model.y(est)[None], est)[0]
            if isinstance(cand, ParameterGroup):
                ye = _with(model, cand, val)[0].y(est)
            elif isinstance(what, _Model):
                ye = _with_effect(model, cand, val).y(est)
            else:
                ye = cur_win.simulate([*base, cand.build(_fit_candidate(cur_win, cand, base, val)[0])], 1, est)[0]
            r[1] = _paired_test(np.r_[r[6], cur_est_cost - win.costs(ye[None], est)[0]])[1]
            r[7].update(p_value=r[1], folds=2)
            if progress:
                print(f"  round {_round + 1}: {cand.key:28s} two folds: p = {r[1]:.2g}", flush=True)
            if r[1] < alpha:
                break
        ok = [r for r in results if r[1] < alpha and r[0] >= min_gain and r[2]]
        if not ok:
            break
        rel, p_val, _, (cand, what), p, cv = max(ok, key=lambda r: r[0])[:6]
        if isinstance(what, _Model):  # a group, or an effect fitted jointly with its axis's groups
            model = what
            if not isinstance(cand, ParameterGroup):
                cv = win.costs(model.y(val)[None], val)[0]
        else:
            model.effects.append((cand, p, what))
            model.refit_parameters(est, effects=True)  # the grid's value refined, with every group, by least squares
            cv = win.costs(model.y(val)[None], val)[0]
        current_val_cost = cv
        first = first or cand.key
        # the next round tries every other candidate on top of this one (one that the first effect's
        # error hid can rank low in this round)
        pool = [r[3][0] for r in results if r[3][0] is not cand]
    model = _eliminate(model, est, val, alpha, min_gain)
    if parameters:
        model = _swap(model, [c for c in every_candidate if isinstance(c, ParameterGroup) or c.effect == "cross_coupling"],
                      est, val, alpha, min_gain)
    return model, tested, first


def _polish(model: _Model, est: np.ndarray) -> _Model:
    """A copy with everything selected refitted together on ``est`` (each effect's grids given the others, then
    one least-squares fit of all): the selection's fits were made one term at a time."""
    m = model.copy()
    if not m.size:
        return m
    m.refit_parameters(est)
    m.regrid_effects(est)
    m.refit_parameters(est, effects=True)
    return m


def _left(model: _Model, win: _Windows, val: np.ndarray, noise: dict[str, float], y_nom_val: np.ndarray) -> tuple[float, float]:
    """What the model leaves on the validation windows: its RMS error over the data's noise in the output where
    that is largest, and its cost as a share of the nominal model's."""
    y = model.y(val)
    share = float(win.costs(y[None], val)[0].sum() / max(win.costs(y_nom_val[None], val)[0].sum(), 1e-300))
    return max(r / noise[o] for r, o in zip(_rms(win, y, val), OUTPUTS)), share


def _rms(win: _Windows, y: np.ndarray, windows: np.ndarray) -> list[float]:
    """RMS error of the simulated ``y`` against the measurement over ``windows``, per output (rad)."""
    return [float(np.sqrt(np.mean((win.y_win[windows][..., i] - y[..., i]) ** 2))) for i in range(len(OUTPUTS))]


def _with(model: _Model, cand: Any, est: np.ndarray) -> tuple[_Model, _Fit | None]:
    """The model with one more group (its factors fitted with every accepted group and effect by least
    squares) or effect (its grids, then everything by least squares) on ``est``."""
    trial = model.copy()
    if isinstance(cand, ParameterGroup):
        free, slots = [*model.free, *cand.free], [(c, q) for c, q, _ in model.effects]
        fit = _lsq(model.win0, [], est, free, np.r_[model.x, np.zeros(len(cand.free))], slots=slots)
        k = len(model.free)
        if np.max(np.abs(fit.x[k:])) < PARAMETER_DETECTION_LOG:
            # the fit did not leave the nominal values: the windowed cost has kinks finer than the Jacobian's
            # step (friction's sign, a stop), so a start can stall; probe 5 % on either side of each new factor
            probes = []
            for j in range(len(cand.free)):
                for step in (PARAMETER_PROBE_LOG, -PARAMETER_PROBE_LOG):
                    x = fit.x.copy()
                    x[k + j] += step
                    probes.append(x)
            X = np.array(probes)
            slots = [(c, q) for (c, _q), q in zip(slots, fit.effect_values)]  # the effects where the fit left them
            r = _residuals(model.win0, [c.build(q) for c, q in slots], est, _overrides(model.win0.params.as_dict(), free, X),
                           X.shape[0])
            probe_cost = np.sum(r ** 2, axis=1)
            if probe_cost.min() < 0.98 * fit.cost:  # a better start, not a kink's noise
                retry = _lsq(model.win0, [], est, free, X[int(np.argmin(probe_cost))], slots=slots)
                fit = retry if retry.cost < fit.cost else fit
        trial.groups.append(cand)
        trial.logf = fit.log_factors()
        trial.effects = [(c, q, c.build(q)) for (c, _q, _e), q in zip(model.effects, fit.effect_values)]
        return _regrid(trial, fit, est)
    p, _ = _fit_candidate(model.window(), cand, model.effect_list, est)
    trial.effects.append((cand, p, cand.build(p)))
    return trial, trial.refit_parameters(est, effects=True)


def _regrid(trial: _Model, fit: _Fit, est: np.ndarray) -> tuple[_Model, _Fit]:
    """A whole-sample delay has no gradient, so the least-squares fit of a new group leaves it where its grid put it;
    a delay taken for what the group explains (the main rotor's lag seen in the yaw through the cross reaction)
    moves with that group: its grid again at the fitted factors, and everything refitted from there when the
    delay moved (kept when the fit is better)."""
    regridded = trial.copy()
    if not regridded.regrid_effects(est, only=_GRID_ONLY):
        return trial, fit
    slots = [(c, q) for c, q, _e in regridded.effects]
    refit = _lsq(trial.win0, [], est, trial.free, trial.x, slots=slots)
    if refit.cost >= fit.cost:
        return trial, fit
    regridded.logf = refit.log_factors()
    regridded.effects = [(c, q, c.build(q)) for (c, _q), q in zip(slots, refit.effect_values)]
    return regridded, refit


def _with_effect(model: _Model, cand: Candidate, est: np.ndarray) -> _Model | None:
    """The model with one more rotor effect fitted jointly with the accepted groups of its rotor (None when
    it has none): the effect's grids on the model with those groups at their nominal values (a group that has
    soaked up the effect, a thrust gain lowered for a dead zone, would hide it), and again with them halfway
    (in log) between the nominal and the accepted values (the joint fit has a valley between the two
    accounts), then from each start every group and effect refitted together by least squares; the better
    fit on ``est``. A parameter change does not swallow an effect that explains the data better."""
    rotors = {"main", "tail"} if cand.channel == "both" else {cand.channel}
    same = [g for g in model.groups if g.channel in rotors]  # a rotor's effect beside that rotor's thrust gain or lag
    if not same:
        return None
    best, best_cost = None, np.inf
    for fraction in (0.0, 0.5):
        trial = model.at_nominal(same, fraction)
        p0, _ = _fit_candidate(trial.window(), cand, trial.effect_list, est)
        trial.effects.append((cand, p0, cand.build(p0)))
        fit = trial.refit_parameters(est, effects=True)
        if fit.cost < best_cost:
            best, best_cost = trial, fit.cost
    return best


def _axis(item: Any) -> str:
    """The axis whose equation a group or effect acts in (the main rotor drives pitch, the tail yaw)."""
    if item.effect == "cross_coupling" or item.channel in ("yaw", "tail"):
        return "yaw"
    return "pitch" if item.channel in ("pitch", "main") else "both"


def _swap(model: _Model, pool: list[Any], est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float) -> _Model:
    """Replace an accepted group or effect by a parameter group (or the cross reaction's gain) of the same
    axis when the replacement, with what it leaves redundant taken out (backward elimination), is
    simpler and as good on the validation windows (within 2 %, not significantly worse), or as simple and
    better, or replaces an effect by a group that explains the data as well. An axis's
    equation scaled as a whole moves the same (a stronger tail rotor is a lighter, less damped yaw with
    a weaker cross reaction), so forward selection can take a combination of terms for what one wrong
    group explains: the simpler account wins. An effect is also replaced by two groups of its axis that
    explain the data at least as well (a pitch encoder's scale error is a thrust gain and a lighter beam at
    once, which a thrust drift mimics better than either group alone)."""
    for _ in range(3):
        cost_w = model.window().costs(model.y(val)[None], val)[0]
        cost = float(cost_w.sum())
        taken = {g.key for g in model.groups} | {c.key for c, _, _ in model.effects}
        best = None
        for item in [*model.groups, *(c for c, _, _ in model.effects)]:
            rest = _without(model, item, est, refit=False)  # the replacement is fitted from the others' values
            rest_w = rest.window().costs(rest.y(val)[None], val)[0]
            is_effect = not isinstance(item, ParameterGroup)
            singles = []  # the same-axis groups tried in place of an effect, for pairs
            for cand in pool:
                if cand.key in taken or _axis(cand) != _axis(item):
                    continue
                trial, _fit = _with(rest, cand, est)
                c_w = trial.window().costs(trial.y(val)[None], val)[0]
                if c_w.sum() > 1.1 * cost and any(_axis(g) == _axis(cand) for g in rest.groups):
                    # the others' values were fitted with the item (an axis scaled as a whole: the fit can
                    # stall in the valley between the two accounts): the axis's groups from their nominal values
                    trial, _fit = _with(rest.at_nominal([g for g in rest.groups if _axis(g) == _axis(cand)]), cand, est)
                    c_w = trial.window().costs(trial.y(val)[None], val)[0]
                if is_effect and isinstance(cand, ParameterGroup):
                    singles.append((float(c_w.sum()), cand, trial))
                if c_w.sum() <= 1.1 * cost:
                    r = _replacement(model, cost_w, trial, c_w, rest_w, is_effect and isinstance(cand, ParameterGroup), 0,
                                     est, val, alpha, min_gain)
                    best = r if r is not None and (best is None or r[0] < best[0]) else best
            if best is not None or not singles:
                continue
            # no single group replaces the effect: the two best ones, each with another group of the axis
            tried = set()
            for _c, first, t1 in sorted(singles, key=lambda s: s[0])[:2]:
                for _c2, cand, _t in singles:
                    if cand is first or frozenset((first.key, cand.key)) in tried:
                        continue
                    tried.add(frozenset((first.key, cand.key)))
                    trial, _fit = _with(t1, cand, est)
                    c_w = trial.window().costs(trial.y(val)[None], val)[0]
                    if c_w.sum() <= cost:
                        r = _replacement(model, cost_w, trial, c_w, rest_w, True, 1, est, val, alpha, min_gain)
                        best = r if r is not None and (best is None or r[0] < best[0]) else best
        if best is None:
            break
        model = best[1]
    return model


def _replacement(model: _Model, cost_w: np.ndarray, trial: _Model, c_w: np.ndarray, rest_w: np.ndarray, replaces_effect: bool,
                 extra: int, est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float) -> tuple[tuple[int, float], _Model] | None:
    """``trial`` (validation costs ``c_w``) as a replacement of one item of ``model`` (``cost_w``; ``rest_w``: the
    model without the item), with what it leaves redundant taken out, and its rank (size, cost); None when it
    is not simpler and as good, nor as simple and better (``extra``: the groups it may add for an effect)."""
    cost = float(cost_w.sum())
    # the replacement must pass the test any candidate passes, against the model without the item
    # (a change that is not significant on its own does not replace one that is)
    d_r = rest_w - c_w
    if not (_paired_test(d_r)[1] < alpha and d_r.sum() >= min_gain * max(rest_w.sum(), 1e-12)):
        return None
    if model.size > 1 or extra:  # what the replacement leaves redundant goes
        trial = _eliminate(trial, est, val, alpha, min_gain)
        c_w = trial.window().costs(trial.y(val)[None], val)[0]
    _, p_worse = _paired_test(c_w - cost_w)
    as_good = c_w.sum() <= 1.02 * cost and not p_worse < alpha  # explains the data as well (within 2 %)
    if extra:  # groups in place of an effect: only when they explain the data at least as well
        ok = replaces_effect and trial.size <= model.size + extra and c_w.sum() <= cost and not p_worse < alpha
    else:  # simpler and as good; or an effect that a parameter change explains as well (then it is not named)
        simpler = as_good and (trial.size < model.size or (trial.size == model.size and replaces_effect))
        ok = simpler or (trial.size <= model.size and c_w.sum() < 0.99 * cost)
    return ((trial.size, float(c_w.sum())), trial) if ok else None


def _eliminate(model: _Model, est: np.ndarray, val: np.ndarray, alpha: float, min_gain: float) -> _Model:
    """Backward elimination: an accepted group or effect that the others (the groups refitted) explain as
    well is taken out; the weakest first, until every one left is needed. With too few validation windows
    for their test to pass whatever the data (four or fewer: p >= 0.0625), a term is needed when it passes
    over both folds, the test it was accepted by (else every term but one would go)."""
    too_few = 0.5 ** val.size >= alpha
    while model.size > 1:
        cost = model.window().costs(model.y(val)[None], val)[0]
        worst = None
        on_val = None  # everything fitted on the validation windows, for a second fold
        for item in [*model.groups, *(c for c, _, _ in model.effects)]:
            m = _without(model, item, est)
            d = m.window().costs(m.y(val)[None], val)[0] - cost
            rel = float(d.sum() / max(cost.sum(), 1e-12))
            _, p_val = _paired_test(d)
            if too_few and not p_val < alpha and rel >= min_gain:
                if on_val is None:
                    on_val = _polish(model, val)
                d_est = m.window().costs(m.y(est)[None], est)[0] - on_val.window().costs(on_val.y(est)[None], est)[0]
                p_val = _paired_test(np.r_[d, d_est])[1]
            if not (p_val < alpha and rel >= min_gain) and (worst is None or rel < worst[0]):
                worst = (rel, m)
        if worst is None:
            break
        model = worst[1]
    return model


def _final_refit(model: _Model, every: np.ndarray, alpha: float) -> tuple[_Model, np.ndarray, list[str]]:
    """Everything selected refitted together on every window (each effect's parameters by its grids,
    then the groups' factors and the effects' continuous parameters in one least-squares fit); a group
    whose factors are not significantly off the nominal values (window-clustered Wald test) is dropped
    and the rest refitted."""
    dropped: list[str] = []
    cov = np.zeros((0, 0))
    while True:
        model.refit_parameters(every)
        model.regrid_effects(every)  # the grids first (whole-sample delays have no gradient)
        fit = model.refit_parameters(every, effects=True)
        weak = [f"{c.effect}:{c.channel}" for c, p, _e in model.effects if not _beyond_limits(p)]
        if weak:  # refitted to within its detection limit: no effect after all
            dropped += weak
            model.effects = [t for t in model.effects if _beyond_limits(t[1])]
            continue
        if not model.groups:
            break
        cov = _covariance(fit, every.size)
        keep, j = [], 0
        for g in model.groups:
            k = len(g.free)
            sl = slice(j, j + k)
            j += k
            x = fit.x[sl]
            if np.max(np.abs(x)) > PARAMETER_DETECTION_LOG and _wald_p(x, cov[sl, sl]) < alpha:
                keep.append(g)
            else:
                dropped.append(g.name)
        if len(keep) == len(model.groups):
            break
        model.groups = keep
        model.logf = {n: v for n, v in model.logf.items() if any(n in names for g in keep for names in g.free)}
        cov = np.zeros((0, 0))
        if not keep and not model.effects:
            break
    return model, cov, dropped


def _gain(model_y_wo: np.ndarray, win: _Windows, val: np.ndarray, y_ext: np.ndarray,
          fit_ext: dict[str, float]) -> tuple[dict[str, float], float, int]:
    fit_wo = _fits(win, model_y_wo, val)
    cost_wo = win.costs(model_y_wo[None], val)[0]
    cost_w = win.costs(y_ext[None], val)[0]
    _, p_val = _paired_test(cost_wo - cost_w)
    return {o: round(fit_ext[o] - fit_wo[o], 2) for o in OUTPUTS}, p_val, int(np.sum(cost_wo > cost_w))


def _effect_findings(model: _Model, val: np.ndarray, y_ext: np.ndarray, fit_ext: dict[str, float], y_nom: np.ndarray) -> list[Finding]:
    out = []
    win = model.win0
    for cand, p, eff in model.effects:
        m = model.copy()
        m.effects = [t for t in m.effects if t[2] is not eff]
        y_wo = m.y(val) if (m.effects or m.groups) else y_nom
        gain, p_val, better_in = _gain(y_wo, win, val, y_ext, fit_ext)
        better = max(gain, key=gain.get)
        pars = {k: {"value": round(v, 6), "unit": UNITS.get(k, "")} for k, v in p.items()}
        text = (f"{cand.effect} on {cand.channel} ({', '.join(f'{k} = {v:.4g}' for k, v in p.items())}) raises the "
                f"validation fit of {better} by {gain[better]:.1f} points; lower error in "
                f"{better_in} of {val.size} validation windows (p = {p_val:.1g})")
        if isinstance(eff, DeadZone) and (inside := _inside_share(win, eff.i, p["threshold_v"])) < DEAD_ZONE_MIN_INSIDE:
            text += (f"; the {cand.channel} voltage is inside the dead zone in {100 * inside:.2g} % of the samples: the data "
                     f"shows only a voltage offset of {p['threshold_v']:.3g} V (less thrust at the voltages it has), not a threshold; "
                     "a thrust curve that differs at these voltages, or at a single hover a heavier beam, can look the same")
        out.append(Finding(cand.effect, cand.channel, pars, gain, text, p_val))
    return out


def _group_findings(model: _Model, cov: np.ndarray, val: np.ndarray, y_ext: np.ndarray, fit_ext: dict[str, float],
                    y_nom: np.ndarray, alpha: float) -> list[Finding]:
    """One finding per accepted group; groups whose factors the data cannot tell apart (correlation of
    the estimates above 0.9) are one finding that says so."""
    if not model.groups:
        return []
    index, j = {}, 0
    for g in model.groups:
        index[g.name] = list(range(j, j + len(g.free)))
        j += len(g.free)
    sd = np.sqrt(np.maximum(np.diag(cov), 1e-30))
    corr = cov / np.outer(sd, sd)
    x = model.x

    def alone(g: ParameterGroup) -> bool:  # the group's own factors off the nominal ones, whatever the others are
        i = index[g.name]
        return _wald_p(x[i], cov[np.ix_(i, i)]) < alpha

    def confused(a: ParameterGroup, b: ParameterGroup) -> bool:
        return np.max(np.abs(corr[np.ix_(index[a.name], index[b.name])])) > 0.9 and not (alone(a) and alone(b))

    clusters: list[list[ParameterGroup]] = []
    for g in model.groups:
        home = next((c for c in clusters if any(confused(g, o) for o in c)), None)
        if home is None:
            clusters.append([g])
        else:
            home.append(g)
    base = model.win0.params.as_dict()
    out = []
    for cluster in clusters:
        m = model.at_nominal(cluster)
        m.groups = [g for g in m.groups if g not in cluster]
        y_wo = m.y(val) if (m.effects or m.groups) else y_nom
        gain, p_val, better_in = _gain(y_wo, model.win0, val, y_ext, fit_ext)
        pars, edge = {}, []
        for g in cluster:
            for i, tup in zip(index[g.name], g.free):
                for n in tup:
                    ci = _ci95(base[n], x[i], sd[i])
                    pars[n] = {"value": float(f"{base[n] * math.exp(x[i]):.6g}"), "nominal": base[n],
                               "ci95": [float(f"{v:.6g}") for v in ci] if ci else None, "unit": PARAMETER_UNITS[n]}
                    if abs(x[i]) > 0.99 * PARAMETER_BOUND_LOG:
                        edge.append(n)
        better = max(gain, key=gain.get)
        change = ", ".join(f"{n} {v['value']:.4g} (nominal {v['nominal']:.4g}, 95 % "
                           + (f"{v['ci95'][0]:.4g}..{v['ci95'][1]:.4g})" if v["ci95"] else "not bounded by the data)")
                           for n, v in pars.items())
        what = " and ".join(g.name.replace("_", " ") for g in cluster)
        text = f"{what}: {change} raises the validation fit of {better} by {gain[better]:.1f} points; lower error in " \
               f"{better_in} of {val.size} validation windows (p = {p_val:.1g})"
        if edge:
            text += (f"; {', '.join(edge)} ended at the search's bound (x/÷ {math.exp(PARAMETER_BOUND_LOG):g} of the nominal value): "
                     "the kind of change is indicated, the value is not a physical estimate")
        if len(cluster) > 1:
            r = max(float(np.max(np.abs(corr[np.ix_(index[a.name], index[b.name])]))) for a in cluster for b in cluster if a is not b)
            text += f"; the data cannot tell these groups apart (correlation of the estimates {r:.2f}): one finding"
        out.append(Finding("parameter", cluster[0].channel, pars, gain, text, p_val, group="+".join(g.name for g in cluster),
                           at_bound=edge))
    return out


def _inside_share(win: _Windows, rotor: int, threshold_v: float) -> float:
    """Share of the windows' samples with the voltage of rotor column ``rotor`` (a dead zone's ``i``) below
    ``threshold_v`` (V) in size: where a dead zone shows as a dead zone; above it throughout, it acts as a
    voltage offset."""
    return float(np.mean(np.abs(win.u[win.idx][..., rotor]) < threshold_v))


def _beyond_limits(p: dict[str, float]) -> bool:
    """The fitted parameters depart from "no effect" by at least the detection limit."""
    for name, v in p.items():
        neutral, limit = DETECTION_LIMITS.get(name, (None, None))
        if neutral is not None and abs(v - neutral) <= limit:
            return False
    return True


def _paired_test(d: np.ndarray) -> tuple[float, float]:
    """One-sided Wilcoxon signed-rank test over windows that d (model minus candidate cost per window) is > 0.

    Rank-based: a few windows with a large error (a rotor reversal, a yaw stop) do not swamp the
    others, as they would a t-test's variance.
    """
    if not np.any(d != 0):
        return 0.0, 1.0
    d = np.asarray(d, dtype=float)
    nz = d[d != 0]
    if d.size <= 13 and (nz.size < d.size or np.unique(np.abs(nz)).size < nz.size):
        return _signed_rank_exact(nz)
    res = stats.wilcoxon(d, alternative="greater", zero_method="wilcox")
    return float(res.statistic), float(res.pvalue)


def _signed_rank_exact(nz: np.ndarray) -> tuple[float, float]:
    """The one-sided signed-rank test of the nonzero differences ``nz`` (13 or fewer) with ties: the rank sum
    of the positive ones against all 2^m sign assignments. It is what :func:`scipy.stats.wilcoxon` computes
    there by its permutation test, counted over one array instead of one call per assignment (that took a
    fifth of a diagnosis); the p-values are the same numbers (counts over a power of two; checked against
    SciPy in a test). The ranks are whole or half numbers, so their sums are exact."""
    ranks = stats.rankdata(np.abs(nz), method="average")
    observed = float(np.sum(ranks[nz > 0]))
    m = nz.size
    signs = (np.arange(2 ** m)[:, None] >> np.arange(m)[None, :]) & 1  # every assignment of signs, as bits
    null = signs @ ranks
    return observed, float(np.count_nonzero(null >= observed)) / 2 ** m


def change_point(costs: np.ndarray, t_from: np.ndarray, t_to: np.ndarray, rms_rad: np.ndarray | None = None
                 ) -> dict[str, Any] | None:
    """Where the windows' costs (in time order, from ``t_from`` to ``t_to`` s) jump: the boundary at which every
    window on one side costs at least :data:`CHANGE_COST_RATIO` times more than every one on the other (the
    largest such ratio), or None. A rig changed during its record (a mass put on the beam, a brake applied)
    shows so; a drift grows by degrees, and an effect met in a few windows (a stop, a reversal) is on both
    sides. ``rms_rad`` (windows, outputs) gives each side's RMS range per output."""
    costs = np.asarray(costs, float)
    n, best = costs.size, None
    for k in range(CHANGE_MIN_WINDOWS, n - CHANGE_MIN_WINDOWS + 1):
        before, after = costs[:k], costs[k:]
        up = after.min() / max(before.max(), 1e-300)
        down = before.min() / max(after.max(), 1e-300)
        ratio = max(up, down)
        if ratio >= CHANGE_COST_RATIO and (best is None or ratio > best[0]):
            best = (ratio, k, "rises" if up >= down else "falls")
    if best is None:
        return None
    ratio, k, how = best
    # the change is at the boundary or late inside the last window before it (which it then costs little)
    out: dict[str, Any] = {"at_s": round(float(t_from[k]), 2), "last_window_before_s": [round(float(t_from[k - 1]), 2),
                           round(float(t_to[k - 1]), 2)], "error": how, "cost_ratio": round(float(ratio), 1),
                           "windows_before": k, "windows_after": n - k}
    if rms_rad is not None:
        out["rms_rad"] = {side: {o: [round(float(v), 4) for v in (r[:, i].min(), r[:, i].max())] for i, o in enumerate(OUTPUTS)}
                          for side, r in (("before", rms_rad[:k]), ("after", rms_rad[k:]))}
    return out


def _departures(win: _Windows, y_nom: np.ndarray, windows: np.ndarray, noise: dict[str, float]) -> list[dict[str, Any]]:
    """Where the nominal model departs most: the worst validation windows with their operating region."""
    out = []
    for k, w in enumerate(windows):
        sel = win.idx[w]
        rms_w = _rms(win, y_nom[k:k + 1], windows[k:k + 1])
        for i, name in enumerate(OUTPUTS):
            rms = rms_w[i]
            u = win.ds.u[sel]
            region = []
            if np.any(u[:, 0] < -0.05) or np.any(u[:, 1] < -0.05):
                region.append("backward rotation")
            if np.mean(np.abs(u) < 0.5) > 0.5:
                region.append("small voltages")
            if np.max(np.abs(win.ds.y[sel, 1])) > 1.0:
                region.append("large yaw")
            out.append({"output": name, "from_s": round(float(win.ds.t[sel[0]]), 2), "to_s": round(float(win.ds.t[sel[-1]]), 2),
                        "rms_rad": round(rms, 5), "noise_rad": round(noise[name], 5), "region": ", ".join(region) or "nominal range"})
    out.sort(key=lambda r: -r["rms_rad"] / max(r["noise_rad"], 1e-4))
    return out[:8]


def calibrate(ds: Dataset, params: ModelParams | None = None, *, window_s: float = 5.0, names: tuple[str, ...] = CALIBRATED,
              starts: int = 4, bound_factor: float = 100.0, seed: int = 0, whole: bool = False, lock_pitch: bool = False,
              lock_yaw: bool = False, progress: bool = False) -> tuple[ModelParams, dict[str, Any]]:
    """Grey-box calibration of the nominal parameters to a rig: every parameter of ``names`` at once, by
    least squares on the windowed simulation error of the estimation windows (log factors within
    1/``bound_factor``..``bound_factor``; the sign of ``kc`` tried both ways), from ``starts`` starting
    points; returns the calibrated set and a record (fits before and after, 95 % intervals, values at a
    bound). A calibration that does not lower the error keeps the given parameters and says so.
    With ``whole``, the error is that of one simulation over the whole record from its first state
    (an open-loop record; no validation windows and no intervals then)."""
    params = params or default_params()
    if whole:
        win = _Windows(ds, params, 0.0, lock_pitch, lock_yaw, starts=np.array([0]), length=ds.t.size)
        est = val = np.array([0])
    else:
        win = _Windows(ds, params, window_s, lock_pitch, lock_yaw)
        est, val = np.arange(0, win.starts.size, 2), np.arange(1, win.starts.size, 2)
    w = win.starts.size
    if est.size < 3 and not whole:
        raise ValueError(f"{ds.report.source}: too short to calibrate ({w} windows of {window_s:g} s)")
    base = params.as_dict()
    free = [(n,) for n in names if base[n] != 0.0]
    rng = np.random.default_rng(seed)
    bound = math.log(bound_factor)
    before_cost = float(win.costs(win.simulate([], 1, est), est).sum())
    runs = []
    for sign in ([1.0, -1.0] if any(n in SIGNED for (n,) in free) else [1.0]):
        p_s = params.replace(**{n: -base[n] for (n,) in free if n in SIGNED}) if sign < 0 else params
        win_s = win if sign > 0 else _Windows(ds, p_s, window_s, lock_pitch, lock_yaw, starts=win.starts, length=win.L)
        for s in range(starts):
            x0 = np.zeros(len(free)) if s == 0 else rng.uniform(-1.0, 1.0, len(free))
            fit = _lsq(win_s, [], est, free, x0, bound=bound, max_nfev=60)
            runs.append((fit.cost, sign, s, fit, p_s))
            if progress:
                print(f"  calibration start {len(runs)} (kc sign {'+' if sign > 0 else '-'}, {'nominal' if s == 0 else 'random'}): "
                      f"cost {fit.cost:.4g} (nominal {before_cost:.4g})", flush=True)
    cost, sign, _s, fit, p_s = min(runs, key=lambda r: r[0])
    diverged = not cost < before_cost
    start_values = p_s.as_dict()
    values = dict(base) if diverged else {**start_values, **{n: start_values[n] * math.exp(v) for n, v in fit.log_factors().items()}}
    calibrated = params_from_mapping(values, source=f"calibrated to {ds.report.source}")
    cov = _covariance(fit, est.size)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    win_c = _Windows(ds, calibrated, window_s, lock_pitch, lock_yaw, starts=win.starts, length=win.L)
    before = _fits(win, win.simulate([], 1, val)[0], val)
    after = _fits(win_c, win_c.simulate([], 1, val)[0], val)
    at_bound = [n for (n,), b in zip(free, fit.at_bound) if b]
    parameters = {}
    for i, (n,) in enumerate(free):
        v0 = start_values[n]
        parameters[n] = {"nominal": base[n], "calibrated": values[n], "unit": PARAMETER_UNITS[n],
                         "ci95": _ci95(v0, fit.x[i], sd[i]) if not (diverged or whole) else None,
                         "at_bound": n in at_bound}
    status = "diverged" if diverged else ("at_bound" if at_bound else "converged")
    message = {"diverged": "the least-squares fit did not lower the error of the given parameters: they are kept",
               "at_bound": f"{', '.join(at_bound)} ended at a bound of the search (x/÷ {bound_factor:g}): the model's structure "
                           "may not be the rig's, and these values are not physical estimates",
               "converged": "every parameter inside its bounds"}[status]
    where = "one simulation of the whole record" if whole else "the estimation windows"
    record = {"method": f"least squares (scipy.optimize.least_squares, trf) on {where}, all {len(free)} "
                        f"parameters at once, {len(runs)} starts", "status": status, "message": message,
              "parameters": parameters, "cost_nominal": before_cost, "cost_calibrated": cost, "at_bound": at_bound,
              "starts": [{"kc_sign": r[1], "start": r[2], "cost": r[0]} for r in runs],
              "fit_before": {k: round(v, 2) for k, v in before.items()}, "fit_after": {k: round(v, 2) for k, v in after.items()}}
    return calibrated, record


def _ci95(value: float, log_factor: float, sd: float) -> list[float] | None:
    """The 95 % interval of ``value * exp(log_factor)`` from the standard deviation of the log factor;
    None when the data do not bound it (beyond a factor of 1e4 either way)."""
    half = float(stats.norm.ppf(0.975)) * sd
    if not math.isfinite(half) or half > math.log(1e4):
        return None
    return [value * math.exp(log_factor - half), value * math.exp(log_factor + half)]


def pure_simulation_rms(ds: Dataset, params: ModelParams | None = None, effects: list[Effect] | None = None, *,
                        lock_pitch: bool = False, lock_yaw: bool = False) -> dict[str, float]:
    """RMS error (rad) of one simulation over the whole record from its first measured state (no
    windows): what a model predicts of an experiment it is only given the inputs of."""
    win = _Windows(ds, params or default_params(), 0.0, lock_pitch, lock_yaw, starts=np.array([0]), length=ds.t.size)
    y = win.simulate(list(effects or []), 1, np.array([0]))[0, 0]
    return {name: float(np.sqrt(np.mean((ds.y[:, i] - y[:, i]) ** 2))) for i, name in enumerate(OUTPUTS)}
