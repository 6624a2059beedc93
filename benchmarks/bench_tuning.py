"""Benchmark: the thesis's 48-tuning study, and the cost per candidate against today's one-at-a-time loop.

The baseline is what ``trms tune`` did before populations were evaluated at once: each candidate's
loop closed in Python, one :class:`~trms_control.controller.PIDController` update and one state
update per sample (``LoopModel.closed_loop``). Measured on one PSO population of FOPID candidates on
the elevation model (60 s, 10 ms), then the whole study (2 axes x IOPID/FOPID x PSO/GA/NM x 4
criteria, the thesis's budgets: 20 iterations of a swarm of 50 and a population of 100, Nelder-Mead
420 evaluations) is timed. The issue's limit is 5 minutes for the study (aim 60 s). Prints one
JSON line.

    .venv/bin/python benchmarks/bench_tuning.py [--population 20] [--no-study]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from trms_control.study import _problem, run_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--no-study", action="store_true", help="only the per-candidate comparison")
    args = ap.parse_args()
    problem = _problem("elevation", "fopid", "itae")
    rng = np.random.default_rng(0)
    lo = np.array([problem.bounds[n][0] for n in problem.names])
    hi = np.array([problem.bounds[n][1] for n in problem.names])
    X = lo + rng.random((args.population, lo.size)) * (hi - lo)
    problem.batch_cost(X[:2])  # compile once (cached on disk afterwards)
    t = time.perf_counter()
    batch = problem.batch_cost(X)
    ours = (time.perf_counter() - t) / len(X)
    t = time.perf_counter()
    loop = []
    for x in X:
        y, _ = problem.model.closed_loop(problem.config(x), problem.setpoint, problem.samples)
        e = problem.setpoint - y
        tt = np.arange(problem.samples) * problem.model.dt
        loop.append(float(np.trapezoid(tt * np.abs(e), tt)) if np.all(np.isfinite(y)) else 1e3)
    base = (time.perf_counter() - t) / len(X)
    agree = bool(np.allclose(batch, loop, rtol=1e-6))
    out = {"benchmark": "tuning", "candidate_ms_population": ours * 1e3, "candidate_ms_one_at_a_time": base * 1e3,
           "speedup": base / ours, "same_costs": agree}
    if not args.no_study:
        t = time.perf_counter()
        study = run_study()
        wall = time.perf_counter() - t
        out.update({"study_tunings": len(study["rows"]), "study_s": wall, "study_limit_s": 300.0, "study_aim_s": 60.0,
                    "study_candidates": sum(r["evaluations"] for r in study["rows"]),
                    "study_at_one_at_a_time_estimate_s": sum(r["evaluations"] for r in study["rows"]) * base})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
