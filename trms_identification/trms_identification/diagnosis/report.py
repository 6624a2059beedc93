"""A diagnosis written out: ``report.json``, ``report.md``, PNG plots and ``extended.yaml`` (the
nominal parameter file with the corrected parameters and the accepted effects, for the simulator
node, the batch simulation and the tuner)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from trms_identification.datasets import Dataset, DatasetError
from trms_sim.effects import effects_spec
from trms_sim.params import ModelConfig, dump_config
from trms_sim.terms import terms_spec

from .change import change_text
from .core import Diagnosis
from .windows import OUTPUTS

__all__ = ["check_inputs", "report_dict", "write_report", "change_text", "parameters_text", "left", "left_text"]

#: The verdicts' factor: a model within this many times the data's noise explains it (``diagnose``'s ``noise_factor``).
NOISE_FACTOR = 5.0


def left(d: Diagnosis) -> dict[str, dict[str, float]]:
    """What each model leaves per output on the validation windows: RMS error (rad) and times the noise."""
    out = {}
    for o, noise in d.noise_rad.items():
        nom, ext = d.rms_nominal_rad.get(o), d.rms_extended_rad.get(o, d.rms_nominal_rad.get(o))
        if nom is None:
            continue
        out[o] = {"noise_rad": round(noise, 6), "nominal_rms_rad": round(nom, 6), "extended_rms_rad": round(ext, 6),
                  "nominal_times_noise": round(nom / noise, 2), "extended_times_noise": round(ext / noise, 2)}
    return out


def left_text(d: Diagnosis) -> str:
    """One line per output: the validation error of the nominal and the extended model against the noise."""
    parts = []
    for o, v in left(d).items():
        mark = "within the noise" if v["extended_times_noise"] <= NOISE_FACTOR else "above the noise"
        parts.append(f"{o} {1e3 * v['nominal_rms_rad']:.3g} -> {1e3 * v['extended_rms_rad']:.3g} mrad RMS "
                     f"({v['extended_times_noise']:.3g} x the noise of {1e3 * v['noise_rad']:.2g} mrad: {mark})")
    return "; ".join(parts)

U_LIMIT_V = 2.5


def check_inputs(ds: Dataset, scale: float, limit_v: float | None = None) -> Dataset:
    """The dataset with voltages clipped to the rig's ``limit_v`` (its amplifier) and times ``scale``;
    a :class:`DatasetError` if they leave [-2.5, 2.5] V."""
    u = (ds.u if limit_v is None else np.clip(ds.u, -limit_v, limit_v)) * scale
    over = np.abs(u) > U_LIMIT_V + 1e-6
    if np.any(over):
        k = int(np.argmax(np.any(over, axis=1)))
        col = "u_main" if over[k, 0] else "u_tail"
        raise DatasetError(f"{ds.report.source}: {col} = {ds.u[k, 0 if col == 'u_main' else 1]:.4g} V at t = {ds.t[k]:.3f} s is outside "
                           f"the model's range [-2.5, 2.5] V (after x {scale:g}); give --input-scale (model volts per measured volt)")
    return Dataset(ds.t, u, ds.y, ds.extras, ds.dt, ds.report)


def report_dict(d: Diagnosis, source: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """What ``report.json`` holds."""
    out = {
        "source": source,
        "verdict": d.verdict,
        "findings": [{k: v for k, v in asdict(f).items() if k not in ("group", "at_bound") or v} for f in d.findings],
        "fit": {"nominal": d.fit_nominal, "extended": d.fit_extended},
        "simulation_scheme": d.scheme,
        "data_split": d.split,
        "noise_rad": {k: round(v, 6) for k, v in d.noise_rad.items()},
        "nominal_validation_rms_rad": {k: round(v, 6) for k, v in d.rms_nominal_rad.items()},
        "extended_validation_rms_rad": {k: round(v, 6) for k, v in d.rms_extended_rad.items()},
        "left": left(d),
        "departures": d.departures,
        "departures_extended": d.departures_extended,
        "tested": d.tested,
        "dropped_at_final_refit": d.dropped,
        "change_point": d.change,
        "elapsed_s": round(d.elapsed_s, 2),
    }
    if d.reason:
        out["reason"] = d.reason
    out.update(extra or {})
    return out


def _plots(d: Diagnosis, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    s = d.series
    if not s:
        return []
    names = []
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i, (ax, o) in enumerate(zip(axes, OUTPUTS)):
        ax.plot(s["t"], s["measured"][:, i], ".", markersize=1.5, color="black", label="measured")
        ax.plot(s["t"], s["nominal"][:, i], ".", markersize=1, label=f"nominal ({d.fit_nominal.get(o, float('nan')):.1f} %)")
        ax.plot(s["t"], s["extended"][:, i], ".", markersize=1, label=f"extended ({d.fit_extended.get(o, float('nan')):.1f} %)")
        ax.set_ylabel(f"{o} [rad]")
        ax.legend(loc="best", fontsize=8, markerscale=6)
    axes[1].set_xlabel("time [s] (validation windows, each simulated from the measured state)")
    names.append(save_figure(fig, list(axes), f"Diagnosis: {d.verdict}", out / "outputs.png").name)
    fig, axes = plt.subplots(2, 3, figsize=(13, 6))
    for i, o in enumerate(OUTPUTS):
        for label, key in (("nominal", "nominal"), ("extended", "extended")):
            r = s["measured"][:, i] - s[key][:, i]
            axes[i, 0].plot(s["t"], r, ".", markersize=1, label=label)
            axes[i, 1].plot(s["u"][:, 0], r, ".", markersize=1, label=label)
            axes[i, 2].plot(s["u"][:, 1], r, ".", markersize=1, label=label)
        axes[i, 0].set_xlabel("time [s]")
        axes[i, 1].set_xlabel("main rotor voltage [V]")
        axes[i, 2].set_xlabel("tail rotor voltage [V]")
        for ax in axes[i]:
            ax.set_ylabel(f"{o} residual [rad]")
            ax.legend(loc="best", fontsize=7, markerscale=6)
    names.append(save_figure(fig, list(axes.ravel()), "Residuals (measured - model) against time and inputs", out / "residuals.png").name)
    return names


def parameters_text(parameters: dict[str, dict[str, Any]], at_bound: list[str] | tuple[str, ...] = ()) -> str:
    """A finding's parameters in one line: value and unit, its nominal value where it has one (a wrong parameter; a
    missing term has none) and its 95 % interval where the data bounds it."""
    def one(k: str, v: dict[str, Any]) -> str:
        extra = ([f"nominal {v['nominal']:.4g}"] if v.get("nominal") is not None else []) + (
            [f"95 % {v['ci95'][0]:.4g}..{v['ci95'][1]:.4g}"] if v.get("ci95") else [])
        return (f"{k} = {v['value']:.4g} {v['unit']}" + (f" ({', '.join(extra)})" if extra else "")
                + (" [at the search's bound: not a physical estimate]" if k in at_bound else ""))
    return ", ".join(one(k, v) for k, v in parameters.items())


def _markdown(rep: dict[str, Any]) -> str:
    lines = [f"# Diagnosis of {rep['source']}", "", f"**Verdict: {rep['verdict']}**" + (f" ({rep['reason']})" if rep.get("reason") else ""),
             ""]
    if rep.get("left"):
        lines += ["| output | nominal model, RMS mrad | extended model, RMS mrad | noise, mrad | extended / noise |",
                  "|---|---|---|---|---|"]
        lines += [f"| {o} | {1e3 * v['nominal_rms_rad']:.3g} | {1e3 * v['extended_rms_rad']:.3g} | {1e3 * v['noise_rad']:.2g} | "
                  f"{v['extended_times_noise']:.3g} |" for o, v in rep["left"].items()]
        lines += ["", f"Validation windows, each simulated from the measured state; a model within {NOISE_FACTOR:g} times the "
                  "noise explains the data (`explained`); causes that leave more are `partly_explained`.", ""]
    lines += [f"Simulation scheme: {rep['simulation_scheme']}. Split: {rep['data_split']}.", ""]
    if "calibration" in rep:
        c = rep["calibration"]
        lines += ["## Calibration of the nominal model", "", f"{c['method']}: **{c['status']}** ({c['message']}). "
                  f"Validation fit before {c['fit_before']}, after {c['fit_after']}.", "",
                  "| parameter | nominal | calibrated | 95 % interval | at a bound |", "|---|---|---|---|---|"]
        lines += [f"| {k} | {v['nominal']:.4g} | {v['calibrated']:.4g} | "
                  + (f"{v['ci95'][0]:.4g} .. {v['ci95'][1]:.4g}" if v.get("ci95") else "-") + f" | {'yes' if v['at_bound'] else ''} |"
                  for k, v in c["parameters"].items()] + [""]
    if "pure_simulation_rms_rad" in rep:
        ps = rep["pure_simulation_rms_rad"]
        lines += ["## One simulation over the whole record (no windows)", "", "| model | pitch RMS rad | yaw RMS rad |", "|---|---|---|"]
        lines += [f"| {k} | {v['pitch']:.4g} | {v['yaw']:.4g} |" for k, v in ps.items()] + [""]
    if rep["fit"]["nominal"]:
        lines += ["## Fit (validation, MATLAB compare, %)", "", "| output | nominal | extended |", "|---|---|---|"]
        lines += [f"| {o} | {rep['fit']['nominal'][o]:.2f} | {rep['fit']['extended'][o]:.2f} |" for o in rep["fit"]["nominal"]] + [""]
    if rep["findings"]:
        lines += ["## Findings (by gain)", "", "| effect | channel | parameters | gain (fit points) | evidence |", "|---|---|---|---|---|"]
        for f in rep["findings"]:
            pars = parameters_text(f["parameters"], f.get("at_bound", []))
            gain = ", ".join(f"{k} {v:+.1f}" for k, v in f["gain"].items())
            lines.append(f"| {f['effect']} | {f['channel']} | {pars} | {gain} | {f['evidence']} |")
        lines.append("")
    terms = [f for f in rep["findings"] if f["effect"] == "term"]
    if terms:
        lines += ["## The extended model's equations", "", "The nominal equations (docs/model.md) with the missing terms found:", ""]
        for eq, lhs, rhs in (("pitch", "I1 d2psi/dt2", "M1 - M_FG - M_Bpsi - M_G"), ("yaw", "I2 d2phi/dt2", "M2 - M_Bphi - M_R")):
            extra = "".join(f" {v['value']:+.4g} {fname}" for f in terms if f["channel"] == eq for fname, v in f["parameters"].items())
            if extra:
                lines.append(f"    {lhs} = {rhs}{extra}      (N m)")
        lines.append("")
    if rep.get("change_point"):
        lines += ["## A change within the record", "", change_text(rep["change_point"]) + ".", ""]
    for key, what in (("departures_extended", "extended"), ("departures", "nominal")):
        if not rep.get(key) or (key == "departures_extended" and rep["verdict"] != "partly_explained"):
            continue
        lines += [f"## Where the {what} model departs most (validation windows)", "",
                  "| output | from s | to s | RMS rad | noise rad | region |", "|---|---|---|---|---|---|"]
        lines += [f"| {r['output']} | {r['from_s']} | {r['to_s']} | {r['rms_rad']} | {r['noise_rad']} | {r['region']} |"
                  for r in rep[key]] + [""]
    lines += [f"![{p}]({p})" for p in rep.get("plots", [])]
    return "\n".join(lines) + "\n"


def write_report(d: Diagnosis, out: Path, source: str, base: ModelConfig, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write report.json, report.md, the plots and extended.yaml; returns the report."""
    out.mkdir(parents=True, exist_ok=True)
    rep = report_dict(d, source, extra)
    rep["plots"] = _plots(d, out)
    if d.effects or (d.params is not None and d.params != base.params):
        spec = dict(base.effects)
        spec.update(effects_spec(d.effects))
        terms = {eq: dict(c) for eq, c in base.terms.items()}
        for eq, c in terms_spec(d.effects).items():
            terms.setdefault(eq, {}).update(c)
        ext = ModelConfig(params=d.params or base.params, effects=spec, terms=terms, name=f"{base.name or 'model'}_extended",
                          source=str(out / "extended.yaml"))
        dump_config(ext, out / "extended.yaml")
        rep["extended_parameter_file"] = str(out / "extended.yaml")
    (out / "report.json").write_text(json.dumps(rep, indent=2, default=float))
    (out / "report.md").write_text(_markdown(rep))
    return rep
