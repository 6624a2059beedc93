"""Benchmark: the output-error fit of a 3rd-order model on 60 s at 100 Hz (required: under 2 s).

Baseline: what a user following the thesis would write: Nelder-Mead (scipy's fminsearch) over all
coefficients, each evaluation simulating with python-control's ``forced_response``, started from
the same point. Both fit the same noisy PRBS response of the thesis's eq. 3.1. Prints one JSON line.

    .venv/bin/python benchmarks/bench_identification.py
"""

from __future__ import annotations

import json
import time

import control as ct
import numpy as np
from scipy import optimize

from trms_control.profiles import profile_from_mapping
from trms_identification.identify import fit_percent, output_error

DT = 0.01


def main() -> None:
    p = profile_from_mapping({"shape": "prbs", "amplitude": 0.5, "offset": 0.5, "bit_s": 1.0, "seed": 5})
    u = np.r_[np.zeros(500), [p.value(k * DT) for k in range(5500)]]
    t = DT * np.arange(u.size)
    true = ct.tf([136.84], [0.2182, 0.2785, 0.8832, 1.0])
    y = np.squeeze(ct.forced_response(ct.sample_system(true, DT, "zoh"), t, u).outputs)
    y = y + np.random.default_rng(0).normal(0.0, 1.0, y.size)

    start = time.perf_counter()
    ours = output_error(u, y, DT, n_poles=3)
    t_ours = time.perf_counter() - start

    def cost(x):
        num, den = [x[0]], [x[1], x[2], x[3], 1.0]
        if not np.all(np.real(np.roots(den)) < 0):
            return 1e30
        yh = np.squeeze(ct.forced_response(ct.tf(num, den), t, u).outputs)
        return float(np.sum((y - yh) ** 2))

    start = time.perf_counter()
    res = optimize.minimize(cost, [100.0, 1.0, 3.0, 3.0], method="Nelder-Mead", options={"maxfev": 3000})
    t_base = time.perf_counter() - start
    base_fit = fit_percent(y, np.squeeze(ct.forced_response(ct.tf([res.x[0]], [*res.x[1:], 1.0]), t, u).outputs))
    print(json.dumps({
        "figure": "output_error_3rd_order_60s_100Hz", "trms_identification_s": round(t_ours, 3), "fit_percent": round(ours.fit, 2),
        "baseline_fminsearch_forced_response_s": round(t_base, 3), "baseline_fit_percent": round(base_fit, 2),
        "baseline_evaluations": int(res.nfev), "ratio": round(t_base / t_ours, 1), "required_s": 2.0,
    }))


if __name__ == "__main__":
    main()
