"""Benchmark: diagnosing 240 s of 100 Hz data with every candidate, vocabulary effects and parameter
groups (required: under 60 s), beside the effects-only run, and the same record with a yaw torque of the term
library hidden beside the dead zone, where the term search runs (required: under 15 s).

The data: the simulator with a hidden dead zone on the main rotor, noise and quantisation, open-loop
excitation of both rotors. Ours: :func:`trms_identification.diagnosis.diagnose` (every window of every
grid value in one batch simulation). Baseline, what a user would otherwise write: the same windows
and grid simulated one at a time with :func:`trms_sim.simulate`; it is timed for one candidate's first
grid (12 values) and compared with our batch evaluation of that same grid. The record with the hidden term is
diagnosed again with nothing remembered (``fitting.remembered`` off: every fit asked again is fitted again), the
same findings asserted, and the ratio printed. Prints one JSON line.

    .venv/bin/python benchmarks/bench_diagnose.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "trms_identification" / "test"))

from hidden_effects import DT, NOISE_RAD, QUANTUM_RAD

from trms_identification.datasets import Dataset, from_columns
from trms_identification.diagnosis import candidates, diagnose, fitting, parameter_groups
from trms_identification.diagnosis.windows import Windows
from trms_sim import default_params, simulate
from trms_sim.effects import DeadZone
from trms_sim.params import ModelConfig
from trms_sim.plant import PlantSimulator


def data(duration_s: float = 240.0, terms: dict | None = None):
    """240 s of open-loop steps with a main dead zone of 0.3 V (and ``terms``, the parameter file's section, if given)."""
    rng = np.random.default_rng(7)
    plant = PlantSimulator(ModelConfig(params=default_params(), effects={"dead_zone": {"channel": "main", "threshold_v": 0.3}},
                                       terms=terms or {}),
                           dt=DT, substeps=2, noise_std_rad=(NOISE_RAD, NOISE_RAD), quantum_rad=QUANTUM_RAD, seed=7)
    n = round(duration_s / DT)
    lv = rng.uniform([-0.7, -1.4], [1.8, 1.4], (n // 150 + 1, 2))
    rows, r = [], plant.reading()
    for k in range(n):
        u = (0.0, 0.0) if k < 200 else tuple(lv[k // 150])
        rows.append((r.t, *u, r.pitch, r.yaw, r.pitch_rate, r.yaw_rate))
        r = plant.step(*u)
    a = np.array(rows)
    return from_columns("bench", {n: a[:, i] for i, n in enumerate(("t", "u_main", "u_tail", "pitch", "yaw", "pitch_rate", "yaw_rate"))})


def main() -> None:
    ds = data()
    diagnose(Dataset(ds.t[:3000], ds.u[:3000], ds.y[:3000], {k: v[:3000] for k, v in ds.extras.items()}, ds.dt, ds.report))
    start = time.perf_counter()  # (compiled kernels loaded above: what a user's second run costs)
    d = diagnose(ds)
    t_diag = time.perf_counter() - start
    start = time.perf_counter()
    d_fx = diagnose(ds, parameters=False)
    t_fx = time.perf_counter() - start
    ds_term = data(terms={"yaw": {"dpsi*dphi": 0.02}})  # a torque no effect and no group has: the term search runs
    start = time.perf_counter()
    d_term = diagnose(ds_term)
    t_term = time.perf_counter() - start
    searched = sum(1 for t in d_term.tested if t["effect"] == "term")
    # the same diagnosis with nothing remembered (every fit the selection asks again fitted again): what the same code
    # costs without fitting.remembered, and the check that remembering changes no finding
    kept = fitting.REMEMBERED_BYTES, fitting.REMEMBERED_GRIDS
    fitting.REMEMBERED_BYTES, fitting.REMEMBERED_GRIDS = 0, 0
    start = time.perf_counter()
    d_plain = diagnose(ds_term)
    t_plain = time.perf_counter() - start
    fitting.REMEMBERED_BYTES, fitting.REMEMBERED_GRIDS = kept
    assert [(f.effect, f.channel, f.parameters) for f in d_plain.findings] == [(f.effect, f.channel, f.parameters) for f in d_term.findings]
    win = Windows(ds, default_params(), 5.0, False, False)
    est = np.arange(0, win.starts.size, 2)
    cand = next(c for c in candidates(ds) if c.key == "dead_zone:main")
    grid = cand.grids["threshold_v"]
    start = time.perf_counter()
    ours = win.costs(win.simulate([cand.build({"threshold_v": grid})], grid.size, est), est).sum(axis=1)
    t_batch = time.perf_counter() - start
    start = time.perf_counter()
    base = []
    for th in grid:  # one value, one window at a time: the full record's input stage, then each window
        u_eff = DeadZone("main", float(th)).input_stage(win.u, 0.0)
        rotor = win.rotor_states(u_eff[None])[0]
        c = 0.0
        for w in est:
            s = win.starts[w]
            x0 = [ds.y[s, 0], win.rate["pitch"][s], ds.y[s, 1], win.rate["yaw"][s], *rotor[s]]
            y = simulate(u_eff[s:s + win.L], DT, x0=x0).y[:win.L]
            c += float(np.sum((y - ds.y[s:s + win.L]) ** 2 / win.energy))
        base.append(c)
    t_base = time.perf_counter() - start
    assert int(np.argmin(base)) == int(np.argmin(ours))
    print(json.dumps({"figure": "diagnose_240s_100Hz_all_candidates", "trms_identification_s": round(t_diag, 2), "required_s": 60,
                      "effects_only_s": round(t_fx, 2), "verdict": d.verdict,
                      "findings": [(f.effect, f.channel, f.parameters) for f in d.findings],
                      "findings_effects_only": [(f.effect, f.channel, f.parameters) for f in d_fx.findings],
                      "with_a_hidden_term_s": round(t_term, 2), "required_with_terms_s": 15, "terms_tested": searched,
                      "with_a_hidden_term_nothing_remembered_s": round(t_plain, 2), "remembered_ratio": round(t_plain / t_term, 2),
                      "findings_with_a_hidden_term": [(f.effect, f.channel, f.parameters) for f in d_term.findings],
                      "candidates": len(candidates(ds)) + len(parameter_groups(ds, default_params())),
                      "one_grid_batched_s": round(t_batch, 3),
                      "one_grid_one_at_a_time_s": round(t_base, 3), "ratio": round(t_base / t_batch, 1)}))


if __name__ == "__main__":
    main()
