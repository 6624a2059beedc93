"""Grey-box calibration of the nominal parameters to a rig (:func:`calibrate`), and what a model
predicts of a whole record it is only given the inputs of (:func:`pure_simulation_rms`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trms_identification.datasets import Dataset
from trms_sim.effects import Effect
from trms_sim.params import PARAMETER_UNITS, ModelParams, default_params, params_from_mapping

from .fitting import covariance, lsq
from .statistics import ci95
from .windows import OUTPUTS, Windows, fits

__all__ = ["CALIBRATED", "calibrate", "pure_simulation_rms"]

#: Parameters the grey-box calibration fits. The motor gains k stay (degenerate with b1, b2), and so do
#: the inertias I1, I2: each axis's equation divided by a constant moves the same, so only torques per
#: inertia can be told from motion; the inertias come from the nominal set or a tape measure and a
#: scale (:mod:`trms_sim.first_principles`).
CALIBRATED = ("T11", "T21", "b1", "a1", "Mg", "B1psi", "B2psi", "b2", "a2", "B1phi", "B2phi", "kc", "Kgy")
SIGNED = ("kc",)  # the direction of the cross reaction differs between rigs


def calibrate(ds: Dataset, params: ModelParams | None = None, *, window_s: float = 5.0, names: tuple[str, ...] = CALIBRATED,
              starts: int = 4, bound_factor: float = 100.0, seed: int = 0, whole: bool = False, lock_pitch: bool = False,
              lock_yaw: bool = False, progress: bool = False) -> tuple[ModelParams, dict[str, Any]]:
    """Grey-box calibration of the nominal parameters to a rig.

    Every parameter of ``names`` at once, by least squares on the windowed simulation error of the
    estimation windows (log factors within 1/``bound_factor``..``bound_factor``; the sign of ``kc``
    tried both ways), from ``starts`` starting points. A calibration that does not lower the error keeps
    the given parameters and says so. With ``whole``, the error is that of one simulation over the whole
    record from its first state (an open-loop record; no validation windows and no intervals then).

    Returns
    -------
    (ModelParams, dict)
        The calibrated set, and a record: method, status (``converged``, ``at_bound``, ``diverged``) and
        message, each parameter's nominal and calibrated value with its 95 % interval, fits before and after.

    Examples
    --------
    >>> import numpy as np
    >>> from trms_identification.datasets import from_columns
    >>> from trms_sim import default_params, simulate
    >>> true = default_params().replace(Mg=0.36)
    >>> u = np.column_stack([np.repeat(np.random.default_rng(2).uniform(0.2, 1.5, 40), 100), np.zeros(4000)])
    >>> tr = simulate(u, 0.01, params=true, lock_yaw=True)
    >>> ds = from_columns("example", {"t": tr.t[:-1], "u_main": u[:, 0], "u_tail": u[:, 1], "pitch": tr.pitch[:-1], "yaw": tr.yaw[:-1]})
    >>> cal, record = calibrate(ds, names=("Mg",), starts=1, lock_yaw=True)
    >>> round(cal.Mg, 3), record["status"]
    (0.36, 'converged')
    """
    params = params or default_params()
    if whole:
        win = Windows(ds, params, 0.0, lock_pitch, lock_yaw, starts=np.array([0]), length=ds.t.size)
        est = val = np.array([0])
    else:
        win = Windows(ds, params, window_s, lock_pitch, lock_yaw)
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
        win_s = win if sign > 0 else win.at(p_s)
        for s in range(starts):
            x0 = np.zeros(len(free)) if s == 0 else rng.uniform(-1.0, 1.0, len(free))
            fit = lsq(win_s, [], est, free, x0, bound=bound, max_nfev=60)
            runs.append((fit.cost, sign, s, fit, p_s))
            if progress:
                print(f"  calibration start {len(runs)} (kc sign {'+' if sign > 0 else '-'}, {'nominal' if s == 0 else 'random'}): "
                      f"cost {fit.cost:.4g} (nominal {before_cost:.4g})", flush=True)
    cost, sign, _s, fit, p_s = min(runs, key=lambda r: r[0])
    diverged = not cost < before_cost
    start_values = p_s.as_dict()
    values = dict(base) if diverged else {**start_values, **{n: start_values[n] * math.exp(v) for n, v in fit.log_factors().items()}}
    calibrated = params_from_mapping(values, source=f"calibrated to {ds.report.source}")
    cov = covariance(fit, est.size)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    win_c = win.at(calibrated)
    before = fits(win, win.simulate([], 1, val)[0], val)
    after = fits(win_c, win_c.simulate([], 1, val)[0], val)
    at_bound = [n for (n,), b in zip(free, fit.at_bound) if b]
    parameters = {}
    for i, (n,) in enumerate(free):
        v0 = start_values[n]
        parameters[n] = {"nominal": base[n], "calibrated": values[n], "unit": PARAMETER_UNITS[n],
                         "ci95": ci95(v0, fit.x[i], sd[i]) if not (diverged or whole) else None,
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


def pure_simulation_rms(ds: Dataset, params: ModelParams | None = None, effects: list[Effect] | None = None, *,
                        lock_pitch: bool = False, lock_yaw: bool = False) -> dict[str, float]:
    """RMS error (rad) of one simulation over the whole record from its first measured state (no
    windows): what a model predicts of an experiment it is only given the inputs of."""
    win = Windows(ds, params or default_params(), 0.0, lock_pitch, lock_yaw, starts=np.array([0]), length=ds.t.size)
    y = win.simulate(list(effects or []), 1, np.array([0]))[0, 0]
    return {name: float(np.sqrt(np.mean((ds.y[:, i] - y[:, i]) ** 2))) for i, name in enumerate(OUTPUTS)}
