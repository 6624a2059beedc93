"""How often the diagnosis is right on records from a plant written apart from the project's model.

Cases come from ``trms_identification/test/truth_plant.py`` (its own integrator, effects in physical
forms that differ from the diagnosis's, its own controller and sensor): clean rigs, effects on rigs of
nominal parameters, two to five parameter groups off by 5-30 %, parameters and an effect, and rigs changed
during the record; 90-600 s, 1-6 mrad of noise, open and closed loop. The diagnosis sees only each record.
Printed: a confusion table per cause (named right, on another channel, missed; named where none is
hidden), the share of records with every cause right and nothing false, effect parameters within 25 %,
verdicts, dishonest ``explained`` verdicts, the time per case, and each cause not named right with its trace in
the record (``truth_plant.trace``: how far the truth plant's windows move with it and without it, in units of
the noise), which tells a miss the record shows from one it does not. The baseline a user would otherwise
have is the nominal model itself: its validation error beside the extended model's.

    .venv/bin/python benchmarks/bench_diagnosis_accuracy.py --cases 240 --jobs 2 --out accuracy.jsonl
    .venv/bin/python benchmarks/bench_diagnosis_accuracy.py --cases 3 --kinds term,term_effect,term_parameters,outside
    .venv/bin/python benchmarks/bench_diagnosis_accuracy.py --cases 180 --start 60 --fit-initial-rates   # the experiment
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "trms_identification" / "test"))
# one BLAS thread per process: the cases run in one process per core (--jobs), where a second OpenBLAS thread
# only spins (docs/performance.md); set before the workers import numpy, a value set outside is kept
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def run_case(seed: int, kind: str | None = None, fit_initial_rates: bool = False, stop_factor: float | None = None) -> dict:
    """Draw case ``seed`` (of ``kind``; None: the default mix), diagnose its record, judge the diagnosis
    (``stop_factor`` None: diagnose()'s own)."""
    import truth_plant

    from trms_identification.diagnosis import diagnose

    case = truth_plant.draw_case(seed, kind)
    start = time.perf_counter()
    d = diagnose(case.data, fit_initial_rates=fit_initial_rates, **({} if stop_factor is None else {"stop_factor": stop_factor}))
    elapsed = time.perf_counter() - start
    out = truth_plant.judge(case, d)
    out.update(elapsed_s=round(elapsed, 2), duration_s=case.experiment.duration_s, excitation=case.experiment.excitation,
               noise_mrad=round(1e3 * case.experiment.noise_rad, 2), truth=case.describe(),
               findings=[[f.effect, f.channel, f.group, {k: v["value"] for k, v in f.parameters.items()}] for f in d.findings],
               nominal_rms=d.rms_nominal_rad, extended_rms=d.rms_extended_rad, noise=d.noise_rad,
               change=d.change)
    # what each cause not named right makes of the record at best (truth_plant.trace): a miss of a cause that
    # leaves no trace above the noise is one no diagnosis of this record can be asked to avoid
    out["traces"] = {key: truth_plant.trace(case, tuple(key.split(":", 1))) for key, how in out["causes"].items() if how != "right"}
    return out


def trace_class(t: dict) -> str:
    """A missed cause by its trace: above the noise in no window, in one or two, or in more."""
    w = max(t["windows"].values())
    return "no window" if w == 0 else "1-2 windows" if w <= 2 else "3+ windows"


def summary(rows: list[dict]) -> str:
    """The confusion table and the figures of a list of judged cases."""
    conf: Counter = Counter()
    for r in rows:
        for key, how in r["causes"].items():
            conf[(key.split(":")[0], how)] += 1
        for key in r["false"]:
            conf[(key.split(":")[0], "false")] += 1
        if r["kind"] == "change":
            conf[("change", "right" if r["change_ok"] else "missed")] += 1
    names = sorted({k[0] for k in conf})
    lines = [f"{'cause':18s} {'right':>6s} {'other ch.':>9s} {'missed':>6s} {'false':>6s}"]
    for n in names:
        lines.append(f"{n:18s} {conf[(n, 'right')]:6d} {conf[(n, 'other_channel')]:9d} {conf[(n, 'missed')]:6d} {conf[(n, 'false')]:6d}")
    n = len(rows)
    right = sum(r["right"] for r in rows)
    full = sum(r["right"] and r["parameters_ok"] for r in rows)
    kinds = Counter(r["kind"] for r in rows)
    by_kind = ", ".join(f"{k} {sum(r['right'] for r in rows if r['kind'] == k)}/{c}" for k, c in sorted(kinds.items()))
    verdicts = Counter(r["verdict"] for r in rows)
    t = sorted(r["elapsed_s"] for r in rows)
    lines += ["", f"records with every cause named on its channel and nothing false: {right}/{n} ({100 * right / max(n, 1):.0f} %); "
              f"with effect parameters within 25 % too: {full}/{n} ({100 * full / max(n, 1):.0f} %)",
              f"of them right on a rig the record cannot tell from the rig itself (the pitch's parameters times one factor, "
              f"truth_plant.equivalent): {sum(r['right'] and r.get('gauge', 1.0) != 1.0 for r in rows)}",
              f"by kind: {by_kind}",
              f"verdicts: {dict(verdicts)}; explained above 5x the noise: {sum(not r['honest'] for r in rows)}",
              f"time per case: median {t[len(t) // 2]:.1f} s, max {t[-1]:.1f} s, total {sum(t):.0f} s" if t else ""]
    if all("traces" in r for r in rows):
        misses = [(r["seed"], key, tr) for r in rows for key, tr in r["traces"].items()]
        by = Counter(trace_class(tr) for _, _, tr in misses)
        lines.append(f"causes not named right, by their trace above the noise (truth_plant.trace, {len(misses)}): "
                     + ", ".join(f"{c} {by[c]}" for c in ("no window", "1-2 windows", "3+ windows")))
        lines += [f"  seed {seed:3d} {key:24s} rms/noise {tr['rms_noise']['pitch']:7.2f} pitch {tr['rms_noise']['yaw']:8.2f} yaw; "
                  f"windows above the noise {max(tr['windows'].values())}/{tr['n_windows']}" for seed, key, tr in sorted(misses)]
        clear = sum(not r["right"] and not r["false"] and r["change_ok"] and (r["honest"] or r["kind"] != "outside") and r["traces"]
                    and all(trace_class(tr) == "no window" for tr in r["traces"].values()) for r in rows)
        lines.append(f"records wrong only by causes without a trace above the noise: {clear}; "
                     f"right counting those as right: {right + clear}/{n} ({100 * (right + clear) / max(n, 1):.0f} %)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=240, help="number of cases (seeds from --start on)")
    ap.add_argument("--start", type=int, default=0, help="first seed")
    ap.add_argument("--jobs", type=int, default=2, help="processes")
    ap.add_argument("--out", type=Path, default=None, help="JSON lines of every judged case")
    ap.add_argument("--summary", type=Path, default=None, help="summarise a JSON-lines file of an earlier run instead")
    ap.add_argument("--kinds", default=None, help="comma-separated kinds of truth_plant.draw_case to draw each seed of (e.g. "
                    "the missing-term kinds term,term_effect,term_parameters,outside); default: the default mix")
    ap.add_argument("--fit-initial-rates", action="store_true", help="diagnose with each window's initial rates fitted "
                    "(diagnose(..., fit_initial_rates=True))")
    ap.add_argument("--stop-factor", type=float, default=None, help="diagnose(..., stop_factor=): selection stops with every "
                    "output within this many times the noise (default: diagnose()'s)")
    args = ap.parse_args(argv)
    if args.summary:
        print(summary([json.loads(line) for line in args.summary.read_text().splitlines() if line.strip()]))
        return 0
    seeds = list(range(args.start, args.start + args.cases))
    rows = []
    out = args.out.open("w") if args.out else None
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        kinds = args.kinds.split(",") if args.kinds else [None]
        jobs = [pool.submit(run_case, s, k, args.fit_initial_rates, args.stop_factor) for k in kinds for s in seeds]
        for i, done in enumerate(as_completed(jobs), 1):
            r = done.result()
            rows.append(r)
            if out:
                out.write(json.dumps(r, default=float) + "\n")
                out.flush()
            mark = "ok " if r["right"] else "BAD"
            print(f"[{i}/{len(jobs)}] {mark} seed {r['seed']} {r['kind']:10s} {r['elapsed_s']:6.1f} s  {r['truth']}\n"
                  f"      -> {r['verdict']} {[f[:3] for f in r['findings']]} false {r['false']} causes {r['causes']}", flush=True)
    rows.sort(key=lambda r: (r["kind"], r["seed"]))
    print(summary(rows))
    print(json.dumps({"figure": "diagnosis_accuracy_independent_plant", "cases": len(rows),
                      "right_share": round(sum(r["right"] for r in rows) / max(len(rows), 1), 3),
                      "wall_s": round(time.perf_counter() - started, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
