"""Tuning both axes on the nonlinear TRMS model: coupling, trim, decoupling, corrected parameters, effects.

The linear tuning (:mod:`trms_control.tuning`) tunes one axis around a transfer function. Here the
loop is the graph's: the pitch and yaw controllers as the nodes run them (pitch trim, derivative on
the measurement, the yaw decoupling ``-k u_main`` from the last main command) around the nonlinear
model (RK4 at the controllers' sample time, both axes and their coupling), optionally with the
corrected parameters and the in-equation effects of a diagnosed ``extended.yaml``. A profile of
set-point steps in both directions on both axes; the criterion is the sum over both axes of the
chosen integral of the error relative to each step, plus penalties for overshoot beyond
``overshoot_limit_pct`` and for a yaw excursion beyond ``disturbance_limit_rad`` while the yaw
set-point holds (the pitch steps throw yaw off through the coupling). A whole swarm or population is
one compiled call (:func:`trms_control.batch_loop.closed_loop_nonlinear`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .batch_loop import closed_loop_nonlinear, law_table
from .controller import ControllerConfig, ControllerConfigError, Mode, _trim_voltage
from .optimize import FAILURE_COST, METHODS, OptimResult, search
from .tuning import CRITERIA, DEFAULT_BOUNDS

__all__ = ["StepProfile", "DEFAULT_PROFILE", "NonlinearProblem", "NonlinearResult", "tune_nonlinear", "profile_metrics"]


@dataclass(frozen=True)
class StepProfile:
    """Set-point steps per axis: ``(t_s, value_rad)`` pairs, the value held from t on (0 before the first)."""

    pitch: tuple[tuple[float, float], ...]
    yaw: tuple[tuple[float, float], ...]
    horizon_s: float

    def series(self, axis: str, t: np.ndarray) -> np.ndarray:
        """The set-point (rad) at the times t (s)."""
        r = np.zeros_like(t)
        for t0, v in getattr(self, axis):
            r[t >= t0 - 1e-9] = v
        return r


#: Steps up and down on both axes, pitch and yaw apart so that each one's coupling into the other shows.
DEFAULT_PROFILE = StepProfile(pitch=((2.0, 0.2), (45.0, 0.0)), yaw=((20.0, 0.5), (65.0, -0.3)), horizon_s=90.0)


@dataclass(frozen=True)
class NonlinearProblem:
    """Pitch and yaw laws (and the decoupling gain) to tune on the nonlinear model."""

    params: Any = None  # ModelParams (None: the Feedback 33-220 set)
    effects: Sequence[Any] = ()
    pitch_mode: str = "fopid"
    yaw_mode: str = "iopid"
    criterion: str = "itae"
    profile: StepProfile = DEFAULT_PROFILE
    dt: float = 0.01
    substeps: int = 1
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=lambda: {**DEFAULT_BOUNDS, "yaw_decoupling": (0.0, 2.0)})
    overshoot_limit_pct: float = 10.0
    disturbance_limit_rad: float = 0.1
    penalty: float = 10.0  # criterion units per 100 % of overshoot beyond the limit / per rad beyond the disturbance limit
    tune_decoupling: bool = True
    base_pitch: ControllerConfig = field(default_factory=lambda: ControllerConfig(derivative_on_measurement=True))
    base_yaw: ControllerConfig = field(default_factory=lambda: ControllerConfig(derivative_on_measurement=True))

    def __post_init__(self) -> None:
        for name, mode in (("pitch_mode", self.pitch_mode), ("yaw_mode", self.yaw_mode)):
            if mode not in ("iopid", "fopid"):
                raise ValueError(f"{name}: {mode!r} is not 'iopid' or 'fopid'")
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion: {self.criterion!r} is not one of {CRITERIA}")
        missing = [n for n in self.names if n.split(".")[1] not in self.bounds]
        if missing:
            raise ValueError(f"bounds: no range for {missing}")
        for name, (lo, hi) in self.bounds.items():
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"bounds: {name} needs finite low < high, got {lo}, {hi}")
            if name in ("lambda", "mu") and not (0 < lo and hi <= 2):
                raise ValueError(f"bounds: {name} must lie in (0, 2], got {lo}..{hi}")
            if name in ("kp", "ki", "kd", "yaw_decoupling") and lo < 0:
                raise ValueError(f"bounds: {name} must not be negative, got {lo}")

    @property
    def names(self) -> tuple[str, ...]:
        """The searched parameters, ``axis.name``."""
        out = []
        for axis, mode in (("pitch", self.pitch_mode), ("yaw", self.yaw_mode)):
            out += [f"{axis}.{n}" for n in ("kp", "ki", "kd")]
            if mode == "fopid":
                out += [f"{axis}.lambda", f"{axis}.mu"]
        if self.tune_decoupling:
            out.append("yaw.yaw_decoupling")
        return tuple(out)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self.bounds[n.split(".")[1]][0] for n in self.names])
        hi = np.array([self.bounds[n.split(".")[1]][1] for n in self.names])
        return lo, hi

    def _params(self) -> Any:
        from trms_sim.params import default_params

        return self.params if self.params is not None else default_params()

    def configs(self, x: np.ndarray) -> tuple[ControllerConfig, ControllerConfig]:
        """The pitch and yaw settings at x (ControllerConfigError if invalid)."""
        p = self._params()
        v = dict(zip(self.names, (float(a) for a in x)))
        out = []
        for axis, mode, base in (("pitch", self.pitch_mode, self.base_pitch), ("yaw", self.yaw_mode, self.base_yaw)):
            f: dict[str, Any] = {"kp": v[f"{axis}.kp"], "ki": v[f"{axis}.ki"], "kd": v[f"{axis}.kd"], "dt": self.dt}
            if mode == "fopid":
                f.update(mode=Mode.FOPID, lam=v[f"{axis}.lambda"], mu=v[f"{axis}.mu"])
            else:
                f.update(mode=Mode.IOPID, lam=1.0, mu=1.0)
            if axis == "pitch":
                f.update(pitch_trim=True, trim_params=(p.a1, p.b1, p.Mg, p.k1, p.T10))
            elif self.tune_decoupling:
                f["yaw_decoupling"] = v["yaw.yaw_decoupling"]
            out.append(replace(base, **f))
        return out[0], out[1]

    @property
    def t(self) -> np.ndarray:
        return np.arange(round(self.profile.horizon_s / self.dt) + 1) * self.dt

    def simulate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """States (P, n, 7) and voltages (P, n, 2) of every row of X, and which rows were valid."""
        from trms_sim import fastpath
        from trms_sim.model import coefficients, cross_gain

        X = np.atleast_2d(np.asarray(X, float))
        pairs = []
        for x in X:
            try:
                pairs.append(self.configs(x))
            except ControllerConfigError:
                pairs.append((None, None))
        lp, okp = law_table([a for a, _ in pairs], skip_invalid=True)
        ly, oky = law_table([b for _, b in pairs], skip_invalid=True)
        ok = okp & oky
        if lp is None or ly is None:
            n = self.t.size
            return np.full((len(X), n, 7), np.nan), np.full((len(X), n, 2), np.nan), ok
        t = self.t
        rp, ry = self.profile.series("pitch", t), self.profile.series("yaw", t)
        p = self._params()
        ff = np.array([_trim_voltage(r, (p.a1, p.b1, p.Mg, p.k1, p.T10)) for r in rp])
        dead = [0.0, 0.0]
        effects = []
        for e in self.effects:  # a dead zone sits between the command and the plant: the loop takes it apart
            if e.name == "dead_zone":
                dead[e.i] = float(e.threshold_v)
            else:
                effects.append(e)
        row = None
        if effects:
            table = fastpath.effect_table(effects, 1)
            if table is None or any(type(e).input_stage is not _base_input_stage() for e in effects):
                names = ", ".join(e.name for e in effects)
                raise ValueError(f"effects {names}: only effects acting inside the equations (thrust asymmetry or drift, "
                                 f"yaw cable, yaw stop, cross coupling, missing terms) and dead zones can be tuned against "
                                 f"in closed loop")
            row = table[0]
        c = np.array(coefficients(p, cross_gain=cross_gain(effects)), dtype=float)
        states, volts = closed_loop_nonlinear(c, np.zeros(7), lp, ly, rp, ry, ff, dt=self.dt, substeps=self.substeps, effect_row=row,
                                              dead_zone_v=(dead[0], dead[1]))
        return states, volts, ok

    def batch_cost(self, X: np.ndarray) -> np.ndarray:
        """The criterion (with the penalties) of every row of X; FAILURE_COST for invalid or diverging ones."""
        states, _, ok = self.simulate(X)
        cost = np.full(len(states), FAILURE_COST)
        t = self.t
        m = profile_metrics(t, states, self.profile)
        finite = np.all(np.isfinite(states[:, :, [0, 2]]), axis=(1, 2)) & ok
        crit = m[f"{self.criterion}_pitch"] + m[f"{self.criterion}_yaw"]
        over = np.maximum(m["overshoot_pct"] - self.overshoot_limit_pct, 0.0) / 100.0
        dist = np.maximum(m["yaw_disturbance_rad"] - self.disturbance_limit_rad, 0.0)
        total = crit + self.penalty * (over + dist)
        cost[finite] = np.minimum(total[finite], FAILURE_COST)
        return cost

    def cost(self, x: np.ndarray) -> float:
        return float(self.batch_cost(np.asarray(x, float)[None, :])[0])


def _base_input_stage():
    from trms_sim.effects import Effect

    return Effect.input_stage


def _steps(profile: Sequence[tuple[float, float]], horizon: float) -> list[tuple[float, float, float, float]]:
    """(t_start, t_end, from, to) of each step."""
    out, prev = [], 0.0
    for i, (t0, v) in enumerate(profile):
        t1 = profile[i + 1][0] if i + 1 < len(profile) else horizon
        out.append((t0, t1, prev, v))
        prev = v
    return out


def profile_metrics(t: np.ndarray, states: np.ndarray, profile: StepProfile) -> dict[str, np.ndarray]:
    """Per row of states (P, n, 7): each axis's integral criteria of the error relative to its steps, the largest
    overshoot (%) of any step, and the largest yaw excursion (rad) while the yaw set-point holds and pitch steps."""
    out: dict[str, np.ndarray] = {}
    tt = t - t[0]
    for axis, col in (("pitch", 0), ("yaw", 2)):
        worst = np.zeros(states.shape[0])
        r = profile.series(axis, t)
        steps = _steps(getattr(profile, axis), profile.horizon_s)
        size = max(abs(b - a) for _, _, a, b in steps) if steps else 1.0
        e = (r[None, :] - states[:, :, col]) / size
        for name, w in (("iae", np.abs(e)), ("ise", e * e), ("itae", None), ("itse", None)):
            if w is None:  # time-weighted from each step, as each step's own response
                tw = np.zeros_like(t)
                for t0, t1, _, _ in steps:
                    sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
                    tw[sel] = t[sel] - t0
                w = tw * (np.abs(e) if name == "itae" else e * e)
            out[f"{name}_{axis}"] = np.trapezoid(w, tt, axis=1)
        for t0, t1, a, b in steps:
            if b == a:
                continue
            sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
            over = np.max(np.sign(b - a) * (states[:, sel, col] - b), axis=1) / abs(b - a) * 100.0
            worst = np.maximum(worst, over)
        out[f"overshoot_{axis}_pct"] = np.maximum(worst, 0.0)
    out["overshoot_pct"] = np.maximum(out["overshoot_pitch_pct"], out["overshoot_yaw_pct"])
    ry = profile.series("yaw", t)
    dist = np.zeros(states.shape[0])
    for t0, t1, _, _ in _steps(profile.pitch, profile.horizon_s):
        yaw_changes = [ty for ty, _ in profile.yaw if t0 - 1e-9 <= ty < t1]
        end = min([t1, *yaw_changes])
        sel = (t >= t0 - 1e-9) & (t < end - 1e-9)
        if sel.any():
            dist = np.maximum(dist, np.max(np.abs(states[:, sel, 2] - ry[None, sel]), axis=1))
    out["yaw_disturbance_rad"] = dist
    return out


@dataclass
class NonlinearResult:
    """Tuned pitch and yaw parameters (ROS names), the profile's metrics at them, and the search's record."""

    pitch: dict[str, float]
    yaw: dict[str, float]
    metrics: dict[str, float]
    optim: OptimResult
    problem: NonlinearProblem


def tune_nonlinear(problem: NonlinearProblem, method: str = "pso", *, seed: int = 0, iterations: int = 30, population: int = 30,
                   x0: Mapping[str, float] | None = None, progress: Any = None) -> NonlinearResult:
    """Search both axes' laws (and the decoupling gain) on the nonlinear model; see the module docstring.

    ``x0`` (``{"pitch.kp": ..., ...}``, e.g. the gains in use): Nelder-Mead's start; PSO puts it in its first swarm,
    so the result is never worse than it on the problem's model."""
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not one of {tuple(METHODS)}")
    lo, hi = problem.box()
    start = None if x0 is None else np.array([x0[n] for n in problem.names], float)
    res = search(method, problem.cost, problem.batch_cost, lo, hi, seed=seed, iterations=iterations, population=population, x0=start,
                 pso_start=start, progress=progress)
    states, _, _ = problem.simulate(res.x[None, :])
    m = {k: float(v[0]) for k, v in profile_metrics(problem.t, states, problem.profile).items()}
    values = dict(zip(problem.names, (float(v) for v in res.x)))
    pitch = {k.split(".")[1]: v for k, v in values.items() if k.startswith("pitch.")}
    yaw = {k.split(".")[1]: v for k, v in values.items() if k.startswith("yaw.")}
    return NonlinearResult(pitch, yaw, m, res, problem)


#: The search box the demo's gains were tuned in (V/rad for gains on the nominal model; orders in [0.5, 1.5];
#: some integral action on both axes, so a rig whose trim is off still reaches its set-point).
DEMO_BOUNDS = {"kp": (0.0, 20.0), "ki": (0.2, 10.0), "kd": (0.0, 10.0), "lambda": (0.5, 1.5), "mu": (0.5, 1.5),
               "yaw_decoupling": (0.0, 3.0)}
DEMO_PENALTY = 1000.0


def node_parameters(result: NonlinearResult) -> dict[str, dict[str, Any]]:
    """The two controller nodes' ROS parameters of the tuned laws."""
    pc, yc = result.problem.configs(result.optim.x)
    out = {}
    for axis, cfg in (("pitch", pc), ("yaw", yc)):
        p = {"axis": axis, "mode": str(cfg.mode), "kp": round(cfg.kp, 6), "ki": round(cfg.ki, 6), "kd": round(cfg.kd, 6)}
        if cfg.mode == Mode.FOPID:
            p.update({"lambda": round(cfg.lam, 6), "mu": round(cfg.mu, 6)})
        if axis == "pitch":
            p["pitch_trim"] = True
        else:
            p["yaw_decoupling"] = round(cfg.yaw_decoupling, 6)
        p["derivative_on_measurement"] = True
        out[f"{axis}_controller"] = p
    return out


def main(argv: list[str] | None = None, prog: str = "trms tune nonlinear") -> int:
    """Entry point of ``trms tune nonlinear``."""
    import argparse
    import json
    import sys
    from pathlib import Path

    import yaml

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--model-file", default="", help="parameter file: a diagnosed extended.yaml (corrected parameters and effects); "
                    "default: the nominal Feedback 33-220 model")
    ap.add_argument("--pitch-mode", choices=("iopid", "fopid"), default="fopid")
    ap.add_argument("--yaw-mode", choices=("iopid", "fopid"), default="iopid")
    ap.add_argument("--criterion", choices=CRITERIA, default="itae")
    ap.add_argument("--method", choices=tuple(METHODS), default="pso")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--overshoot-limit", type=float, default=10.0, help="percent (default 10)")
    ap.add_argument("--disturbance-limit", type=float, default=0.1, help="yaw excursion at a pitch step, rad (default 0.1)")
    ap.add_argument("--out", type=Path, default=Path("tuning-nonlinear"), help="output folder")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    from trms_sim.errors import TrmsSimError
    from trms_sim.params import load_config
    from trms_sim.terms import model_effects

    try:
        cfg = load_config(args.model_file or None)
        effects = model_effects(cfg)
        problem = NonlinearProblem(params=cfg.params, effects=tuple(effects), pitch_mode=args.pitch_mode, yaw_mode=args.yaw_mode,
                                   criterion=args.criterion, bounds=dict(DEMO_BOUNDS), penalty=DEMO_PENALTY,
                                   overshoot_limit_pct=args.overshoot_limit, disturbance_limit_rad=args.disturbance_limit)
        problem.batch_cost(np.array([np.mean(problem.box(), axis=0)]))  # an effect the closed loop cannot take: said now
    except (TrmsSimError, ValueError) as exc:
        print(f"trms tune nonlinear: {exc}", file=sys.stderr)
        return 2
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=(args.iterations + 1) * args.population, desc="candidates", unit="loop")
    try:
        res = tune_nonlinear(problem, args.method, seed=args.seed, iterations=args.iterations, population=args.population,
                             progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    args.out.mkdir(parents=True, exist_ok=True)
    params = node_parameters(res)
    command = "trms tune nonlinear " + " ".join(argv if argv is not None else sys.argv[1:])
    (args.out / "controllers.yaml").write_text(f"# tuned by: {command}\n" + yaml.safe_dump(params, sort_keys=False), encoding="utf-8")
    (args.out / "tuning.json").write_text(json.dumps({"command": command, "model_file": args.model_file or "nominal",
                                                      "effects": [e.name for e in effects], "names": list(problem.names),
                                                      "x": res.optim.x.tolist(), "cost": res.optim.fun, "metrics": res.metrics,
                                                      "evaluations": res.optim.evaluations, "failed_candidates": res.optim.failures,
                                                      "history": res.optim.history, "parameters": params}, indent=1))
    m = res.metrics
    print(f"{res.optim.evaluations} closed loops ({res.optim.failures} failed); cost {res.optim.fun:.4g}: "
          f"overshoot pitch {m['overshoot_pitch_pct']:.1f} %, yaw {m['overshoot_yaw_pct']:.1f} %, "
          f"yaw disturbance at the pitch steps {m['yaw_disturbance_rad']:.3f} rad")
    for k, v in params.items():
        print(f"  {k}: {v}")
    print(f"wrote {args.out / 'controllers.yaml'}, {args.out / 'tuning.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
