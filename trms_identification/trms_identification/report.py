"""The identification report: three linear methods and two fractional-order models on the same data,
and the nonlinear model, the identified linear model and the measurement side by side.

``trms identify DATA [--out DIR] [--axes pitch,yaw] [--params FILE] [--input-scale S]`` reads a bag
or an interchange CSV (:func:`trms_identification.datasets.load`), and for each axis (pitch from the
main rotor's voltage, yaw from the tail rotor's) fits, on the whole record as the thesis does
(or on its first ``split``, the rest validating):

- ``oe``: the thesis's "fminsearch" output-error fit, 3rd order for pitch (eq. 3.1), 2nd for yaw (eq. 3.2);
- ``arx``: ARX [3 3 1] / [2 2 1] by least squares (thesis section 3.4.2);
- ``armax``: ARMAX [3 3 3 1] / [2 2 2 1] by a prediction-error method;
- ``fo1``, ``fo2``: ``K e^(-Ls) / (a s^alpha + 1)`` and its second-order variant (the thesis's recommendation).

Each is judged by MATLAB's ``compare`` fit of a pure simulation (and on the validation part),
residual whiteness and independence from the input (99 % bounds), AIC and BIC, and given as a
continuous transfer function. Everything works on deviations from the record's first sample (the
operating point). Outputs: ``report.json``, ``report.md``, ``<axis>_models.png`` (measured and every
model), ``<axis>_residuals.png`` and ``<axis>_three_models.png`` (thesis Figs. 3.34/3.35: nonlinear
model on the measured inputs, the ``oe`` model, the measurement).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trms_identification.datasets import Dataset, DatasetError, load
from trms_identification.fractional_id import fit_fractional
from trms_identification.identify import (
    ArmaxModel,
    IdentificationError,
    armax,
    arx,
    fit_percent,
    information_criteria,
    output_error,
    residual_analysis,
)

__all__ = ["STRUCTURES", "MethodResult", "identify_axis", "nonlinear_response", "closed_loop_evidence", "unstable_pole", "run_report",
           "main"]

AXES = {"pitch": 0, "yaw": 1}  # output column; the input is the same column of u (main -> pitch, tail -> yaw)
STRUCTURES = {
    "pitch": {"oe": {"n_poles": 3}, "arx": (3, 3, 1), "armax": (3, 3, 3, 1)},
    "yaw": {"oe": {"n_poles": 2}, "arx": (2, 2, 1), "armax": (2, 2, 2, 1)},
}
MIN_INPUT_STD_V = 1e-6
#: Share of what a voltage's own past leaves unexplained that the output's past explains, from which the record is
#: taken as closed loop (the voltage computed from the output): held open-loop voltages give under 0.01.
FEEDBACK_SHARE = 0.02
#: What closed-loop data means for each method, and what fits such a record.
CLOSED_LOOP_MEANING = {
    "oe": "the output-error fit takes the voltage as an independent input; in closed loop the voltage carries the "
          "measurement noise back (through the controller), so its estimate is biased",
    "arx": "least squares on the one-step predictor is biased where the noise model is wrong, and in closed loop the "
           "input is correlated with the noise",
    "armax": "the prediction-error method is consistent in closed loop only with the true noise model",
    "fo1": "as the output-error fit", "fo2": "as the output-error fit",
    "nonlinear": "one simulation over the whole record from its first state: the yaw axis integrates, so any error in "
                 "the yaw torque drifts without bound over a long record",
}
CLOSED_LOOP_FITS = ["identify the closed loop from the set-point (pitch_ref, yaw_ref) to the output instead of the voltage",
                    "judge the nonlinear model in windows re-initialised from the measured state, as trms diagnose does",
                    "for the integrating yaw axis, identify the yaw rate from the tail voltage rather than the yaw angle"]


@dataclass
class MethodResult:
    """One identified model of one axis."""

    method: str
    structure: str
    model: Any
    simulated: np.ndarray  # pure simulation on the whole record, rad (deviation)
    fit_estimation: float
    fit_validation: float | None  # None without a validation part (split = 1)
    white: bool
    independent: bool
    aic: float
    bic: float
    transfer_function: str
    autocorrelation: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    cross_correlation: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    bound: float = 0.0

    def summary(self) -> dict[str, Any]:
        val = None if self.fit_validation is None else round(self.fit_validation, 2)
        return {"structure": self.structure, "fit_estimation_percent": round(self.fit_estimation, 2),
                "fit_validation_percent": val, "residuals_white": self.white,
                "residuals_independent_of_input": self.independent, "aic": round(self.aic, 2), "bic": round(self.bic, 2),
                "transfer_function": self.transfer_function}


def _tf_text(tf) -> str:
    num = np.atleast_1d(np.squeeze(tf.num[0][0]))
    den = np.atleast_1d(np.squeeze(tf.den[0][0]))

    def poly(c):
        n = c.size - 1
        return " + ".join(f"{v:.4g}" + (f" s^{n - i}" if n - i > 1 else " s" if n - i == 1 else "") for i, v in enumerate(c))

    return f"({poly(num)}) / ({poly(den)})"


def identify_axis(ds: Dataset, axis: str, *, split: float = 1.0) -> tuple[list[MethodResult], dict[str, str]]:
    """Fit every method of :data:`STRUCTURES` (and the fractional models) to one axis; (results, failures by method)."""
    col = AXES[axis]
    u = ds.u[:, col] - ds.u[0, col]
    y = ds.y[:, col] - ds.y[0, col]
    if not np.std(u) > MIN_INPUT_STD_V:
        raise IdentificationError(f"{ds.report.source}: the {'main' if col == 0 else 'tail'} rotor's voltage is constant: "
                                  f"the {axis} model is not identifiable from this record")
    n_est = round(split * u.size)
    if n_est < 50 or (split < 1.0 and u.size - n_est < 20):
        raise IdentificationError(f"{ds.report.source}: {u.size} samples are too few to identify a {axis} model")
    if not np.std(u[:n_est]) > MIN_INPUT_STD_V:
        raise IdentificationError(f"{ds.report.source}: the input does not change in the estimation part (first {split:.0%}): "
                                  f"the {axis} model is not identifiable from it")
    ue, ye = u[:n_est], y[:n_est]
    spec = STRUCTURES[axis]
    out: list[MethodResult] = []
    failures: dict[str, str] = {}

    def add(method, structure, model, sim, pred_err, n_params, tf_text):
        e_sim = y - sim
        res = residual_analysis(pred_err, ue)
        ic = information_criteria(pred_err, n_params)
        fit_val = fit_percent(y[n_est:], sim[n_est:]) if n_est < y.size else None
        out.append(MethodResult(method, structure, model, sim, fit_percent(ye, sim[:n_est]), fit_val,
                                res.white, res.independent_of_input, ic["AIC"], ic["BIC"], tf_text, res.auto, res.cross, res.bound))
        return e_sim

    steps = [
        ("oe", lambda: _oe(ue, ye, u, ds.dt, spec["oe"]["n_poles"])),
        ("arx", lambda: _arx(ue, ye, u, ds.dt, spec["arx"])),
        ("armax", lambda: _armax(ue, ye, u, ds.dt, spec["armax"])),
        ("fo1", lambda: _fo(ue, ye, u, ds.dt, 1)),
        ("fo2", lambda: _fo(ue, ye, u, ds.dt, 2)),
    ]
    for method, run in steps:
        try:
            structure, model, sim, pred_err, n_params, tf_text = run()
        except (IdentificationError, np.linalg.LinAlgError, ValueError) as exc:
            failures[method] = str(exc)
            continue
        pole = unstable_pole(model, ds.dt)
        if pole is not None:
            z = pole if pole.imag else pole.real
            failures[method] = (f"unstable: a pole at z = {z:.5g} (|z| = {abs(pole):.5g}, outside the unit circle; continuous "
                                f"{np.log(pole).real / ds.dt:.3g} 1/s), so its simulation grows without bound")
            continue
        if not np.all(np.isfinite(sim)):
            failures[method] = "the identified model's simulation diverges (unstable model)"
            continue
        add(method, structure, model, sim, pred_err, n_params, tf_text)
    return out, failures


def unstable_pole(model: Any, dt: float) -> complex | None:
    """The identified model's pole farthest outside the unit circle (discrete) when it has one, else None: an
    unstable model's pure simulation grows without bound, so it is a failed fit, not a fit of -1e13 %."""
    if hasattr(model, "a"):  # ARX, ARMAX: A(q)
        poles = np.roots(np.asarray(model.a, float))
    elif hasattr(model, "tf"):  # output error: a continuous transfer function
        poles = np.exp(np.roots(np.atleast_1d(np.squeeze(model.tf.den[0][0]))) * dt)
    else:
        return None
    if poles.size == 0:
        return None
    worst = poles[int(np.argmax(np.abs(poles)))]
    return complex(worst) if abs(worst) > 1.0 + 1e-6 else None


def closed_loop_evidence(ds: Dataset) -> dict[str, Any]:
    """Whether the record was taken in closed loop: set-points in the record (a bag's set-point topics), or a
    voltage that its output's past predicts (the share of what the voltage's own past leaves unexplained that the
    output's last six samples explain, per axis; held open-loop voltages give under 0.01)."""
    shares = {}
    for axis, col in AXES.items():
        u, y = ds.u[:, col], ds.y[:, col]
        n, k0 = u.size, 7
        if n < 50 or not np.std(u) > MIN_INPUT_STD_V:
            continue
        target = u[k0:]
        own = np.column_stack([u[k0 - 1:n - 1], u[k0 - 2:n - 2], np.ones(n - k0)])
        both = np.column_stack([own] + [y[k0 - i:n - i] for i in range(1, 7)])

        left, right = (float(np.sum((target - r @ np.linalg.lstsq(r, target, rcond=None)[0]) ** 2)) for r in (own, both))
        shares[axis] = round((left - right) / left, 4) if left > 0 else 0.0
    setpoints = [k for k in ("pitch_ref", "yaw_ref") if k in ds.extras and np.any(np.isfinite(ds.extras[k]))]
    evidence = []
    if setpoints:
        evidence.append(f"the record carries set-points ({', '.join(setpoints)})")
    fed = {a: v for a, v in shares.items() if v >= FEEDBACK_SHARE}
    if fed:
        evidence.append("the output's past explains " + ", ".join(f"{100 * v:.0f} % of the {a} voltage's changes" for a, v in
                                                                  fed.items()) + " beyond its own past")
    return {"closed_loop": bool(evidence), "evidence": evidence, "feedback_share": shares}


def _oe(ue, ye, u, dt, n_poles):
    m = output_error(ue, ye, dt, n_poles=n_poles)
    sim = m.simulate(u)
    return f"OE {n_poles} poles, no zero", m, sim, ye - sim[:ue.size], n_poles + 1, _tf_text(m.tf)


def _arx(ue, ye, u, dt, orders):
    na, nb, nk = orders
    m = arx(ue, ye, na, nb, nk, dt)
    pred = ArmaxModel(m.a, m.b, m.nk, m.dt).predict(ue, ye)
    return f"ARX [{na} {nb} {nk}]", m, m.simulate(u), ye - pred, na + nb, _continuous(m)


def _armax(ue, ye, u, dt, orders):
    na, nb, nc, nk = orders
    m = armax(ue, ye, na, nb, nc, nk, dt)
    return f"ARMAX [{na} {nb} {nc} {nk}]", m, m.simulate(u), ye - m.predict(ue, ye), na + nb + nc, _continuous(m)


def _fo(ue, ye, u, dt, order):
    m = fit_fractional(ue, ye, dt, order=order)
    sim = m.simulate(u)
    return f"fractional order {order} with delay", m, sim, ye - sim[:ue.size], 2 * order + 2, m.describe()


def _continuous(m) -> str:
    try:
        return _tf_text(m.to_continuous())
    except (ValueError, np.linalg.LinAlgError) as exc:
        return f"no continuous equivalent ({exc})"


def nonlinear_response(ds: Dataset, *, params_file: str | None = None, input_scale: float = 1.0,
                       lock_pitch: bool = False, lock_yaw: bool = False) -> tuple[np.ndarray, str]:
    """Pitch and yaw (N, 2) rad of the nonlinear model on the measured inputs, from the measured initial state; and a note."""
    from trms_sim import load_params, simulate
    from trms_sim.model import rotor_steady_state

    params = load_params(params_file) if params_file else load_params()
    u = ds.u * input_scale
    note = f"nonlinear model ({params_file or 'feedback_33_220'}) on the measured inputs x {input_scale:g}"
    if lock_pitch or lock_yaw:
        note += f", {'pitch' if lock_pitch else 'yaw'} locked as in the experiment"
    over = float(np.max(np.abs(u)))
    if over > 2.5 + 1e-9:
        note += f"; inputs up to {over:.3g} V were clipped to the model's range [-2.5, 2.5] V (use --input-scale for another rig)"
    x0 = np.zeros(7)
    x0[0], x0[2] = ds.y[0]
    x0[1] = ds.extras.get("pitch_rate", np.zeros(1))[0]
    x0[3] = ds.extras.get("yaw_rate", np.zeros(1))[0]
    if all(k in ds.extras for k in ("tau_main", "tau_tail", "x_cross")):  # recorded by the simulator
        x0[4:] = [ds.extras[k][0] for k in ("tau_main", "tau_tail", "x_cross")]
    else:  # measured data: the rotors had been at the first voltages long enough
        x0[4:] = rotor_steady_state(u[0, 0], u[0, 1], params)
    tr = simulate(u[:-1], ds.dt, params=params, x0=x0, lock_pitch=lock_pitch, lock_yaw=lock_yaw)
    return tr.y, note


def _plot_models(ds, axis, results, n_est, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    col = AXES[axis]
    fig, ax = plt.subplots(figsize=(9, 5))
    ax.plot(ds.t, ds.y[:, col] - ds.y[0, col], color="black", linewidth=1.5, label="measured")
    for r in results:
        ax.plot(ds.t, r.simulated, linewidth=1, label=f"{r.method}: fit {r.fit_estimation:.1f} %"
                + ("" if r.fit_validation is None else f", validation {r.fit_validation:.1f} %"))
    if n_est < ds.t.size:
        ax.axvline(ds.t[n_est], color="grey", linestyle=":", label="estimation | validation")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{axis} change [rad]")
    ax.legend(loc="best", fontsize=8)
    return save_figure(fig, [ax], f"{axis}: identified models against the measurement (pure simulation)", path)


def _plot_residuals(axis, results, dt, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    fig, axes = plt.subplots(2, 1, figsize=(9, 6))
    for r in results:
        lags = np.arange(r.autocorrelation.size)
        axes[0].plot(lags * dt, r.autocorrelation, marker=".", linewidth=0.8, label=r.method)
        xl = np.arange(r.cross_correlation.size) - (r.cross_correlation.size - 1) // 2
        axes[1].plot(xl * dt, r.cross_correlation, marker=".", linewidth=0.8, label=r.method)
    for ax in axes:
        if results:
            ax.axhline(results[0].bound, color="grey", linestyle="--")
            ax.axhline(-results[0].bound, color="grey", linestyle="--", label="99 % bound")
        ax.set_xlabel("lag [s]")
        ax.legend(loc="best", fontsize=8)
    axes[0].set_ylabel("residual autocorrelation [-]")
    axes[1].set_ylabel("residual-input cross-correlation [-]")
    return save_figure(fig, list(axes), f"{axis}: residual tests (estimation part)", path)


def _plot_three(ds, axis, nonlinear, linear, note, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    col = AXES[axis]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    axes[0].plot(ds.t, ds.y[:, col], color="black", label="measured")
    axes[0].plot(ds.t, nonlinear[:, col], label="nonlinear model")
    if linear is not None:
        axes[0].plot(ds.t, ds.y[0, col] + linear, label="identified linear model (oe)")
    axes[0].set_ylabel(f"{axis} [rad]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].step(ds.t, ds.u[:, col], where="post", label=f"{'main' if col == 0 else 'tail'} rotor voltage")
    axes[1].set_ylabel("voltage [V]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(loc="best", fontsize=8)
    axes[1].text(0.01, 0.02, note, transform=axes[1].transAxes, fontsize=7)
    return save_figure(fig, list(axes), f"{axis}: nonlinear model, linear model and measurement (thesis Figs. 3.34/3.35)", path)


def run_report(source: str | Path, out_dir: str | Path, *, axes: tuple[str, ...] = ("pitch", "yaw"), dt: float = 0.01,
               split: float = 1.0, params_file: str | None = None, input_scale: float = 1.0,
               t_range: tuple[float, float] | None = None, lock_pitch: bool | None = None,
               lock_yaw: bool | None = None) -> dict[str, Any]:
    """Write the report for ``source`` into ``out_dir``; returns what ``report.json`` holds.

    The axis locks of the nonlinear model are the experiment's (from a bag's metadata) unless given.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds = load(source, dt=dt)
    if t_range is not None:
        keep = (ds.t >= t_range[0] - 1e-9) & (ds.t <= t_range[1] + 1e-9)
        if keep.sum() < 2:
            raise DatasetError(f"{source}: no samples in {t_range[0]:g}-{t_range[1]:g} s")
        ds = Dataset(ds.t[keep], ds.u[keep], ds.y[keep], {k: v[keep] for k, v in ds.extras.items()}, ds.dt, ds.report)
    meta = {}
    if Path(source).is_dir():
        from trms_identification.bag import experiment_metadata

        meta = experiment_metadata(source)
    locks = {"lock_pitch": bool(meta.get("lock_pitch", False)) if lock_pitch is None else lock_pitch,
             "lock_yaw": bool(meta.get("lock_yaw", False)) if lock_yaw is None else lock_yaw}
    nonlinear, note = nonlinear_response(ds, params_file=params_file, input_scale=input_scale, **locks)
    loop = closed_loop_evidence(ds)
    if loop["closed_loop"]:
        loop.update(meaning=CLOSED_LOOP_MEANING, what_fits=CLOSED_LOOP_FITS)
    report: dict[str, Any] = {"source": str(source), "data": ds.report.summary(), "dt_s": ds.dt, "split": split,
                              "operating_point": {"u_main_V": float(ds.u[0, 0]), "u_tail_V": float(ds.u[0, 1]),
                                                  "pitch_rad": float(ds.y[0, 0]), "yaw_rad": float(ds.y[0, 1])},
                              "loop": loop, "axes": {}, "nonlinear_model": note}
    for axis in axes:
        col = AXES[axis]
        nl_fit = fit_percent(ds.y[:, col], nonlinear[:, col])
        entry: dict[str, Any] = {"nonlinear_model_fit_percent": round(nl_fit, 2) if np.isfinite(nl_fit) else None}
        try:
            results, failures = identify_axis(ds, axis, split=split)
        except IdentificationError as exc:
            entry["identifiable"] = False
            entry["reason"] = str(exc)
            report["axes"][axis] = entry
            continue
        n_est = round(split * ds.t.size)
        entry["identifiable"] = True
        entry["methods"] = {r.method: r.summary() for r in results}
        entry["failed"] = failures
        key = (lambda r: r.fit_estimation) if split >= 1.0 else (lambda r: r.fit_validation)
        best = max(results, key=key) if results else None
        entry["best"] = best.method if best else None
        oe = next((r for r in results if r.method == "oe"), None)
        entry["plots"] = [str(_plot_models(ds, axis, results, n_est, out / f"{axis}_models.png").name),
                          str(_plot_residuals(axis, results, ds.dt, out / f"{axis}_residuals.png").name),
                          str(_plot_three(ds, axis, nonlinear, None if oe is None else oe.simulated, note,
                                          out / f"{axis}_three_models.png").name)]
        report["axes"][axis] = entry
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(_markdown(report))
    return report


def _markdown(report: dict[str, Any]) -> str:
    lines = [f"# Identification report: {report['source']}", "", f"Data: {report['data']}", "",
             f"Operating point (first sample): {report['operating_point']}; models describe deviations from it. "
             + (f"Estimation on the first {report['split']:.0%} of the record, validation on the rest."
                if report["split"] < 1 else "Estimated on the whole record, as the thesis's section 3.4 (no validation part)."), "",
             f"Nonlinear model: {report['nonlinear_model']}.", ""]
    loop = report.get("loop", {})
    if loop.get("closed_loop"):
        lines += ["## A closed-loop record", "", f"The record was taken in closed loop: {'; '.join(loop['evidence'])}. The voltage is "
                  "computed from the measured output, so the fits below from the voltage to the output mean less than on an "
                  "open-loop record:", ""]
        lines += [f"- {m}: {why}" for m, why in loop["meaning"].items()]
        lines += ["", "What fits such a record:", ""] + [f"- {w}" for w in loop["what_fits"]] + [""]
    for axis, e in report["axes"].items():
        lines += [f"## {axis}", ""]
        if not e.get("identifiable", False):
            lines += [f"Not identifiable: {e['reason']}", ""]
            continue
        lines += ["| method | structure | fit est. % | fit val. % | white | indep. of input | AIC | BIC | continuous model |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for m, r in e["methods"].items():
            val = "-" if r["fit_validation_percent"] is None else f"{r['fit_validation_percent']:.2f}"
            lines.append(f"| {m} | {r['structure']} | {r['fit_estimation_percent']:.2f} | {val} | "
                         f"{'yes' if r['residuals_white'] else 'no'} | {'yes' if r['residuals_independent_of_input'] else 'no'} | "
                         f"{r['aic']:.1f} | {r['bic']:.1f} | `{r['transfer_function']}` |")
        for m, why in e["failed"].items():
            lines.append(f"\n{m} failed: {why}")
        where = " on validation" if report["split"] < 1 else ""
        nl = e["nonlinear_model_fit_percent"]
        lines += ["", f"Best fit{where}: **{e['best']}**. The nonlinear model fits the measured {axis} by "
                  + ("(undefined: the measurement is constant)" if nl is None else f"{nl:.1f} %") + ".", ""]
        lines += [f"![{p}]({p})" for p in e["plots"]] + [""]
    return "\n".join(lines)


def main(argv: list[str] | None = None, prog: str = "trms identify") -> int:
    """Entry point of ``trms identify``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="bag folder or interchange CSV")
    ap.add_argument("--out", type=Path, default=Path("identification"), help="report folder (default: identification/)")
    ap.add_argument("--axes", default="pitch,yaw", help="axes to identify, comma-separated (default: pitch,yaw)")
    ap.add_argument("--dt", type=float, default=0.01, help="sample time to resample to, s (default 0.01)")
    ap.add_argument("--split", type=float, default=1.0,
                    help="fraction of the record used for estimation, the rest validates (default 1: all, as the thesis)")
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="use the record from this time on, s")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="use the record up to this time, s")
    ap.add_argument("--params", default=None, help="parameter file of the nonlinear model (default: the Feedback 33-220 set)")
    ap.add_argument("--lock-pitch", action="store_true", default=None, help="the nonlinear model with pitch locked "
                    "(default: as the bag's experiment says)")
    ap.add_argument("--lock-yaw", action="store_true", default=None, help="the nonlinear model with yaw locked")
    ap.add_argument("--input-scale", type=float, default=1.0, help="model voltage per measured volt, for another rig (default 1)")
    args = ap.parse_args(argv)
    axes = tuple(a.strip() for a in args.axes.split(",") if a.strip())
    bad = [a for a in axes if a not in AXES]
    if bad or not 0.1 <= args.split <= 1.0:
        print(f"trms identify: {'unknown axis ' + ', '.join(bad) if bad else f'--split must lie in [0.1, 1], got {args.split}'}",
              file=sys.stderr)
        return 2
    t_range = None
    if args.t_from is not None or args.t_to is not None:
        t_range = (args.t_from if args.t_from is not None else -np.inf, args.t_to if args.t_to is not None else np.inf)
    try:
        report = run_report(args.data, args.out, axes=axes, dt=args.dt, split=args.split, params_file=args.params,
                            input_scale=args.input_scale, t_range=t_range, lock_pitch=args.lock_pitch, lock_yaw=args.lock_yaw)
    except (DatasetError, IdentificationError) as exc:
        print(f"trms identify: {exc}", file=sys.stderr)
        return 2
    if report["loop"]["closed_loop"]:
        print(f"closed loop: {'; '.join(report['loop']['evidence'])} (what that means for each method, and what fits: report.md)")
    for axis, e in report["axes"].items():
        if not e.get("identifiable"):
            print(f"{axis}: not identifiable: {e['reason']}")
            continue
        which = "fit_estimation_percent" if args.split >= 1.0 else "fit_validation_percent"
        fits = ", ".join(f"{m} {r[which]:.1f} %" for m, r in e["methods"].items())
        label = "fit" if args.split >= 1.0 else "validation fit"
        nl = e["nonlinear_model_fit_percent"]
        failed = "".join(f"; {m} failed ({why.split(':')[0]})" for m, why in e["failed"].items())
        print(f"{axis}: {label} {fits}; best {e['best']}; nonlinear model " + ("-" if nl is None else f"{nl:.1f} %") + failed)
    print(f"report: {args.out / 'report.md'}")
    return 0
