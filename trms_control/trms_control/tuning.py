"""Offline tuning of IOPID and FOPID gains by PSO, GA or Nelder-Mead under IAE, ISE, ITAE or ITSE.

The thesis's procedure (ch. 4): close the loop around a linear model of one axis, apply a set-point
step, integrate a criterion of the error over the horizon (60 s elevation, 100 s azimuth), and let
an optimiser search the gains inside bounds (Table 4.1), a failed simulation costing 1e3. Here the
loop is closed with the law the controller nodes run (:class:`trms_control.controller.PIDController`:
the same sample time, Oustaloup filters, derivative filter, output limits and anti-windup) around
the model discretised by zero-order hold, so tuned gains do on the nodes what they did in the search.

The model comes from the thesis (eq. 3.1, 3.2) or is identified from a recorded bag or CSV
(output error, :func:`trms_identification.identify.output_error`), in deviations from the
operating point at the record's start. :func:`tune` returns the gains, every criterion and the step
metrics at them; :func:`controller_parameters` writes them as the controller node's ROS parameters.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import control as ct
import numpy as np

from .controller import ControllerConfig, ControllerConfigError, Mode, PIDController
from .metrics import StepMetrics, iae, integral_criteria, ise, itae, itse, step_metrics
from .optimize import FAILURE_COST, METHODS, OptimResult, search

__all__ = ["CRITERIA", "THESIS_BOUNDS", "DEFAULT_BOUNDS", "LoopModel", "TuningProblem", "TuningResult", "tune",
           "controller_parameters", "parse_bounds", "criterion_rows"]

CRITERIA = ("iae", "ise", "itae", "itse")
_CRITERION = {"iae": iae, "ise": ise, "itae": itae, "itse": itse}
GAINS = ("kp", "ki", "kd")
ORDERS = ("lambda", "mu")
#: Table 4.1 of the thesis (for its models, whose gains are small); orders start above 0 (the law needs them > 0).
THESIS_BOUNDS = {"kp": (0.0, 0.01), "ki": (0.0, 0.1), "kd": (0.0, 0.1), "lambda": (0.01, 2.0), "mu": (0.01, 2.0)}
#: For models in rad per V (identified from the rig or the simulator), gains in V/rad.
DEFAULT_BOUNDS = {"kp": (0.0, 10.0), "ki": (0.0, 10.0), "kd": (0.0, 10.0), "lambda": (0.1, 2.0), "mu": (0.1, 2.0)}


class LoopModel:
    """A linear SISO plant (continuous transfer function) discretised by ZOH at ``dt``, from rest."""

    def __init__(self, plant: ct.TransferFunction, dt: float) -> None:
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise ValueError(f"the plant must be SISO, got {plant.ninputs} inputs and {plant.noutputs} outputs")
        num, den = np.atleast_1d(np.squeeze(plant.num[0][0])), np.atleast_1d(np.squeeze(plant.den[0][0]))
        if len(np.trim_zeros(num, "f")) >= len(np.trim_zeros(den, "f")):
            raise ValueError("the plant must be strictly proper (a measured output cannot react in the same sample)")
        self.plant, self.dt = plant, float(dt)
        sys = ct.c2d(ct.ss(plant), self.dt, method="zoh")
        self.A, self.B, self.C = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C))

    def closed_loop(self, config: ControllerConfig, setpoint: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Outputs y (rad) and controller outputs u (V) of ``n`` samples of a set-point step at t = 0."""
        ctrl = PIDController(config)
        A, B, C = self.A, self.B[:, 0], self.C[0]
        x = np.zeros(A.shape[0])
        y, u = np.empty(n), np.empty(n)
        for k in range(n):
            yk = float(C @ x)
            uk = ctrl.update(setpoint, yk).u
            y[k], u[k] = yk, uk
            x = A @ x + B * uk
            if not math.isfinite(yk) or abs(yk) > 1e6 * (1.0 + abs(setpoint)):
                y[k:], u[k:] = np.nan, np.nan  # diverged
                break
        return y, u


@dataclass(frozen=True)
class TuningProblem:
    """What to tune: the model, the controller kind, the criterion, the step and the search box."""

    model: LoopModel
    mode: str = "iopid"  # iopid (kp, ki, kd) or fopid (kp, ki, kd, lambda, mu)
    criterion: str = "itae"
    horizon_s: float = 60.0
    setpoint: float = 1.0  # step size, rad
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))
    base: ControllerConfig = field(default_factory=lambda: ControllerConfig(derivative_on_measurement=True))

    def __post_init__(self) -> None:
        if self.mode not in ("iopid", "fopid"):
            raise ValueError(f"mode: {self.mode!r} is not 'iopid' or 'fopid'")
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion: {self.criterion!r} is not one of {CRITERIA}")
        if not self.horizon_s > 10 * self.model.dt:
            raise ValueError(f"horizon_s: {self.horizon_s!r} s is too short for the sample time {self.model.dt:g} s")
        if not self.setpoint or not math.isfinite(self.setpoint):
            raise ValueError(f"setpoint: the step must be finite and not 0, got {self.setpoint!r}")
        missing = [n for n in self.names if n not in self.bounds]
        if missing:
            raise ValueError(f"bounds: no range for {missing}")

    @property
    def names(self) -> tuple[str, ...]:
        """The searched parameters, in order."""
        return GAINS + (ORDERS if self.mode == "fopid" else ())

    @property
    def samples(self) -> int:
        return round(self.horizon_s / self.model.dt) + 1

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The search box (lower, upper), in the order of :attr:`names`."""
        lo = np.array([self.bounds[n][0] for n in self.names], float)
        hi = np.array([self.bounds[n][1] for n in self.names], float)
        return lo, hi

    def config(self, x: np.ndarray) -> ControllerConfig:
        """The controller settings at the point x (ControllerConfigError if they are invalid)."""
        values = dict(zip(self.names, (float(v) for v in x)))
        fields_ = {"kp": values["kp"], "ki": values["ki"], "kd": values["kd"], "dt": self.model.dt}
        if self.mode == "fopid":
            fields_.update(mode=Mode.FOPID, lam=values["lambda"], mu=values["mu"])
        else:
            fields_.update(mode=Mode.IOPID, lam=1.0, mu=1.0)
        return replace(self.base, **fields_)

    def response(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Time (s), output (rad) and voltage (V) of the step with the gains x (ControllerConfigError if invalid)."""
        from .batch_loop import closed_loop_linear, law_table

        n = self.samples
        y, u = closed_loop_linear(self.model.A, self.model.B, self.model.C, law_table([self.config(x)]), np.full(n, self.setpoint))
        return np.arange(n) * self.model.dt, y[0], u[0]

    def cost(self, x: np.ndarray) -> float:
        """The criterion of the step's error with the gains x; FAILURE_COST when the loop fails."""
        return float(self.batch_cost(np.asarray(x, float)[None, :])[0])

    def batch_cost(self, X: np.ndarray) -> np.ndarray:
        """The criterion for every row of X (P, len(names)), all loops closed in one compiled call
        (:func:`trms_control.batch_loop.closed_loop_linear`); FAILURE_COST for an invalid or diverging one."""
        from .batch_loop import closed_loop_linear, law_table

        X = np.atleast_2d(np.asarray(X, float))
        configs = []
        for x in X:
            try:
                configs.append(self.config(x))
            except ControllerConfigError:
                configs.append(None)
        laws, ok = law_table(configs, skip_invalid=True)
        if laws is None:
            return np.full(len(X), FAILURE_COST)
        y, _ = closed_loop_linear(self.model.A, self.model.B, self.model.C, laws, np.full(self.samples, self.setpoint))
        t = np.arange(self.samples) * self.model.dt
        cost = criterion_rows(self.criterion, t, (self.setpoint - y) / abs(self.setpoint))
        return np.where(ok & np.all(np.isfinite(y), axis=1), cost, FAILURE_COST)


@dataclass
class TuningResult:
    """Tuned parameters (ROS names), the criteria and step metrics at them, and the search's record."""

    parameters: dict[str, float]
    criteria: dict[str, float]
    metrics: StepMetrics
    optim: OptimResult
    problem: TuningProblem

    @property
    def config(self) -> ControllerConfig:
        return self.problem.config(np.array([self.parameters[n] for n in self.problem.names]))


def tune(problem: TuningProblem, method: str = "pso", *, seed: int = 0, iterations: int = 20, population: int = 20,
         x0: Mapping[str, float] | None = None, progress: Callable[[int], None] | None = None) -> TuningResult:
    """Search the gains (and orders) that minimise the problem's criterion.

    ``iterations`` and ``population`` are PSO's iterations and swarm, GA's generations and
    population (the thesis: 20 of each); Nelder-Mead gets the same number of evaluations,
    ``(iterations + 1) * population``, starting from ``x0`` (default: the box's centre).
    """
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not one of {tuple(METHODS)}")
    lo, hi = problem.box()
    start = None if x0 is None else np.array([x0[n] for n in problem.names], float)
    res = search(method, problem.cost, problem.batch_cost, lo, hi, seed=seed, iterations=iterations, population=population, x0=start,
                 progress=progress)
    t, y, _ = problem.response(res.x)
    e = (problem.setpoint - y) / abs(problem.setpoint)
    criteria = ({k.lower(): v for k, v in integral_criteria(t, e).items()} if np.all(np.isfinite(y))
                else dict.fromkeys(CRITERIA, FAILURE_COST))
    metrics = step_metrics(t, np.nan_to_num(y), setpoint=problem.setpoint)
    params = dict(zip(problem.names, (float(v) for v in res.x)))
    return TuningResult(params, criteria, metrics, res, problem)


def criterion_rows(name: str, t: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Criterion ``name`` of each row of the error E (P, n) over t (n,), trapezoidal as :mod:`trms_control.metrics`."""
    t = np.asarray(t, float) - t[0]
    E = np.asarray(E, float)
    w = {"iae": np.abs(E), "ise": E * E, "itae": t * np.abs(E), "itse": t * E * E}[name]
    return np.trapezoid(w, t, axis=1)


def controller_parameters(result: TuningResult, axis: str) -> dict[str, Any]:
    """The controller node's ROS parameters for the tuned law (``--params-file`` content under ``ros__parameters``)."""
    cfg = result.config
    return {
        "axis": axis, "mode": str(cfg.mode), "kp": cfg.kp, "ki": cfg.ki, "kd": cfg.kd, "lambda": cfg.lam, "mu": cfg.mu,
        "sample_time_s": cfg.dt, "band_low_rad_s": cfg.wb, "band_high_rad_s": cfg.wh, "approximation_order": int(cfg.order),
        "approximation_method": str(cfg.method), "u_min": cfg.u_min, "u_max": cfg.u_max,
        "antiwindup_strategy": str(cfg.antiwindup), "derivative_filter_tf_s": cfg.d_filter_tf,
        "derivative_on_measurement": bool(cfg.derivative_on_measurement),
    }


def parse_bounds(text: str, base: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """``"kp=0:5,mu=0.5:1.5"`` over ``base``; ValueError naming the entry at fault."""
    out = dict(base)
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, rng = item.partition("=")
        lo_s, sep2, hi_s = rng.partition(":")
        if not sep or not sep2 or name not in GAINS + ORDERS:
            raise ValueError(f"bounds: {item!r} is not NAME=LO:HI with NAME one of {GAINS + ORDERS}")
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            raise ValueError(f"bounds: {item!r}: LO and HI must be numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds: {item!r}: need finite LO < HI")
        out[name] = (lo, hi)
    return out
