"""trms tune: an axis controller tuned offline against a recorded experiment (or the thesis's model).

    trms tune DATA --axis pitch --mode fopid --method pso --criterion itae [--out tuning]
    trms tune --thesis-model --axis pitch --mode iopid --method nm --criterion itae

With DATA (a bag folder or an interchange CSV), the axis's linear model is identified from it by
output error (3 poles pitch, 2 poles yaw, in deviations from the record's start, as
``trms identify``); with ``--thesis-model`` it is eq. 3.1 (pitch, elevation) or eq. 3.2 (yaw, azimuth)
with the thesis's bounds (Table 4.1) and unit step. Then :func:`trms_control.tuning.tune` searches
the gains (FOPID: and the orders) with the controller law the nodes run. Written to ``--out``:

- ``<axis>_controller.yaml``: the controller node's parameter file (``controller --ros-args --params-file ...``);
- ``tuning.json``: model, problem, method, result, all four criteria, step metrics, search history;
- ``tuning.png``: the step response, the voltage, and the best cost per iteration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from trms_bringup.launch import write_params_file
from trms_control.tuning import (
    CRITERIA,
    DEFAULT_BOUNDS,
    THESIS_BOUNDS,
    LoopModel,
    TuningProblem,
    TuningResult,
    controller_parameters,
    parse_bounds,
    tune,
)
from trms_sim.figures import save_figure

__all__ = ["identified_model", "run", "main"]

THESIS_AXIS = {"pitch": "elevation", "yaw": "azimuth"}
THESIS_HORIZON_S = {"pitch": 60.0, "yaw": 100.0}  # the thesis's simulation times
DATA_STEP_RAD = {"pitch": 0.2, "yaw": 0.5}  # the demo's steps


def identified_model(data: Path, axis: str, *, dt: float = 0.01, t_from: float | None = None) -> tuple[Any, dict]:
    """The axis's output-error model from a bag or CSV, and a description of it (fit, source)."""
    from trms_identification.datasets import DatasetError, load
    from trms_identification.identify import IdentificationError, output_error
    from trms_identification.report import AXES, MIN_INPUT_STD_V, STRUCTURES

    ds = load(data, dt=dt)
    keep = ds.t >= (t_from if t_from is not None else -np.inf) - 1e-9
    if keep.sum() < 50:
        raise DatasetError(f"{data}: {int(keep.sum())} samples from t = {t_from} s on are too few to identify a model")
    col = AXES[axis]
    u, y = ds.u[keep, col], ds.y[keep, col]
    if not np.std(u) > MIN_INPUT_STD_V:
        raise IdentificationError(f"{data}: the {'main' if col == 0 else 'tail'} rotor's voltage is constant: "
                                  f"the {axis} model is not identifiable from this record")
    n_poles = STRUCTURES[axis]["oe"]["n_poles"]
    m = output_error(u - u[0], y - y[0], ds.dt, n_poles=n_poles)
    num, den = (np.atleast_1d(np.squeeze(v)).tolist() for v in (m.tf.num[0][0], m.tf.den[0][0]))
    return m.tf, {"source": str(data), "structure": f"output error, {n_poles} poles", "fit_percent": round(m.fit, 2),
                  "num": num, "den": den, "operating_point": {"u_V": float(u[0]), "y_rad": float(y[0])}}


def run(args: argparse.Namespace) -> tuple[TuningResult, dict]:
    """Tune as the command line says; write the files; return the result and the JSON report."""
    from trms_control.thesis_table import models

    dt = args.sample_time
    if args.thesis_model:
        plant = models()[THESIS_AXIS[args.axis]]
        num, den = (np.atleast_1d(np.squeeze(v)).tolist() for v in (plant.num[0][0], plant.den[0][0]))
        model = {"source": f"thesis eq. {'3.1' if args.axis == 'pitch' else '3.2'} ({THESIS_AXIS[args.axis]})", "num": num, "den": den}
        bounds, step = THESIS_BOUNDS, 1.0
    else:
        plant, model = identified_model(args.data, args.axis, dt=dt, t_from=args.t_from)
        bounds, step = DEFAULT_BOUNDS, DATA_STEP_RAD[args.axis]
    bounds = parse_bounds(args.bounds or "", bounds)
    problem = TuningProblem(LoopModel(plant, dt), mode=args.mode, criterion=args.criterion,
                            horizon_s=args.horizon or THESIS_HORIZON_S[args.axis], setpoint=args.step or step, bounds=bounds)
    budget = (args.iterations + 1) * args.population
    started = time.monotonic()
    from tqdm import tqdm

    with tqdm(total=budget, desc=f"{args.method} {args.mode} {args.criterion}", unit="sim", file=sys.stderr,
              disable=args.quiet) as bar:
        result = tune(problem, args.method, seed=args.seed, iterations=args.iterations, population=args.population,
                      progress=bar.update)
    wall = time.monotonic() - started
    args.out.mkdir(parents=True, exist_ok=True)
    params = controller_parameters(result, args.axis)
    write_params_file(args.out / f"{args.axis}_controller.yaml", params)
    m = result.metrics
    report = {
        "axis": args.axis, "model": model, "mode": args.mode, "method": args.method, "criterion": args.criterion,
        "seed": args.seed, "horizon_s": problem.horizon_s, "step_rad": problem.setpoint, "sample_time_s": dt,
        "bounds": {n: list(bounds[n]) for n in problem.names},
        "parameters": result.parameters, "criteria": result.criteria,
        "step_metrics": {"rise_time_s": m.rise_time, "settling_time_s": m.settling_time, "overshoot_percent": m.overshoot,
                         "steady_state_error_rad": m.steady_state_error},
        "evaluations": result.optim.evaluations, "history": result.optim.history, "wall_s": round(wall, 2),
        "controller_parameters": params,
    }
    (args.out / "tuning.json").write_text(json.dumps(report, indent=2, default=_jsonable), encoding="utf-8")
    plot(result, args.out / "tuning.png", f"{args.axis}: {args.mode.upper()} by {args.method.upper()} under {args.criterion.upper()}")
    return result, report


def _jsonable(v: Any) -> Any:
    return None if isinstance(v, float) and not np.isfinite(v) else float(v)


def plot(result: TuningResult, path: Path, title: str) -> Path:
    """PNG: the tuned step response with its set-point, the voltage, and the best cost per iteration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, y, u = result.problem.response(np.array([result.parameters[n] for n in result.problem.names]))
    fig, axes = plt.subplots(3, 1, figsize=(8, 8))
    axes[0].plot(t, y, label="output")
    axes[0].axhline(result.problem.setpoint, linestyle="--", color="k", label="set-point")
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("angle [rad]")
    axes[0].legend(loc="best")
    axes[1].step(t, u, where="post")
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("voltage [V]")
    h = result.optim.history or [result.optim.fun]
    axes[2].semilogy(np.arange(len(h)), h, marker="o")
    axes[2].set_xlabel("iteration")
    axes[2].set_ylabel(f"best {result.problem.criterion.upper()}")
    return save_figure(fig, axes, title, path)


def main(argv: list[str] | None = None, prog: str = "trms tune") -> int:
    """Entry point of ``trms tune``."""
    from trms_identification.datasets import DatasetError
    from trms_identification.identify import IdentificationError

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, nargs="?", help="bag folder or interchange CSV to identify the axis's model from")
    ap.add_argument("--thesis-model", action="store_true", help="tune on the thesis's model of the axis instead (eq. 3.1/3.2)")
    ap.add_argument("--axis", choices=("pitch", "yaw"), required=True)
    ap.add_argument("--mode", choices=("iopid", "fopid"), default="fopid")
    ap.add_argument("--method", choices=("pso", "ga", "nm"), default="pso")
    ap.add_argument("--criterion", choices=CRITERIA, default="itae")
    ap.add_argument("--horizon", type=float, default=None, help="simulated time, s (default: 60 pitch, 100 yaw, as the thesis)")
    ap.add_argument("--step", type=float, default=None,
                    help="set-point step, rad (default: 1 on the thesis model, else 0.2 pitch, 0.5 yaw)")
    ap.add_argument("--bounds", default="",
                    help="search box, e.g. kp=0:5,mu=0.5:1.5 (default: Table 4.1 on the thesis model, else gains 0:10, orders 0.1:2)")
    ap.add_argument("--iterations", type=int, default=20, help="PSO iterations / GA generations (default 20, as the thesis)")
    ap.add_argument("--population", type=int, default=20, help="swarm / population size (default 20); NM gets as many evaluations")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sample-time", type=float, default=0.01, help="controller sample time, s (default 0.01)")
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="identify from this time of the record on, s")
    ap.add_argument("--out", type=Path, default=Path("tuning"), help="output folder (default tuning/)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if (args.data is None) == (not args.thesis_model):
        ap.error("give DATA or --thesis-model (one of them)")
    if args.iterations < 1 or args.population < 2:
        ap.error("--iterations must be >= 1 and --population >= 2")
    try:
        result, report = run(args)
    except (DatasetError, IdentificationError, ValueError) as exc:
        print(f"trms tune: {exc}", file=sys.stderr)
        return 2
    p, m = result.parameters, result.metrics
    gains = ", ".join(f"{k} {v:.6g}" for k, v in p.items())
    print(f"{args.axis}: {args.mode.upper()} by {args.method.upper()} under {args.criterion.upper()} on {report['model']['source']}"
          + (f" (fit {report['model']['fit_percent']:.1f} %)" if "fit_percent" in report["model"] else ""))
    print(f"  {gains}; {args.criterion.upper()} {result.criteria[args.criterion]:.6g} after {result.optim.evaluations} simulations "
          f"({report['wall_s']:.1f} s)")
    print(f"  step {result.problem.setpoint:g} rad: rise {m.rise_time:.3f} s, settling (2 %) {m.settling_time:.3f} s, "
          f"overshoot {m.overshoot:.2f} %")
    print(f"  wrote {args.out / (args.axis + '_controller.yaml')}, {args.out / 'tuning.json'}, {args.out / 'tuning.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
