"""The thesis's tuning study in one command: 48 tunings side by side with the printed tables.

    trms tune study [--out tuning-study] [--iterations 20] [--population N]

Two axes (elevation eq. 3.1, 60 s; azimuth eq. 3.2, 100 s) x IOPID/FOPID x PSO/GA/NM x
IAE/ISE/ITAE/ITSE, each tuned as in the thesis (Table 4.1 bounds, unit step, 20 iterations or
generations of the swarm (50) and population (100) its code listings set, Nelder-Mead with 420
evaluations, a failed simulation costing 1e3) with the controller law the nodes run (discrete, 10 ms), every
swarm or population closed in one vectorised call (:mod:`trms_control.batch_loop`). Beside each
row, the thesis's printed row under the same loop and criterion: for IOPID its gains and printed
step figures (Tables 4.2, 4.4); for FOPID its gains (Tables 4.3, 4.5, which print no figures; the few
overshoots the text quotes are shown). FOPID rows are also measured with FOMCON's settings
(continuous Oustaloup, N = 5 over [1e-3, 1e3] rad/s, ideal derivative) so they compare with the
thesis's. Written to ``--out``: ``study.json`` (everything), ``study.md`` (the tables) and one PNG of
step responses per table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
import yaml

from .fractional import oustaloup
from .metrics import StepMetrics, integral_criteria, step_metrics
from .optimize import FAILURE_COST, nelder_mead
from .thesis_table import load_rows, models
from .tuning import CRITERIA, THESIS_BOUNDS, LoopModel, TuningProblem, tune

__all__ = ["AXES", "HORIZON_S", "THESIS_POPULATION", "printed_fopid_rows", "fomcon_step", "recompute_printed_fopid", "run_study",
           "format_tables", "main"]

AXES = ("elevation", "azimuth")
HORIZON_S = {"elevation": 60.0, "azimuth": 100.0}
METHODS = ("ga", "pso", "nm")  # the thesis's order
DT = 0.01
FOMCON_BAND = (1e-3, 1e3)
FOMCON_ORDER = 5
TABLES = {("elevation", "iopid"): "4.2", ("elevation", "fopid"): "4.3", ("azimuth", "iopid"): "4.4", ("azimuth", "fopid"): "4.5"}


@dataclass(frozen=True)
class PrintedFopid:
    """A printed FOPID row (mu None where the table lost it)."""

    axis: str
    tuner: str
    criterion: str
    kp: float
    ki: float
    kd: float
    lam: float
    mu: float | None

    @property
    def name(self) -> str:
        return f"{self.tuner}-{self.criterion}"


def _fopid_data() -> dict:
    return yaml.safe_load((resources.files("trms_control") / "data" / "thesis_fopid.yaml").read_text())


def printed_fopid_rows(axis: str) -> list[PrintedFopid]:
    """The printed FOPID rows of ``axis`` (Table 4.3 elevation, 4.5 azimuth)."""
    return [PrintedFopid(axis, *row) for row in _fopid_data()["rows"][axis]]


def _ss_of_power(alpha: float) -> ct.StateSpace:
    """s^alpha for alpha in (-1, 1) as FOMCON's Oustaloup filter (N = 5, [1e-3, 1e3] rad/s), a cascade of first-order sections."""
    if abs(alpha) < 1e-12:
        return ct.ss([], [], [], [[1.0]])
    a = oustaloup(alpha, *FOMCON_BAND, FOMCON_ORDER)
    out = ct.ss([], [], [], [[a.gain]])
    for z, p in zip(a.zeros, a.poles):  # (s - z)/(s - p) = 1 + (p - z)/(s - p)
        out = ct.series(out, ct.ss([[p]], [[1.0]], [[p - z]], [[1.0]]))
    return out


def fomcon_loop(plant: ct.TransferFunction, kp: float, ki: float, kd: float, lam: float, mu: float) -> ct.StateSpace:
    """The unit-feedback loop of ``C = Kp + Ki/s^lambda + Kd s^mu`` (continuous, FOMCON's Oustaloup settings) around ``plant``.

    ``Ki/s^lambda = Ki (1/s) s^(1-lambda)`` as FOMCON; the derivative is ideal (``s^n`` times the
    Oustaloup filter of the rest), its ``s^n`` moved onto the plant so that every block is proper.
    """
    g = ct.ss(plant)
    s = ct.tf("s")
    n = math.floor(mu) if mu >= 1.0 else 0
    integ = ct.series(_ss_of_power(1.0 - lam) if lam < 2.0 else ct.ss([], [], [], [[1.0]]),
                      ct.ss(1 / s) if lam < 2.0 else ct.ss(1 / (s * s)))
    loop = ct.parallel(ct.ss([], [], [], [[kp]]), ct.series(integ, ct.ss([], [], [], [[ki]])))
    open_loop = ct.series(loop, g)
    if kd:
        gd = ct.ss(plant * s**n) if n else g
        open_loop = ct.parallel(open_loop, ct.series(_ss_of_power(mu - n), ct.ss([], [], [], [[kd]]), gd))
    return ct.feedback(open_loop, 1)


def fomcon_step(plant: ct.TransferFunction, kp: float, ki: float, kd: float, lam: float, mu: float, horizon_s: float,
                dt: float = 0.004) -> tuple[StepMetrics, dict[str, float]]:
    """Unit-step metrics and the four criteria of :func:`fomcon_loop` over ``horizon_s``."""
    t = np.arange(0.0, horizon_s + dt / 2, dt)
    resp = ct.step_response(fomcon_loop(plant, kp, ki, kd, lam, mu), t)
    y = np.squeeze(resp.outputs)
    if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > 1e6:
        nan = float("nan")
        return StepMetrics(nan, nan, nan, nan, nan, nan, 0.0, nan), dict.fromkeys(CRITERIA, FAILURE_COST)
    crit = {k.lower(): v for k, v in integral_criteria(t, 1.0 - y).items()}
    return step_metrics(t, y, setpoint=1.0, final_value=1.0), crit


def _metrics_dict(m: StepMetrics) -> dict[str, float]:
    return {"overshoot_pct": m.overshoot, "rise_s": m.rise_time, "settling_s": m.settling_time}


def recompute_printed_fopid(axis: str) -> list[dict[str, Any]]:
    """Each printed FOPID row of ``axis`` with its step figures under FOMCON's settings and under the nodes' law."""
    plant = models()[axis]
    quoted = _fopid_data()["quoted_overshoot_pct"].get(axis, {})
    mu_assumed = _fopid_data()["assumed_mu_table_4_3"]
    out = []
    for row in printed_fopid_rows(axis):
        mu = row.mu if row.mu is not None else mu_assumed
        m, crit = fomcon_step(plant, row.kp, row.ki, row.kd, row.lam, mu, HORIZON_S[axis])
        problem = _problem(axis, "fopid", "itae")
        x = np.array([row.kp, row.ki, row.kd, row.lam, mu])
        t, y, _ = problem.response(x)
        node = step_metrics(t, np.nan_to_num(y), setpoint=1.0, final_value=1.0)
        out.append({"row": row.name, "kp": row.kp, "ki": row.ki, "kd": row.kd, "lambda": row.lam, "mu": mu,
                    "mu_assumed": row.mu is None, "fomcon": {**_metrics_dict(m), **crit}, "node_law": _metrics_dict(node),
                    "quoted_overshoot_pct": quoted.get(row.name)})
    return out


def _problem(axis: str, mode: str, criterion: str) -> TuningProblem:
    return TuningProblem(LoopModel(models()[axis], DT), mode=mode, criterion=criterion, horizon_s=HORIZON_S[axis],
                         setpoint=1.0, bounds=dict(THESIS_BOUNDS))


def _criteria_at(problem: TuningProblem, x: np.ndarray) -> dict[str, float]:
    t, y, _ = problem.response(x)
    if not np.all(np.isfinite(y)):
        return dict.fromkeys(CRITERIA, FAILURE_COST)
    return {k.lower(): v for k, v in integral_criteria(t, 1.0 - y).items()}


#: The thesis's budgets: 20 iterations or generations (its section 4.1) of the swarm and population its code
#: listings set (``optimoptions('particleswarm', 'SwarmSize', 50)``, ``optimoptions('ga', 'PopulationSize', 100)``);
#: Nelder-Mead, for which it sets none, gets (20 + 1) x 20 = 420 evaluations.
THESIS_POPULATION = {"pso": 50, "ga": 100, "nm": 20}


def run_study(*, iterations: int = 20, population: int | None = None, seed: int = 0, progress: Any = None,
              axes: tuple[str, ...] = AXES, modes: tuple[str, ...] = ("iopid", "fopid")) -> dict[str, Any]:
    """All 48 tunings (fewer with ``axes``, ``modes``) and the thesis's rows beside them; a JSON-ready dict."""
    rows = []
    printed_io = {(r.axis, r.tuner.lower(), r.criterion.lower()): r for a in axes for r in load_rows(a)}
    printed_fo = {(r.axis, r.tuner.lower(), r.criterion.lower()): r for a in axes for r in printed_fopid_rows(a)}
    mu_assumed = _fopid_data()["assumed_mu_table_4_3"]
    failures = 0
    started = time.perf_counter()
    for axis in axes:
        for mode in modes:
            for method in METHODS:
                for criterion in ("itse", "itae", "ise", "iae"):  # the thesis's row order
                    problem = _problem(axis, mode, criterion)
                    res = tune(problem, method, seed=seed, iterations=iterations,
                               population=THESIS_POPULATION[method] if population is None else population)
                    failures += res.optim.failures
                    x = np.array([res.parameters[n] for n in problem.names])
                    t, y, _ = problem.response(x)
                    entry: dict[str, Any] = {
                        "axis": axis, "mode": mode, "method": method, "criterion": criterion,
                        "parameters": res.parameters, "criteria": _criteria_at(problem, x),
                        "metrics": _metrics_dict(res.metrics), "evaluations": res.optim.evaluations,
                        "failed_candidates": res.optim.failures, "history": res.optim.history,
                        "response": {"t": t[::10].tolist(), "y": np.nan_to_num(y[::10]).tolist()},
                    }
                    key = (axis, method, criterion)
                    if mode == "iopid" and key in printed_io:
                        p = printed_io[key]
                        px = np.array([p.kp, p.ki, p.kd])
                        pt, py, _ = problem.response(px)
                        entry["thesis"] = {"parameters": {"kp": p.kp, "ki": p.ki, "kd": p.kd},
                                           "printed": {"overshoot_pct": p.overshoot, "rise_s": p.rise_time, "settling_s": p.settling_time},
                                           "criteria": _criteria_at(problem, px),
                                           "metrics": _metrics_dict(step_metrics(pt, np.nan_to_num(py), setpoint=1.0, final_value=1.0)),
                                           "response": {"t": pt[::10].tolist(), "y": np.nan_to_num(py[::10]).tolist()}}
                    if mode == "fopid":
                        pr = res.parameters
                        m, crit = fomcon_step(models()[axis], pr["kp"], pr["ki"], pr["kd"], pr["lambda"], pr["mu"], HORIZON_S[axis])
                        entry["fomcon"] = {**_metrics_dict(m), **crit}
                        if key in printed_fo:
                            p = printed_fo[key]
                            mu = p.mu if p.mu is not None else mu_assumed
                            px = np.array([p.kp, p.ki, p.kd, p.lam, mu])
                            fm, fcrit = fomcon_step(models()[axis], p.kp, p.ki, p.kd, p.lam, mu, HORIZON_S[axis])
                            entry["thesis"] = {"parameters": {"kp": p.kp, "ki": p.ki, "kd": p.kd, "lambda": p.lam, "mu": mu},
                                               "mu_assumed": p.mu is None, "criteria": _criteria_at(problem, px),
                                               "fomcon": {**_metrics_dict(fm), **fcrit}}
                    if "thesis" in entry:
                        ours, theirs = entry["criteria"][criterion], entry["thesis"]["criteria"][criterion]
                        entry["thesis"]["ours_at_most_theirs"] = bool(ours <= theirs * (1 + 1e-9))
                        outside = _outside_box(entry["thesis"]["parameters"], problem.bounds)
                        if method == "nm" and outside:
                            entry["thesis"]["outside_box"] = outside
                            entry["unbounded"] = _fminsearch_row(problem, theirs)
                    rows.append(entry)
                    if progress is not None:
                        progress(1)
    return {"settings": {"iterations": iterations, "population": dict(THESIS_POPULATION) if population is None else population,
                         "seed": seed, "dt_s": DT,
                         "horizons_s": HORIZON_S, "bounds": THESIS_BOUNDS, "fomcon": {"band_rad_s": FOMCON_BAND, "order": FOMCON_ORDER}},
            "rows": rows, "failed_candidates": failures, "wall_s": time.perf_counter() - started,
            "printed_fopid": {a: recompute_printed_fopid(a) for a in axes} if "fopid" in modes else {}}


def _outside_box(parameters: dict[str, float], bounds: dict[str, tuple[float, float]]) -> list[str]:
    """The printed parameters that lie outside the search box (Table 4.1)."""
    return [n for n, v in parameters.items() if not bounds[n][0] <= v <= bounds[n][1]]


def _fminsearch_row(problem: TuningProblem, theirs: float) -> dict[str, Any]:
    """Nelder-Mead as the thesis's fminsearch runs it, for a printed row outside Table 4.1's box:
    no box (the gains kept >= 0, the orders in the law's domain), from the box's centre, fminsearch's
    default budget of 200 evaluations per parameter."""
    lo, hi = problem.box()
    floor = np.array([0.0 if n in ("kp", "ki", "kd") else 1e-3 for n in problem.names])
    res = nelder_mead(problem.cost, lo, hi, evaluations=200 * len(problem.names), above=floor)
    x = np.array(res.x, float)
    criteria = _criteria_at(problem, x)
    t, y, _ = problem.response(x)
    return {"parameters": dict(zip(problem.names, (float(v) for v in x))), "criteria": criteria,
            "metrics": _metrics_dict(step_metrics(t, np.nan_to_num(y), setpoint=1.0, final_value=1.0)),
            "evaluations": res.evaluations, "at_most_theirs": bool(criteria[problem.criterion] <= theirs * (1 + 1e-9))}


def _fmt(v: Any, width: int = 9) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-".rjust(width)
    if isinstance(v, float) and (abs(v) < 1e-3 and v != 0):
        return f"{v:.3e}".rjust(width)
    return f"{v:.4f}".rjust(width) if isinstance(v, float) else str(v).rjust(width)


def format_tables(study: dict[str, Any]) -> str:
    """The study as Markdown tables in the thesis's layout, the thesis's row under each of ours."""
    out = []
    for (axis, mode), table in TABLES.items():
        rows = [r for r in study["rows"] if r["axis"] == axis and r["mode"] == mode]
        if not rows:
            continue
        names = ["kp", "ki", "kd"] + (["lambda", "mu"] if mode == "fopid" else [])
        out.append(f"### {mode.upper()} {axis} (thesis Table {table})\n")
        head = ["tuner", "index", "row", *names, "%Mp", "tr s", "ts s", "IAE", "ISE", "ITAE", "ITSE"]
        if mode == "fopid":
            head += ["%Mp FOMCON", "tr FOMCON", "ts FOMCON"]
        out.append("| " + " | ".join(head) + " |")
        out.append("|" + "---|" * len(head))
        for r in rows:
            c, m = r["criteria"], r["metrics"]
            cells = [r["method"].upper(), r["criterion"].upper(), "ours", *(_fmt(r["parameters"][n]) for n in names),
                     _fmt(m["overshoot_pct"]), _fmt(m["rise_s"]), _fmt(m["settling_s"]), *(_fmt(c[k]) for k in CRITERIA)]
            if mode == "fopid":
                f = r["fomcon"]
                cells += [_fmt(f["overshoot_pct"]), _fmt(f["rise_s"]), _fmt(f["settling_s"])]
            out.append("| " + " | ".join(cells) + " |")
            th = r.get("thesis")
            if th:
                tc = th["criteria"]
                if mode == "iopid":
                    pm = th["printed"]
                    figs = [_fmt(pm["overshoot_pct"]), _fmt(pm["rise_s"]), _fmt(pm["settling_s"])]
                else:
                    figs = ["-", "-", "-"]
                better = "" if th["ours_at_most_theirs"] else " (ours worse)"
                if th.get("outside_box"):
                    better += f" ({', '.join(th['outside_box'])} outside Table 4.1)"
                cells = ["", "", "thesis" + (" (mu assumed 1)" if th.get("mu_assumed") else "") + better,
                         *(_fmt(th["parameters"][n]) for n in names), *figs, *(_fmt(tc[k]) for k in CRITERIA)]
                if mode == "fopid":
                    f = th["fomcon"]
                    cells += [_fmt(f["overshoot_pct"]), _fmt(f["rise_s"]), _fmt(f["settling_s"])]
                out.append("| " + " | ".join(cells) + " |")
                ub = r.get("unbounded")
                if ub:
                    um, uc = ub["metrics"], ub["criteria"]
                    label = "NM without the box (as fminsearch)" + ("" if ub["at_most_theirs"] else " (worse than the thesis)")
                    cells = ["", "", label, *(_fmt(ub["parameters"][n]) for n in names), _fmt(um["overshoot_pct"]),
                             _fmt(um["rise_s"]), _fmt(um["settling_s"]), *(_fmt(uc[k]) for k in CRITERIA)]
                    if mode == "fopid":
                        cells += ["-", "-", "-"]
                    out.append("| " + " | ".join(cells) + " |")
        out.append("")
        if mode == "iopid":
            out.append("The thesis rows give its gains and its printed figures; their IAE..ITSE are computed "
                       "with the same loop as ours (the nodes' discrete law, 10 ms). Where a printed NM row lies outside "
                       "Table 4.1's box (the thesis's fminsearch takes no bounds), Nelder-Mead is also run without the box "
                       "(gains >= 0, from the box's centre, fminsearch's default 200 evaluations per parameter).\n")
        else:
            out.append("Tables 4.3 and 4.5 print no step figures; the thesis rows' figures are computed with FOMCON's "
                       "settings (last three columns) and their criteria with the nodes' law.\n")
    for axis, rows in study.get("printed_fopid", {}).items():
        out.append(f"### Printed FOPID rows recomputed, {axis} (Table {TABLES[(axis, 'fopid')]})\n")
        out.append("| row | kp | ki | kd | lambda | mu | %Mp FOMCON | tr s | ts s | %Mp nodes' law | overshoot quoted in the text |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            f, n = r["fomcon"], r["node_law"]
            mu = _fmt(r["mu"]) + (" (assumed)" if r["mu_assumed"] else "")
            q = r["quoted_overshoot_pct"]
            agree = "" if q is None else (" (agrees)" if abs(f["overshoot_pct"] - q) <= 0.3 * q + 2 else " (disagrees)")
            out.append(f"| {r['row']} | {_fmt(r['kp'])} | {_fmt(r['ki'])} | {_fmt(r['kd'])} | {_fmt(r['lambda'])} | {mu} | "
                       f"{_fmt(f['overshoot_pct'])} | {_fmt(f['rise_s'])} | {_fmt(f['settling_s'])} | {_fmt(n['overshoot_pct'])} | "
                       f"{'-' if q is None else f'about {q:g}'}{agree} |")
        out.append("")
    return "\n".join(out)


def plot_tables(study: dict[str, Any], folder: Path) -> list[Path]:
    """One PNG per table: step responses of the 12 rows (3 tuners x 4 criteria), the thesis's gains dashed where known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    paths = []
    for (axis, mode), table in TABLES.items():
        rows = [r for r in study["rows"] if r["axis"] == axis and r["mode"] == mode]
        if not rows:
            continue
        fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharey=True)
        for ax, method in zip(axes, METHODS):
            for r in (r for r in rows if r["method"] == method):
                line, = ax.plot(r["response"]["t"], r["response"]["y"], label=f"{r['criterion'].upper()} (ours)")
                th = r.get("thesis", {}).get("response")
                if th:
                    ax.plot(th["t"], th["y"], "--", color=line.get_color(), alpha=0.6, label=f"{r['criterion'].upper()} (thesis gains)")
            ax.set_title(method.upper())
            ax.set_xlabel("time [s]")
            ax.legend(fontsize=7, loc="best")
        axes[0].set_ylabel(f"{axis} (unit step) [rad]")
        paths.append(save_figure(fig, list(axes), f"{mode.upper()} {axis}: step responses of the tuned rows (thesis Table {table})",
                                 folder / f"table_{table.replace('.', '_')}_{axis}_{mode}.png"))
    return paths


def main(argv: list[str] | None = None, prog: str = "trms tune study") -> int:
    """Entry point of ``trms tune study``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("tuning-study"), help="output folder (default tuning-study/)")
    ap.add_argument("--iterations", type=int, default=20, help="PSO iterations / GA generations (default 20, the thesis's)")
    ap.add_argument("--population", type=int, default=None,
                    help="swarm and population of every tuner (default: the thesis's, PSO 50, GA 100; NM 21 x 20 evaluations)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--axes", nargs="+", choices=AXES, default=list(AXES))
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.iterations < 1 or (args.population is not None and args.population < 2):
        print(f"trms tune study: --iterations must be >= 1 and --population >= 2, got {args.iterations} and {args.population}",
              file=sys.stderr)
        return 2
    total = len(args.axes) * 2 * len(METHODS) * len(CRITERIA)
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="tunings", unit="tuning")
    try:
        study = run_study(iterations=args.iterations, population=args.population, seed=args.seed, axes=tuple(args.axes),
                          progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "study.json").write_text(json.dumps(study, indent=1, default=float), encoding="utf-8")
    tables = format_tables(study)
    (args.out / "study.md").write_text(tables, encoding="utf-8")
    figs = plot_tables(study, args.out)
    io_rows = [r for r in study["rows"] if r["mode"] == "iopid" and "thesis" in r]
    worse = [f"{r['axis']} {r['method'].upper()}-{r['criterion'].upper()}" for r in io_rows if not r["thesis"]["ours_at_most_theirs"]]
    print(tables)
    print(f"{len(study['rows'])} tunings in {study['wall_s']:.1f} s ({study['failed_candidates']} candidates failed and cost 1e3); "
          f"IOPID rows at least as good as the thesis's printed gains under the same criterion and loop: "
          f"{len(io_rows) - len(worse)}/{len(io_rows)}" + (f" (not: {', '.join(worse)})" if worse else ""))
    outside = [r for r in io_rows if "unbounded" in r]
    if outside:
        beaten = sum(r["unbounded"]["at_most_theirs"] for r in outside)
        print(f"printed rows outside Table 4.1's box: {len(outside)}; Nelder-Mead without the box (as fminsearch) at least as good "
              f"on {beaten}/{len(outside)}; with the box or without it: {len(io_rows) - len(worse) + beaten}/{len(io_rows)}")
    print(f"wrote {args.out / 'study.json'}, {args.out / 'study.md'}, " + ", ".join(str(p) for p in figs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
