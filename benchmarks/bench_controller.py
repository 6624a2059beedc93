"""Benchmark: one FOPID update (N = 5 Oustaloup on both fractional terms) against scipy.signal per sample.

The baseline is what a user would write without this library: the same two discretised Oustaloup
filters as transfer functions, advanced one sample at a time with ``scipy.signal.lfilter`` and its
``zi`` state (one call per filter per sample), plus the PID arithmetic. Prints one JSON line.

    .venv/bin/python benchmarks/bench_controller.py [--samples 20000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy import signal

from trms_control.controller import ControllerConfig, PIDController
from trms_control.fractional import discretize, oustaloup

DT = 0.01


def filter_tf(alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The Tustin-discretised Oustaloup filter of s^alpha as (b, a) polynomials in z^-1."""
    d = discretize(oustaloup(alpha), DT)
    b, a = np.array([d.gain]), np.array([1.0])
    for b0, b1, b2, a1, a2 in d.sections:
        b = np.convolve(b, [b0, b1, b2])
        a = np.convolve(a, [1.0, a1, a2])
    return b, a


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    args = ap.parse_args()
    cfg = ControllerConfig(mode="fopid", kp=1.0, ki=0.5, kd=0.3, lam=0.9, mu=0.8, dt=DT)
    errors = 0.2 * np.sin(0.05 * np.arange(args.samples))
    errs = errors.tolist()

    c = PIDController(cfg)
    t = time.perf_counter()
    for e in errs:
        c.update(e, 0.0)
    ours = (time.perf_counter() - t) / args.samples

    bi, ai = filter_tf(1.0 - cfg.lam)
    bd, ad = filter_tf(cfg.mu)
    zi_i = np.zeros(max(len(ai), len(bi)) - 1)
    zi_d = np.zeros(max(len(ad), len(bd)) - 1)
    integral = 0.0
    t = time.perf_counter()
    for e in errs:
        x = np.array([e])
        v, zi_i = signal.lfilter(bi, ai, x, zi=zi_i)
        dd, zi_d = signal.lfilter(bd, ad, x, zi=zi_d)
        integral += cfg.ki * DT * float(v[0])
        u = cfg.kp * e + integral + cfg.kd * float(dd[0])
        u = min(max(u, -2.5), 2.5)
    baseline = (time.perf_counter() - t) / args.samples

    print(json.dumps({
        "figure": "fopid_update", "samples": args.samples, "oustaloup_order": cfg.order,
        "trms_control_us": round(ours * 1e6, 2), "scipy_lfilter_per_sample_us": round(baseline * 1e6, 2),
        "ratio": round(baseline / ours, 2), "required_us": 20,
    }))


if __name__ == "__main__":
    main()
