"""trms compare: one experiment in simulation (MIL) and on the rig or its emulator (HIL), side by side.

    trms compare [EXPERIMENT.yaml] [--model-file RIG.yaml | --rig HOST:PORT] [--gains GAINS.yaml] [--out DIR] [--improve]

The thesis's last step: each controller in model-in-the-loop and in hardware-in-the-loop, and why they
differ. The experiment (set-point profiles per axis and its length; the controllers' gains) runs

- in MIL on the graph's lock-step configuration, the simulator running the model (--mil-model:
  the nominal Feedback 33-220 set unless given), recorded as a bag;
- in HIL through the real graph's rig configuration: the hardware bridge to a real gateway
  (--rig HOST:PORT, --key-file) or to the rig emulator this command starts with --model-file
  (any parameter file: the effects, terms and parameters of a rig), in real time, recorded as a bag.

Then, per axis and step: rise, settling (2 %) and overshoot, IAE, ISE, ITAE and ITSE in MIL and HIL side
by side with their differences (compare.md, compare.json), the two runs overlaid (compare.png), and
the diagnosis of the HIL record against the model the MIL run used (diagnosis/): what the simulation
got wrong, and by how much. With --improve: retune both axes on the diagnosed (extended) model, and when
the new gains are better there, run the rig again with them and give the same table and the cost before and
after on the rig itself; it stops and says why where the diagnosis names nothing or the retuned gains are
not better in simulation.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["DEFAULT_EXPERIMENT", "load_experiment", "step_table", "run_mil", "run_hil", "compare", "main"]

#: Steps up and down on both axes, pitch and yaw apart (the coupling of each into the other shows).
DEFAULT_EXPERIMENT: dict[str, Any] = {
    "duration_s": 60.0,
    "setpoints": {"pitch": {"shape": "staircase", "levels": [0.0, 0.2, 0.35, 0.1], "dwell_s": 15.0},
                  "yaw": {"shape": "staircase", "levels": [0.0, 0.0, 0.5, -0.3, 0.2], "dwell_s": 12.0}},
}
GAIN_KEYS = ("mode", "kp", "ki", "kd", "lambda", "mu", "pitch_trim", "yaw_decoupling", "derivative_on_measurement",
             "derivative_filter_tf_s")
CRITERIA = ("iae", "ise", "itae", "itse")


class CompareError(ValueError):
    """An experiment or a run that cannot be compared; the message says what and where."""


#: The default gains' derivative filter, s: the demo's 10 ms turns one count of a 4096-count encoder (1.5 mrad)
#: into about a volt of derivative action, and the rotors chatter between the limits, in MIL as on the rig.
DEFAULT_DERIVATIVE_FILTER_S = 0.05


#: How much longer than the experiment the HIL graph runs (s): its start delay under load, and the shutdown after.
HIL_START_MARGIN_S = 8.0

#: The diagnosis's simulation window on the HIL record, s. A 60 s experiment's HIL record gives 21 windows, 10 of
#: them validating (the paired test's smallest p is 1/1024). With fewer, the rank test is the limit, not the data: in 4 s
#: windows (15, 7 validating, smallest p 1/128) the yaw cable of the test's drawn rig removed 99 % of the yaw's error
#: and was still taken out again by backward elimination on one HIL record of five (p above 0.05 over the 7), and
#: on another a pitch friction "changing" at 30 s passed at p = 0.046; 3 s windows named the dead zone and the
#: cable on all five records (0.1794 V for 0.1794, rest 0.093-0.094 rad for 0.092) and no change, and nothing on
#: the nominal emulator's records. (5 s windows had named the cable once in three records, 4 s windows thrice.)
DIAGNOSIS_WINDOW_S = 3.0

def _demo_gains() -> dict[str, dict[str, Any]]:
    """The demo's gains (tuned on the nominal model), with the derivative filter a rig's encoder needs."""
    cfg = yaml.safe_load((resources.files("trms_bringup") / "data" / "demo_closed_loop.yaml").read_text())
    return {k: {**{g: v for g, v in cfg[k].items() if g in GAIN_KEYS}, "derivative_filter_tf_s": DEFAULT_DERIVATIVE_FILTER_S}
            for k in ("pitch_controller", "yaw_controller")}


def load_experiment(path: Path | None, gains: Path | None = None, duration_s: float | None = None) -> dict[str, Any]:
    """The experiment: duration_s, setpoints (a profile per axis) and gains (the pitch_controller and
    yaw_controller parameter sections), from a YAML file or the default, the gains from gains or the demo's."""
    exp = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULT_EXPERIMENT.items()}
    if path is not None:
        try:
            doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise CompareError(f"{path}: cannot read the experiment ({exc})") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("setpoints", {}), dict):
            raise CompareError(f"{path}: expected a mapping with duration_s, setpoints (pitch, yaw) and optionally gains")
        unknown = set(doc) - {"duration_s", "setpoints", "gains", "description"}
        if unknown:
            raise CompareError(f"{path}: unknown key(s) {', '.join(sorted(unknown))} (duration_s, setpoints, gains)")
        exp.update(doc)
    from trms_control.profiles import ProfileError, profiles_from_mapping

    try:
        profiles_from_mapping(exp["setpoints"])
    except ProfileError as exc:
        raise CompareError(f"{path or 'the default experiment'}: {exc}") from None
    g = exp.get("gains")
    if gains is not None or isinstance(g, str):
        src = Path(gains if gains is not None else g)
        try:
            g = yaml.safe_load(src.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise CompareError(f"{src}: cannot read the gains ({exc})") from None
    g = g or _demo_gains()
    if not all(isinstance(g.get(k), dict) for k in ("pitch_controller", "yaw_controller")):
        raise CompareError("gains: expected the sections pitch_controller and yaw_controller (a controllers.yaml of trms tune "
                           "nonlinear, or the demo's)")
    exp["gains"] = {k: {p: v for p, v in g[k].items() if p in GAIN_KEYS} for k in ("pitch_controller", "yaw_controller")}
    if duration_s is not None:
        exp["duration_s"] = float(duration_s)
    if not float(exp["duration_s"]) >= 30.0:
        raise CompareError(f"duration_s must be at least 30 s (the diagnosis needs six windows), got {exp['duration_s']}")
    return exp


def run_mil(exp: dict[str, Any], out: Path, model_file: str | None = None, *, counts: int = 4096, noise_rad: float = 0.0) -> Path:
    """The experiment in simulation: the lock-step graph, composed, recorded to out/bag; the simulated sensor
    reads like the rig's (counts per revolution, white noise of noise_rad)."""
    from trms_bringup.closed_loop import run_closed_loop

    config = {"duration_s": float(exp["duration_s"]),
              "simulator": {"clock_mode": "simulated", "rate_hz": 100.0, "lockstep_channels": ["main", "tail"],
                            "encoder_quantum_rad": 2 * math.pi / counts, "pitch_noise_std_rad": float(noise_rad),
                            "yaw_noise_std_rad": float(noise_rad),
                            **({"model_file": str(model_file)} if model_file else {})},
              "setpoints": exp["setpoints"],
              "pitch_controller": {"axis": "pitch", **exp["gains"]["pitch_controller"], "sync_setpoint": True},
              "yaw_controller": {"axis": "yaw", **exp["gains"]["yaw_controller"], "sync_setpoint": True}}
    bag = out / "bag"
    run_closed_loop(config, out, bag=bag)
    return bag


def _emulator(model_file: str | None, noise_rad: float, counts: int, log: Path) -> tuple[subprocess.Popen, int]:
    cmd = [sys.executable, "-m", "trms_sim.emulator", "--port", "0", "--noise-rad", str(noise_rad), str(noise_rad), "--seed", "1",
           "--counts", str(counts)]
    if model_file:
        cmd += ["--model-file", str(model_file)]
    proc = subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        text = log.read_text(errors="replace")
        if m := re.search(r"listening on [^:\s]+:(\d+)", text):
            return proc, int(m.group(1))
        if proc.poll() is not None:
            raise CompareError(f"the rig emulator did not start: {text[-2000:]}")
        time.sleep(0.05)
    proc.kill()
    raise CompareError("the rig emulator did not say where it listens within 30 s")


def run_hil(exp: dict[str, Any], out: Path, *, model_file: str | None = None, rig: str | None = None, key_file: str = "",
            noise_rad: float = 0.0, counts: int = 4096) -> Path:
    """The experiment through the real graph's rig configuration in real time, recorded to out/bag: against
    the gateway rig (HOST:PORT) or the rig emulator started here with model_file."""
    out.mkdir(parents=True, exist_ok=True)
    emulator = None
    try:
        if rig is None:
            emulator, port = _emulator(model_file, noise_rad, counts, out / "emulator.log")
            host = "127.0.0.1"
        else:
            host, _, p = rig.rpartition(":")
            if not host or not p.isdigit():
                raise CompareError(f"--rig {rig}: expected HOST:PORT")
            port = int(p)
        sets = [f"trms_bridge.rig_host={host}", f"trms_bridge.rig_port={port}", f"trms_bridge.pitch_counts_per_rev={counts}",
                f"trms_bridge.yaw_counts_per_rev={counts}",
                f"trms_setpoint_generator.profiles_yaml={json.dumps(json.dumps(exp['setpoints']))}"]  # a YAML string of YAML
        if key_file:
            sets.append(f"trms_bridge.key_file={key_file}")
        for node, section in (("trms_pitch_controller", "pitch_controller"), ("trms_yaw_controller", "yaw_controller")):
            sets += [f"{node}.{k}={json.dumps(v)}" for k, v in exp["gains"][section].items()]
        bag = out / "bag"
        # the set-point generator counts from the first state it hears, which comes a moment after the graph starts
        # (seconds on a loaded machine): the run lasts long enough that the record, aligned at its first step, still
        # holds the whole experiment under a running loop
        cmd = [sys.executable, "-m", "trms_bringup.cli.bringup", "rig", "--record", str(bag), "--overwrite", "--isolated",
               "--duration", f"{float(exp['duration_s']) + HIL_START_MARGIN_S:g}", "--logs", str(out / "logs")]
        for s in sets:
            cmd += ["--set", s]
        log = out / "launch.log"
        with log.open("w") as fh:
            done = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, timeout=float(exp["duration_s"]) + 180.0)
        if done.returncode != 0:
            raise CompareError(f"the HIL run failed (exit {done.returncode}); its log: {log}\n{log.read_text(errors='replace')[-2000:]}")
        if emulator is not None and emulator.poll() is not None:
            raise CompareError(f"the rig emulator stopped during the run: {(out / 'emulator.log').read_text()[-2000:]}")
        return bag
    finally:
        if emulator is not None and emulator.poll() is None:
            emulator.terminate()
            emulator.wait(timeout=10)


def _steps(t: np.ndarray, ref: np.ndarray) -> list[tuple[float, float, float, float]]:
    """(t_start, t_end, from, to) of each step of a held reference."""
    change = np.flatnonzero(np.abs(np.diff(ref)) > 1e-9) + 1
    edges = [*change.tolist(), ref.size]
    out = []
    for a, b in itertools.pairwise(edges):
        out.append((float(t[a]), float(t[b - 1]), float(ref[a - 1]), float(ref[a])))
    return out


def first_step_s(ds: Any) -> float:
    """When the record's first set-point step comes (s from its start): where two records of one experiment align."""
    times = [st[0][0] for axis in ("pitch", "yaw") if (st := _steps(ds.t, np.nan_to_num(ds.extras.get(f"{axis}_ref", ds.t * 0))))]
    if not times:
        raise CompareError(f"{ds.report.source}: no set-point step in the record")
    return min(times)


def like(ds: Any, ref: Any) -> Any:
    """ds laid over the record ref of the same experiment: aligned at the first step, cut to its length."""
    return aligned(ds, first_step_s(ds) - first_step_s(ref), float(ref.t[-1]))


def aligned(ds: Any, shift_s: float, until_s: float = math.inf) -> Any:
    """The record with its time axis moved by -shift_s, cut to [0, until_s] s."""
    import dataclasses

    keep = (ds.t - shift_s >= -1e-9) & (ds.t - shift_s <= until_s + 1e-9)
    return dataclasses.replace(ds, t=ds.t[keep] - shift_s, u=ds.u[keep], y=ds.y[keep],
                               extras={k: v[keep] for k, v in ds.extras.items()})


def step_table(ds: Any) -> list[dict[str, Any]]:
    """Per axis and set-point step of a record: rise (10-90 %), settling (2 %), overshoot, IAE, ISE, ITAE, ITSE."""
    from trms_control.metrics import integral_criteria, step_metrics

    rows = []
    for i, axis in enumerate(("pitch", "yaw")):
        ref = ds.extras.get(f"{axis}_ref")
        if ref is None or not np.any(np.isfinite(ref)):
            raise CompareError(f"{ds.report.source}: no {axis} set-point in the record")
        ref = np.where(np.isfinite(ref), ref, 0.0)
        for t0, t1, a, b in _steps(ds.t, ref):
            keep = (ds.t >= t0) & (ds.t <= t1)
            if keep.sum() < 50:
                continue
            t, y = ds.t[keep], ds.y[keep, i]
            m = step_metrics(t, y, t_step=t0, setpoint=b, final_value=b)
            crit = integral_criteria(t, b - y)
            rows.append({"axis": axis, "step": f"{a:g} -> {b:g} rad at {t0:.1f} s", "rise_s": m.rise_time, "settling_s": m.settling_time,
                         "overshoot_pct": m.overshoot, **{k: crit[k.upper()] for k in CRITERIA}})
    return rows


def _num(v: float, digits: int = 3) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def table_markdown(mil: list[dict[str, Any]], hil: list[dict[str, Any]], gains: dict[str, Any], names: tuple[str, str] = ("MIL", "HIL")
                   ) -> str:
    """The thesis-style table: each step's metrics in both runs and their difference."""
    a, b = names
    lines = [f"| axis (controller) | step | rise s {a} / {b} | settling s {a} / {b} | overshoot % {a} / {b} | "
             + " | ".join(f"{k.upper()} {a} / {b} (diff)" for k in CRITERIA) + " |",
             "|---|---|---|---|---|" + "---|" * len(CRITERIA)]
    for m, h in zip(mil, hil):
        mode = gains[f"{m['axis']}_controller"].get("mode", "iopid").upper()
        crit = " | ".join(f"{_num(m[k])} / {_num(h[k])} ({_num(h[k] - m[k], 2)})" for k in CRITERIA)
        lines.append(f"| {m['axis']} ({mode}) | {m['step']} | {_num(m['rise_s'])} / {_num(h['rise_s'])} | "
                     f"{_num(m['settling_s'])} / {_num(h['settling_s'])} | {_num(m['overshoot_pct'])} / {_num(h['overshoot_pct'])} | "
                     f"{crit} |")
    return "\n".join(lines)


def record_cost(rows: list[dict[str, Any]]) -> float:
    """The experiment's cost on a record: the ITAE of every step of both axes, summed."""
    return float(sum(r["itae"] for r in rows))


def _plot(runs: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trms_sim.figures import save_figure

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for name, ds in runs.items():
        for i, axis in enumerate(("pitch", "yaw")):
            axes[i].plot(ds.t, ds.y[:, i], label=f"{axis} {name}")
        axes[2].plot(ds.t, ds.u[:, 0], label=f"u_main {name}")
        axes[2].plot(ds.t, ds.u[:, 1], label=f"u_tail {name}")
    first = next(iter(runs.values()))
    for i, axis in enumerate(("pitch", "yaw")):
        axes[i].plot(first.t, first.extras[f"{axis}_ref"], "k--", linewidth=0.8, label=f"{axis} set-point")
        axes[i].set_ylabel(f"{axis} [rad]")
        axes[i].legend(loc="best", fontsize=8)
    axes[2].set_ylabel("voltage [V]")
    axes[2].set_xlabel("time from the record's start [s]")
    axes[2].legend(loc="best", fontsize=7, ncol=2)
    return save_figure(fig, list(axes), " against ".join(runs), path)


def _load(bag: Path, what: str = "") -> Any:
    from trms_identification.datasets import DatasetError, load

    try:
        return load(bag, dt=0.01)
    except DatasetError as exc:
        raise CompareError(f"{what or bag}: no usable record ({exc}); what was recorded is kept in {bag}") from None


#: A loop whose angle stays this far from its set-point this long has left its working range (rad, s).
UNSTABLE_ERROR_RAD, UNSTABLE_FOR_S = 1.0, 3.0


def unstable(ds: Any) -> str | None:
    """Why the record's loop is not holding (an angle far from its set-point for seconds, or not finite); None if it is."""
    for i, axis in enumerate(("pitch", "yaw")):
        if not np.all(np.isfinite(ds.y[:, i])):
            return f"the {axis} angle is not finite"
        ref = ds.extras.get(f"{axis}_ref")
        if ref is None:
            continue
        far = np.abs(np.nan_to_num(ref) - ds.y[:, i]) > UNSTABLE_ERROR_RAD
        run = 0
        for k, f in enumerate(far):
            run = run + 1 if f else 0
            if run * ds.dt >= UNSTABLE_FOR_S:
                return (f"the {axis} angle stayed more than {UNSTABLE_ERROR_RAD:g} rad from its set-point for {UNSTABLE_FOR_S:g} s "
                        f"(from {ds.t[k] - UNSTABLE_FOR_S:.1f} s)")
    return None


def _diagnose(ds: Any, model_file: str | None, out: Path, progress: bool, window_s: float) -> Any:
    from trms_identification.diagnosis import diagnose
    from trms_identification.diagnosis.report import write_report
    from trms_sim.params import load_config
    from trms_sim.terms import model_effects

    base = load_config(model_file)
    if model_effects(base):
        raise CompareError(f"{model_file}: the MIL model carries effects or terms; the diagnosis starts from a model's parameters "
                           "(give a parameter file without them as --mil-model)")
    d = diagnose(ds, params=base.params, window_s=window_s, progress=progress)
    write_report(d, out, str(ds.report.source), base)
    return d


def tuning_profile(mil: Any) -> Any:
    """The experiment's set-point steps as the nonlinear tuner's profile (from the MIL record's set-points)."""
    from trms_control.nonlinear_tuning import StepProfile

    steps = {axis: tuple((t0, b) for t0, _, _, b in _steps(mil.t, np.nan_to_num(mil.extras[f"{axis}_ref"]))) for axis in ("pitch", "yaw")}
    return StepProfile(pitch=steps["pitch"], yaw=steps["yaw"], horizon_s=float(mil.t[-1]))


def _retune(d: Any, gains: dict[str, Any], profile: Any, *, iterations: int, population: int
            ) -> tuple[dict[str, Any], float, float, list[str]]:
    """New gains tuned on the extended model, the extended model's cost of the old and the new gains, and the effects
    the retune had to leave out."""
    from trms_control.controller import ControllerConfig
    from trms_control.nonlinear_tuning import DEMO_BOUNDS, DEMO_PENALTY, NonlinearProblem, node_parameters, tune_nonlinear
    from trms_sim.effects import Effect

    # the tuner's closed loop takes the effects inside the equations and dead zones; another one on the input
    # (backlash, a delay) or the output (a sensor offset) is left out of the retune and named in the result
    usable = [e for e in d.effects if (type(e).input_stage is Effect.input_stage and type(e).output_stage is Effect.output_stage)
              or e.name == "dead_zone"]
    left_out = [e.name for e in d.effects if e not in usable]
    modes = {a: gains[f"{a}_controller"].get("mode", "iopid") for a in ("pitch", "yaw")}
    tf = {a: float(gains[f"{a}_controller"].get("derivative_filter_tf_s", 0.01)) for a in ("pitch", "yaw")}  # kept as in use
    problem = NonlinearProblem(params=d.params, effects=tuple(usable), pitch_mode=modes["pitch"], yaw_mode=modes["yaw"],
                               bounds=dict(DEMO_BOUNDS), penalty=DEMO_PENALTY, profile=profile,
                               base_pitch=ControllerConfig(derivative_on_measurement=True, d_filter_tf=tf["pitch"]),
                               base_yaw=ControllerConfig(derivative_on_measurement=True, d_filter_tf=tf["yaw"]))
    x_old = np.array([float(gains[f"{n.split('.')[0]}_controller"].get(n.split(".")[1], 0.0)) for n in problem.names])
    lo, hi = problem.box()
    x_old = np.clip(x_old, lo, hi)
    res = tune_nonlinear(problem, "pso", seed=0, iterations=iterations, population=population, x0=dict(zip(problem.names, x_old)))
    old, new = (float(c) for c in problem.batch_cost(np.stack([x_old, res.optim.x])))
    params = node_parameters(res)
    return {f"{a}_controller": {**{p: v for p, v in params[f"{a}_controller"].items() if p in GAIN_KEYS}, "derivative_filter_tf_s": tf[a]}
            for a in ("pitch", "yaw")}, old, new, left_out


def compare(exp: dict[str, Any], out: Path, *, model_file: str | None = None, mil_model: str | None = None, rig: str | None = None,
            key_file: str = "", improve: bool = False, noise_rad: float = 0.0, counts: int = 4096, tune_iterations: int = 30,
            tune_population: int = 30, window_s: float = DIAGNOSIS_WINDOW_S,
            progress: bool = True, overwrite: bool = False) -> dict[str, Any]:
    """Run the comparison (module docstring); returns what compare.json holds. window_s: the diagnosis's simulation
    window on the HIL record, s; overwrite: replace the runs of an earlier comparison in out."""
    runs = [out / d for d in ("mil", "hil", "hil_improved", "diagnosis") if (out / d).exists()]
    if runs and not overwrite:
        raise CompareError(f"{out}: holds an earlier comparison ({', '.join(r.name for r in runs)}); give another --out or "
                           "--overwrite")
    for r in runs:
        shutil.rmtree(r)
    out.mkdir(parents=True, exist_ok=True)
    say = print if progress else (lambda *a, **k: None)
    started = time.monotonic()
    say("MIL: the experiment in simulation (lock-step) ...", flush=True)
    mil = _load(run_mil(exp, out / "mil", mil_model, counts=counts, noise_rad=noise_rad), "the MIL run")
    why = unstable(mil)
    if why:  # never onto a rig with gains that do not hold the simulation
        raise CompareError(f"the gains do not hold the loop in simulation ({why}): not run on the rig; the MIL bag is "
                           f"{out / 'mil' / 'bag'}")
    say(f"HIL: the experiment on {'the rig at ' + rig if rig else 'the rig emulator'} in real time ({exp['duration_s']:g} s) ...",
        flush=True)
    where = f"the rig at {rig}" if rig else "the rig emulator"
    hil = _load(run_hil(exp, out / "hil", model_file=model_file, rig=rig, key_file=key_file, noise_rad=noise_rad, counts=counts),
                f"the HIL run on {where} (did it answer? the bridge's log: {out / 'hil' / 'launch.log'})")
    why = unstable(hil)
    if why:
        raise CompareError(f"the loop did not hold on {where} ({why}); both bags are kept: {out / 'mil' / 'bag'}, {out / 'hil' / 'bag'}")
    # the set-point generator counts from the first state it hears; in real time that comes a moment after the
    # recording starts: the records are laid over each other at their first step, the HIL one cut to the MIL's length
    hil_same = like(hil, mil)
    rows_mil, rows_hil = step_table(mil), step_table(hil_same)
    if [r["step"].split(" at ")[0] for r in rows_mil] != [r["step"].split(" at ")[0] for r in rows_hil]:
        raise CompareError("the MIL and HIL records hold different set-point steps (was a run cut short?)")
    plot = _plot({"MIL": mil, "HIL": hil_same}, out / "compare.png")
    say("diagnosis of the HIL record against the MIL model ...", flush=True)
    d = _diagnose(hil, mil_model, out / "diagnosis", progress=False, window_s=window_s)
    result: dict[str, Any] = {"experiment": exp, "model_file": model_file, "mil_model": mil_model or "feedback_33_220", "rig": rig,
                              "mil": rows_mil, "hil": rows_hil, "cost_mil": record_cost(rows_mil), "cost_hil": record_cost(rows_hil),
                              "plot": plot.name, "diagnosis": {"verdict": d.verdict, "findings": [_finding(f) for f in d.findings],
                                                               "validation_rms_rad": {"nominal": d.rms_nominal_rad,
                                                                                      "extended": d.rms_extended_rad}}}
    if improve:
        result["improve"] = _improve(exp, out, d, rows_hil, mil, model_file=model_file, rig=rig, key_file=key_file, noise_rad=noise_rad,
                                     counts=counts, iterations=tune_iterations, population=tune_population, say=say)
    result["wall_s"] = round(time.monotonic() - started, 1)
    (out / "compare.json").write_text(json.dumps(result, indent=1, default=float))
    (out / "compare.md").write_text(_markdown(result))
    return result


def _finding(f: Any) -> str:
    what = f"parameter {f.group}" if f.effect == "parameter" else f"{f.effect} on {f.channel}"
    pars = ", ".join(f"{k} {v['value']:.4g}" + (f" (nominal {v['nominal']:.4g})" if "nominal" in v else "")
                     for k, v in f.parameters.items())
    return f"{what}: {pars}"


def _improve(exp: dict[str, Any], out: Path, d: Any, rows_before: list[dict[str, Any]], mil: Any, *, model_file: str | None,
             rig: str | None,
             key_file: str, noise_rad: float, counts: int, iterations: int, population: int, say: Any) -> dict[str, Any]:
    if not d.findings:
        say("improve: the diagnosis names nothing the simulation got wrong: nothing to retune for", flush=True)
        return {"done": False, "reason": "the diagnosis names nothing the simulation got wrong"}
    say("improve: retuning both axes on the extended model ...", flush=True)
    gains, old, new, left_out = _retune(d, exp["gains"], tuning_profile(mil), iterations=iterations, population=population)
    if left_out:
        say(f"improve: retuned without {', '.join(left_out)} (the tuner's closed loop does not take it)", flush=True)
    if not new < old:
        reason = f"the retuned gains are not better on the extended model (cost {new:.4g} against {old:.4g} for the gains in use)"
        say(f"improve: {reason}", flush=True)
        return {"done": False, "reason": reason, "extended_cost_old": old, "extended_cost_new": new, "left_out": left_out}
    (out / "improved_controllers.yaml").write_text(yaml.safe_dump(gains, sort_keys=False))
    say(f"improve: extended-model cost {old:.4g} -> {new:.4g}; the rig again with the new gains ...", flush=True)
    exp2 = {**exp, "gains": gains}
    after = _load(run_hil(exp2, out / "hil_improved", model_file=model_file, rig=rig, key_file=key_file, noise_rad=noise_rad,
                          counts=counts), "the HIL run with the retuned gains")
    why = unstable(after)
    if why:
        say(f"improve: the retuned gains did not hold the rig ({why}); the bag is kept in {out / 'hil_improved' / 'bag'}", flush=True)
        return {"done": False, "reason": f"the retuned gains did not hold the rig: {why}", "gains": gains, "extended_cost_old": old,
                "extended_cost_new": new, "left_out": left_out}
    after = like(after, mil)
    rows_after = step_table(after)
    _plot({"HIL, gains in use": like(_load(out / "hil" / "bag"), mil), "HIL, retuned": after}, out / "improve.png")
    return {"done": True, "gains": gains, "extended_cost_old": old, "extended_cost_new": new, "left_out": left_out, "hil_after": rows_after,
            "rig_cost_before": record_cost(rows_before), "rig_cost_after": record_cost(rows_after), "plot": "improve.png",
            "table": table_markdown(rows_before, rows_after, gains, ("before", "after"))}


def _rms_text(rms: dict[str, dict[str, float]]) -> str:
    """'pitch 57.3 -> 1.25 mrad, yaw ...' from the diagnosis's validation errors (rad) per model and axis."""
    nominal, extended = rms.get("nominal") or {}, rms.get("extended") or {}
    return ", ".join(f"{axis} {1e3 * nominal[axis]:.3g} -> {1e3 * extended[axis]:.3g} mrad" if axis in extended
                     else f"{axis} {1e3 * nominal[axis]:.3g} mrad" for axis in nominal) or "not measured"


def _markdown(r: dict[str, Any]) -> str:
    exp = r["experiment"]
    where = f"the rig at {r['rig']}" if r["rig"] else f"the rig emulator with {r['model_file'] or 'the nominal model'}"
    lines = [f"# MIL against HIL: {exp['duration_s']:g} s of set-point steps", "",
             f"MIL: the lock-step simulation of {r['mil_model']}. HIL: the real graph (bridge, controllers, set-points, "
             f"recorder) against {where}, in real time. Same gains, same set-points.", "",
             table_markdown(r["mil"], r["hil"], exp["gains"]), "",
             f"Cost of the experiment (ITAE summed over every step of both axes): MIL {r['cost_mil']:.4g}, HIL {r['cost_hil']:.4g}.", "",
             f"![MIL and HIL]({r['plot']})", "", "## What the simulation got wrong (the diagnosis of the HIL record)", "",
             f"Verdict: **{r['diagnosis']['verdict']}**. " + ("; ".join(r["diagnosis"]["findings"]) or "nothing named") + ".",
             f"Validation RMS error, the MIL model -> the extended one: {_rms_text(r['diagnosis']['validation_rms_rad'])}. "
             "The report: diagnosis/report.md.", ""]
    imp = r.get("improve")
    if imp is not None:
        lines += ["## The improvement loop on the rig", ""]
        if not imp["done"]:
            lines += [f"Stopped: {imp['reason']}.", ""]
        else:
            lines += [f"Retuned on the extended model (cost there {imp['extended_cost_old']:.4g} -> {imp['extended_cost_new']:.4g}); "
                      f"on the rig the cost went {imp['rig_cost_before']:.4g} -> {imp['rig_cost_after']:.4g}.", "",
                      imp["table"], "", f"![before and after]({imp['plot']})", "", "New gains: improved_controllers.yaml.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None, prog: str = "trms compare") -> int:
    """Entry point of trms compare."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n", 2)[-1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiment", nargs="?", type=Path, default=None, help="experiment YAML (duration_s, setpoints, gains); "
                    "default: steps up and down on both axes, 60 s, the demo's gains")
    ap.add_argument("--model-file", default=None, help="the emulated rig's parameter file (effects, terms, parameters)")
    ap.add_argument("--rig", default=None, metavar="HOST:PORT", help="a real rig's gateway instead of the emulator")
    ap.add_argument("--key-file", default="", help="the link's shared key (with --rig)")
    ap.add_argument("--mil-model", default=None, help="the simulation's parameter file (default: the Feedback 33-220 set)")
    ap.add_argument("--gains", type=Path, default=None, help="the controllers' gains (pitch_controller and yaw_controller sections)")
    ap.add_argument("--duration", type=float, default=None, help="the experiment's length, s (at least 30)")
    ap.add_argument("--counts", type=int, default=4096, help="encoder counts per revolution of the rig (both axes; default 4096): "
                    "the emulator's, the bridge's calibration and the MIL sensor's")
    ap.add_argument("--noise-rad", type=float, default=0.0, help="white noise on the readings, rad: the emulator's and the MIL "
                    "sensor's (default 0: the encoder's counts only)")
    ap.add_argument("--window", type=float, default=DIAGNOSIS_WINDOW_S, help="the diagnosis's simulation window on the HIL "
                    f"record, s (default {DIAGNOSIS_WINDOW_S:g})")
    ap.add_argument("--improve", action="store_true", help="retune on the diagnosed model and run the rig again")
    ap.add_argument("--out", type=Path, default=Path("compare"), help="output folder (default compare/)")
    ap.add_argument("--overwrite", action="store_true", help="replace the runs of an earlier comparison in --out")
    args = ap.parse_args(argv)
    if args.rig and args.model_file:
        print(f"{prog}: --model-file is the emulated rig's; with --rig the rig is real", file=sys.stderr)
        return 2
    try:
        exp = load_experiment(args.experiment, args.gains, args.duration)
        if args.model_file:
            from trms_sim.params import load_config

            load_config(args.model_file)  # an unknown effect or a bad value: said now, before any run
        r = compare(exp, args.out, model_file=args.model_file, mil_model=args.mil_model, rig=args.rig, key_file=args.key_file,
                    improve=args.improve, noise_rad=args.noise_rad, counts=args.counts, window_s=args.window,
                    overwrite=args.overwrite)
    except CompareError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    print(table_markdown(r["mil"], r["hil"], exp["gains"]))
    print(f"cost (ITAE over every step): MIL {r['cost_mil']:.4g}, HIL {r['cost_hil']:.4g}")
    print(f"diagnosis of the HIL record: {r['diagnosis']['verdict']}; " + ("; ".join(r["diagnosis"]["findings"]) or "nothing named"))
    imp = r.get("improve")
    if imp is not None:
        print("improve: " + (imp["reason"] if not imp["done"] else
                             f"on the rig, cost {imp['rig_cost_before']:.4g} -> {imp['rig_cost_after']:.4g} with the retuned gains"))
    print(f"wrote {args.out / 'compare.md'}, {args.out / 'compare.json'}, {args.out / r['plot']} ({r['wall_s']:g} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
