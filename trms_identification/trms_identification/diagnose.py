"""Discrepancy diagnosis: where the nominal model departs from measured data, which physical effect
of the vocabulary (shared/spec/trms-model.md) explains it, with what parameters, and how much better
the extended model predicts.

Simulation scheme: *windows re-initialised from the measured state*. The record is cut into windows
of ``window_s`` (5 s); each window is simulated from the measured pitch, yaw and their rates (the
record's rate columns, or a Savitzky-Golay derivative), with the rotor states given by the rotor
dynamics (linear in the input the rotors see) integrated exactly over the whole record. A single
open-loop replay of a long record is meaningless (yaw integrates, pitch is lightly damped); windows
keep every stretch informative and make the windows the independent units of the statistics.

Split: windows alternate between estimation (even) and validation (odd). Each candidate (an effect
on a channel, its parameters on a grid and a finer grid around the best) is fitted on the estimation
windows. It is accepted when, on the validation windows, it lowers the normalised squared error in
a one-sided Wilcoxon signed-rank test over windows at level ``alpha`` (the window, not the sample,
is the unit: output-error residuals are correlated within a window, so a sample-level F-test would
be invalid), by at least ``min_gain`` of the error of the model so far, with parameters beyond the detection
limits of :data:`DETECTION_LIMITS` (a dead zone of 0.01 V only soaks up other errors). Once the
effects are selected, their parameters are refitted in turn on all windows; the reported gains are
validation-window fits with and without each effect. Accepted candidates are added one at a time (forward
selection, up to ``max_effects``), the next ones tested on top of them; the accepted set is then
refitted in turn.

The first windows (three of the slowest rotor time constants) are left out, unless the record starts
with the rig held still under constant voltages: the rotor states at the record's start are taken
as the steady state of its first voltages. Forward selection stops when the
validation error of the model so far is within ``noise_factor`` times the data's noise.

Verdicts: ``explained`` (at least one effect accepted), ``none`` (nothing accepted and the nominal
model's validation error is within ``noise_factor`` times the data's noise), ``unexplained`` (nothing
accepted, error above the noise), ``not_identifiable`` (too few windows, or no rotor excited).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal, stats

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
from trms_sim.params import ModelParams, default_params, params_from_mapping

__all__ = ["Candidate", "Finding", "Diagnosis", "CALIBRATED", "calibrate", "candidates", "diagnose", "noise_level"]

#: Parameters the grey-box calibration fits (the motor gains k stay: they are degenerate with b1, b2).
CALIBRATED = ("T11", "T21", "b1", "a1", "Mg", "B1psi", "I1", "b2", "a2", "B1phi", "B2phi", "I2", "kc", "Kgy")
SIGNED = ("kc",)  # the direction of the cross reaction differs between rigs

OUTPUTS = ("pitch", "yaw")
NOISE_FLOOR_RAD = 1e-4
#: Smallest departure from "no effect" that is taken as an effect (below it a fit only soaks up other errors).
DETECTION_LIMITS = {"threshold_v": (0.0, 0.05), "backward_gain": (1.0, 0.1), "width_v": (0.0, 0.05), "delay_s": (0.0, 0.03),
                    "stiffness_nm_per_rad": (0.0, 0.005), "limit_rad": (None, None), "drift_per_min": (0.0, 0.02),
                    "offset_rad": (0.0, 0.01), "gain": (1.0, 0.1), "rest_rad": (None, None)}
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


class _Windows:
    """The windowed simulation of one dataset (see the module docstring)."""

    def __init__(self, ds: Dataset, params: ModelParams, window_s: float, lock_pitch: bool, lock_yaw: bool,
                 starts: np.ndarray | None = None) -> None:
        self.ds, self.params, self.lock_pitch, self.lock_yaw = ds, params, lock_pitch, lock_yaw
        self.L = max(10, round(window_s / ds.dt))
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

    def rotor_states(self, u_eff: np.ndarray) -> np.ndarray:
        """(P, N, 3) exact rotor/cross-filter states for inputs (P, N, 2) held per sample, from the steady state of u[0]."""
        p, dt = self.params, self.ds.dt
        out = np.empty((*u_eff.shape[:2], 3))
        for col, (k, T1, T0) in enumerate(((p.k1, p.T11, p.T10), (p.k2, p.T21, p.T20))):
            a, b = k / T1, T0 / T1
            num, den, _ = signal.cont2discrete(([a], [1.0, b]), dt, method="zoh")
            v = u_eff[:, :, col]
            ss = (a / b) * v[:, :1]
            out[:, :, col] = ss + signal.lfilter(np.squeeze(num), den, v - v[:, :1], axis=1)
        # x_cross follows tau_main through 1 / (Tp s + 1): exact for tau_main of the ZOH-driven rotor
        a, b = p.k1 / p.T11, p.T10 / p.T11
        num, den, _ = signal.cont2discrete(([a / p.Tp], np.polymul([1.0, b], [1.0, 1.0 / p.Tp])), dt, method="zoh")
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
            u_eff = np.empty((p_count, n, 2))
            for e in in_fx:
                e.reset()
            for k in range(n):
                uk = np.broadcast_to(self.u[k], (p_count, 2))
                for e in in_fx:
                    uk = e.input_stage(uk, float(self.ds.t[k]))
                u_eff[:, k] = uk
        else:
            u_eff = np.broadcast_to(self.u, (p_count, n, 2))
        rotor_keys = {"k1", "T11", "T10", "k2", "T21", "T20", "Tp"} & set(overrides or {})
        if rotor_keys:  # one rotor model per parameter value
            base = self.params.as_dict()
            rotor = np.empty((p_count, n, 3))
            for i in range(p_count):
                self_params = self.params
                self.params = params_from_mapping({**base, **{k: float(np.asarray(overrides[k])[i]) for k in overrides}})
                rotor[i] = self.rotor_states(u_eff[i:i + 1])[0]
                self.params = self_params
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
                            effects=batch_fx, lock_pitch=self.lock_pitch, lock_yaw=self.lock_yaw, backend="auto" if not batch_fx
                            else "numpy", batch=p_count * w)
        y = tr.y[:, :self.L, :].reshape(p_count, w, self.L, 2)
        return np.where(np.isfinite(y), y, 1e3)

    def costs(self, y: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """(P, Wsel) normalised squared error per window (pitch and yaw weighted by their energy)."""
        e = y - self.y_win[windows][None]
        return np.sum(e ** 2 / self.energy, axis=(2, 3))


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


def diagnose(ds: Dataset, *, params: ModelParams | None = None, window_s: float = 5.0, alpha: float = 0.05,
             min_gain: float = 0.10, max_effects: int = 2, noise_factor: float = 5.0, lock_pitch: bool = False,
             lock_yaw: bool = False, progress: bool = False) -> Diagnosis:
    """Diagnose ``ds`` against the nominal model ``params`` (see the module docstring)."""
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
                         f"of {window_s:g} s; at least 6 are needed", elapsed_s=time.monotonic() - started)
    if not excited:
        return Diagnosis("not_identifiable", [], {}, {}, scheme, split, reason="neither rotor's voltage changes: no excitation",
                         elapsed_s=time.monotonic() - started)
    noise = {name: noise_level(ds.y[:, i]) for i, name in enumerate(OUTPUTS)}
    y_nom_val = win.simulate([], 1, val)[0]
    cost_nom_val = win.costs(y_nom_val[None], val)[0]
    fit_nominal = _fits(win, y_nom_val, val)
    rms_nom = {name: float(np.sqrt(np.mean((win.y_win[val][..., i] - y_nom_val[..., i]) ** 2))) for i, name in enumerate(OUTPUTS)}
    cands = candidates(ds)
    accepted: list[tuple[Candidate, dict[str, float], Effect]] = []
    tested: list[dict[str, Any]] = []
    current_val_cost = cost_nom_val
    pool = cands
    for _round in range(max_effects):
        # stop when what is left is noise (before the first round too: then there is nothing to explain)
        y_cur = win.simulate([e for _, _, e in accepted], 1, val)[0] if accepted else y_nom_val
        rms = [float(np.sqrt(np.mean((win.y_win[val][..., i] - y_cur[..., i]) ** 2))) for i in range(2)]
        if all(r <= noise_factor * noise[o] for r, o in zip(rms, OUTPUTS)):
            break
        results = []
        base = [e for _, _, e in accepted]
        taken = {c.key for c, _, _ in accepted} | {c.effect for c, _, _ in accepted if c.effect in ("yaw_cable", "yaw_stopper")}
        for cand in pool:
            if cand.key in taken or (cand.effect in taken):
                continue
            p, _ = _fit_candidate(win, cand, base, est)
            eff = cand.build(p)
            yv = win.simulate([*base, eff], 1, val)[0]
            cv = win.costs(yv[None], val)[0]
            d = current_val_cost - cv
            rel = float(d.sum() / max(current_val_cost.sum(), 1e-12))
            _, p_val = _paired_test(d)
            results.append((rel, p_val, cand, p, eff, cv, yv))
            tested.append({"effect": cand.effect, "channel": cand.channel, "round": _round + 1,
                           "parameters": {k: round(v, 6) for k, v in p.items()}, "relative_gain": round(rel, 4), "p_value": p_val})
            if progress:
                print(f"  round {_round + 1}: {cand.key:28s} gain {100 * rel:6.1f} %  p = {p_val:.2g}", flush=True)
        ok = [r for r in results if r[1] < alpha and r[0] >= min_gain and _beyond_limits(r[3])]
        if not ok:
            break
        rel, p_val, cand, p, eff, cv, yv = max(ok, key=lambda r: r[0])
        accepted.append((cand, p, eff))
        current_val_cost = cv
        # the next round tries every other candidate on top of this one (one that the first effect's
        # error hid can rank low in this round)
        pool = [r[2] for r in results if r[2] is not cand]
    # the selected effects' parameters, refitted in turn given the others on every window (selection
    # was made on the validation windows above; the final values use all the data)
    every = np.arange(w)
    for i, (cand, _p, _e) in enumerate(accepted):
        others = [e for j, (_, _, e) in enumerate(accepted) if j != i]
        p, _ = _fit_candidate(win, cand, others, every)
        accepted[i] = (cand, p, cand.build(p))
    effects = [e for _, _, e in accepted]
    y_ext_val = win.simulate(effects, 1, val)[0] if effects else y_nom_val
    fit_extended = _fits(win, y_ext_val, val)
    findings = []
    for cand, p, eff in accepted:
        others = [e for e in effects if e is not eff]
        y_wo = win.simulate(others, 1, val)[0] if others else y_nom_val
        fit_wo = _fits(win, y_wo, val)
        cost_wo = win.costs(y_wo[None], val)[0]
        cost_w = win.costs(y_ext_val[None], val)[0]
        _, p_val = _paired_test(cost_wo - cost_w)
        gain = {o: round(fit_extended[o] - fit_wo[o], 2) for o in OUTPUTS}
        better = max(gain, key=gain.get)
        pars = {k: {"value": round(v, 6), "unit": UNITS.get(k, "")} for k, v in p.items()}
        findings.append(Finding(cand.effect, cand.channel, pars, gain,
                                f"{cand.effect} on {cand.channel} ({', '.join(f'{k} = {v:.4g}' for k, v in p.items())}) raises the "
                                f"validation fit of {better} by {gain[better]:.1f} points; lower error in "
                                f"{int(np.sum(cost_wo > cost_w))} of {val.size} validation windows (p = {p_val:.1g})", p_val))
    findings.sort(key=lambda f: -max(f.gain.values()))
    if findings:
        verdict = "explained"
    else:
        within = all(rms_nom[o] <= noise_factor * noise[o] for o in OUTPUTS)
        verdict = "none" if within else "unexplained"
    departures = _departures(win, y_nom_val, val, noise)
    series = {"t": ds.t[win.idx[val]].ravel(), "measured": win.y_win[val].reshape(-1, 2), "nominal": y_nom_val.reshape(-1, 2),
              "extended": y_ext_val.reshape(-1, 2), "u": ds.u[win.idx[val]].reshape(-1, 2)}
    return Diagnosis(verdict, findings, {k: round(v, 2) for k, v in fit_nominal.items()},
                     {k: round(v, 2) for k, v in fit_extended.items()}, scheme, split, tested, "",
                     noise, rms_nom, departures, time.monotonic() - started, effects, series)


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
    res = stats.wilcoxon(d, alternative="greater", zero_method="wilcox")
    return float(res.statistic), float(res.pvalue)


def _departures(win: _Windows, y_nom: np.ndarray, windows: np.ndarray, noise: dict[str, float]) -> list[dict[str, Any]]:
    """Where the nominal model departs most: the worst validation windows with their operating region."""
    out = []
    for k, w in enumerate(windows):
        sel = win.idx[w]
        for i, name in enumerate(OUTPUTS):
            rms = float(np.sqrt(np.mean((win.y_win[w, :, i] - y_nom[k, :, i]) ** 2)))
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


def calibrate(ds: Dataset, params: ModelParams | None = None, *, window_s: float = 5.0, sweeps: int = 2,
              names: tuple[str, ...] = CALIBRATED, lock_pitch: bool = False, lock_yaw: bool = False,
              progress: bool = False) -> tuple[ModelParams, dict[str, Any]]:
    """Grey-box calibration of the nominal parameters to a rig: coordinate-wise search of each of
    ``names`` (factors 1/10..10 of its value, then finer) on the windowed simulation error of the
    estimation windows; returns the calibrated set and a record of the fits before and after."""
    params = params or default_params()
    win = _Windows(ds, params, window_s, lock_pitch, lock_yaw)
    w = win.starts.size
    est, val = np.arange(0, w, 2), np.arange(1, w, 2)
    if est.size < 3:
        raise ValueError(f"{ds.report.source}: too short to calibrate ({w} windows of {window_s:g} s)")
    values = dict(params.as_dict())

    def cost(name: str, candidates: np.ndarray) -> np.ndarray:
        over = {k: np.full(candidates.size, values[k]) for k in names}
        over[name] = candidates
        return win.costs(win.simulate([], candidates.size, est, overrides=over), est).sum(axis=1)

    before = _fits(win, win.simulate([], 1, val)[0], val)
    for sweep in range(sweeps):
        for name in names:
            v0 = values[name]
            factors = np.geomspace(0.1, 10.0, 15)
            for _round in range(3):
                cand = v0 * (np.r_[factors, -factors] if name in SIGNED and _round == 0 and sweep == 0 else factors)
                c = cost(name, cand)
                i = int(np.argmin(c))
                v0 = float(cand[i])
                span = factors[1] / factors[0]
                factors = np.geomspace(1 / span, span, 7)
            values[name] = v0
            if progress:
                print(f"  calibration sweep {sweep + 1}: {name} = {v0:.5g}", flush=True)
    calibrated = params_from_mapping(values, source=f"calibrated to {ds.report.source}")
    win_c = _Windows(ds, calibrated, window_s, lock_pitch, lock_yaw, starts=win.starts)
    after = _fits(win_c, win_c.simulate([], 1, val)[0], val)
    record = {"parameters": {k: {"nominal": params.as_dict()[k], "calibrated": values[k]} for k in names},
              "fit_before": {k: round(v, 2) for k, v in before.items()}, "fit_after": {k: round(v, 2) for k, v in after.items()}}
    return calibrated, record
