"""Step-response metrics and integral error criteria, measured on the change from the initial value.

python-control's ``step_info`` and MATLAB's ``stepinfo`` measure rise time and overshoot against
the final value, which is wrong for a step that starts away from zero (pitch rests at an angle):
here every figure is relative to the change ``y_final - y_initial``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["StepMetrics", "step_metrics", "iae", "ise", "itae", "itse", "integral_criteria"]


@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures; times in s from the step, angles in the signal's unit (rad)."""

    rise_time: float  # 10 % to 90 % of the change
    settling_time: float  # from the step until it stays within the band around the final value
    overshoot: float  # percent of the change beyond the final value
    peak: float  # extreme value reached in the direction of the change
    peak_time: float
    steady_state_error: float  # set-point minus final value (nan without a set-point)
    initial_value: float
    final_value: float

    def as_dict(self) -> dict[str, float]:
        """Plain dict (for JSON reports)."""
        return asdict(self)


def _crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time the rising signal x reaches level, linearly interpolated."""
    idx = np.flatnonzero(x >= level)
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    x0, x1 = x[i - 1], x[i]
    return float(t[i - 1] + (level - x0) / (x1 - x0) * (t[i] - t[i - 1]))


def step_metrics(
    t: np.ndarray,
    y: np.ndarray,
    *,
    t_step: float | None = None,
    setpoint: float | None = None,
    final_value: float | None = None,
    settling_band: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
) -> StepMetrics:
    """Metrics of a step response ``y(t)``.

    Parameters
    ----------
    t, y : arrays
        Time (s) and response; samples before ``t_step`` are ignored.
    t_step : float, optional
        When the step was applied (default: ``t[0]``); times are measured from it.
    setpoint : float, optional
        The commanded final value; gives the steady-state error.
    final_value : float, optional
        Final value to measure against (default: the last sample).
    settling_band : float
        Half-width of the settling band as a fraction of the change (0.02 = 2 %).

    Examples
    --------
    >>> t = np.linspace(0, 10, 1001)
    >>> m = step_metrics(t, 0.2 + 0.2 * (1 - np.exp(-t)), setpoint=0.4)
    >>> round(m.rise_time, 2), round(m.overshoot, 2)
    (2.2, 0.0)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 3:
        raise ValueError(f"t and y must be 1-D arrays of the same length >= 3, got {t.shape} and {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y contains NaN or infinite values")
    t0 = float(t[0]) if t_step is None else float(t_step)
    keep = t >= t0 - 1e-12
    t, y = t[keep] - t0, y[keep]
    y0 = float(y[0])
    yf = float(y[-1]) if final_value is None else float(final_value)
    change = yf - y0
    sse = float("nan") if setpoint is None else float(setpoint) - yf
    if change == 0.0:
        return StepMetrics(float("nan"), float("nan"), float("nan"), y0, 0.0, sse, y0, yf)
    s = np.sign(change)
    x = s * (y - y0)  # rising from 0 towards |change|
    mag = abs(change)
    rise = _crossing(t, x, rise_limits[1] * mag) - _crossing(t, x, rise_limits[0] * mag)
    outside = np.flatnonzero(np.abs(y - yf) > settling_band * mag)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == y.size - 1:
        settling = float("nan")  # never settles within the record
    else:
        i = int(outside[-1])
        e0, e1 = abs(y[i] - yf), abs(y[i + 1] - yf)
        band = settling_band * mag
        settling = float(t[i] + (e0 - band) / (e0 - e1) * (t[i + 1] - t[i])) if e0 != e1 else float(t[i + 1])
    ip = int(np.argmax(x))
    overshoot = max(0.0, (x[ip] - mag) / mag * 100.0)
    return StepMetrics(rise, settling, overshoot, float(y[ip]), float(t[ip]), sse, y0, yf)


def _prepare(t, e) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    if t.shape != e.shape or t.ndim != 1:
        raise ValueError(f"t and e must be 1-D arrays of the same length, got {t.shape} and {e.shape}")
    return t - t[0], e


def iae(t, e) -> float:
    """Integral of the absolute error, int |e| dt (trapezoidal)."""
    t, e = _prepare(t, e)
    return float(np.trapezoid(np.abs(e), t))


def ise(t, e) -> float:
    """Integral of the squared error, int e^2 dt."""
    t, e = _prepare(t, e)
    return float(np.trapezoid(e * e, t))


def itae(t, e) -> float:
    """Integral of time times the absolute error, int t |e| dt (t from the first sample)."""
    t, e = _prepare(t, e)
    return float(np.trapezoid(t * np.abs(e), t))


def itse(t, e) -> float:
    """Integral of time times the squared error, int t e^2 dt."""
    t, e = _prepare(t, e)
    return float(np.trapezoid(t * e * e, t))


def integral_criteria(t, e) -> dict[str, float]:
    """All four criteria: ``{"IAE", "ISE", "ITAE", "ITSE"}``."""
    return {"IAE": iae(t, e), "ISE": ise(t, e), "ITAE": itae(t, e), "ITSE": itse(t, e)}
