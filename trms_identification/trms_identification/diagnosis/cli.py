"""trms diagnose DATA [--params FILE] [--out DIR]: what the simulation gets wrong on a record.

DATA is a bag or an interchange CSV (model conventions: V in [-2.5, 2.5], rad), resampled to 100 Hz.
The report goes to DIR (report.json, report.md, PNG plots, extended.yaml). Voltages outside the
model's range are refused unless --input-scale maps the rig's volts; --calibrate first fits the
nominal parameters to the rig (grey-box) and writes DIR/calibrated.yaml.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from trms_identification.datasets import Dataset, DatasetError, load
from trms_sim.errors import ParameterFileError
from trms_sim.params import ModelConfig, dump_config, load_config

from .calibration import calibrate, pure_simulation_rms
from .core import diagnose
from .report import change_text, check_inputs, left_text, parameters_text, write_report

__all__ = ["main"]


def main(argv: list[str] | None = None, prog: str = "trms diagnose") -> int:
    """Entry point of ``trms diagnose`` (and its old name ``trms-diagnose``)."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", type=Path, help="bag folder or interchange CSV")
    ap.add_argument("--params", default=None, help="the nominal model's parameter file (default: the Feedback 33-220 set)")
    ap.add_argument("--out", type=Path, default=Path("diagnosis"), help="report folder (default: diagnosis/)")
    ap.add_argument("--input-scale", type=float, default=1.0, help="model volts per measured volt (another rig's amplifier)")
    ap.add_argument("--input-limit", type=float, default=None, help="the rig's amplifier limit, V: logged commands beyond it are "
                    "clipped to it before scaling")
    ap.add_argument("--calibrate", action="store_true", help="first fit the nominal parameters to the rig (grey-box)")
    ap.add_argument("--calibrate-on", choices=("windows", "whole"), default="windows",
                    help="what the calibration fits: the estimation windows (default) or one simulation of the whole "
                    "record (an open-loop record)")
    ap.add_argument("--window", type=float, default=5.0, help="simulation window, s (default 5)")
    ap.add_argument("--from", dest="t_from", type=float, default=None, help="use the record from this time on, s")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="use the record up to this time, s (with --from: the "
                    "part of a record in which the rig was not changed)")
    ap.add_argument("--no-parameters", action="store_true", help="test only the vocabulary's effects, not wrong parameter groups")
    ap.add_argument("--no-terms", action="store_true", help="do not search the library of missing torque terms")
    ap.add_argument("--whole", action="store_true", help="also simulate the whole record at once (open-loop records) and report "
                    "its RMS error for the given, calibrated and extended models")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    if args.t_from is not None and args.t_to is not None and args.t_to <= args.t_from:
        print(f"{ap.prog}: --to {args.t_to:g} s is not after --from {args.t_from:g} s", file=sys.stderr)
        return 2
    try:
        base = load_config(args.params)
        ds = load(args.data, dt=0.01)
        if args.t_from is not None or args.t_to is not None:
            keep = (ds.t >= (-np.inf if args.t_from is None else args.t_from)) & (ds.t <= (np.inf if args.t_to is None else args.t_to))
            if np.count_nonzero(keep) < 2:
                print(f"{ap.prog}: {args.data}: no samples between --from and --to (the record runs from "
                      f"{ds.t[0]:g} s to {ds.t[-1]:g} s)", file=sys.stderr)
                return 2
            ds = Dataset(ds.t[keep], ds.u[keep], ds.y[keep], {k: v[keep] for k, v in ds.extras.items()}, ds.dt, ds.report)
        ds = check_inputs(ds, args.input_scale, args.input_limit)
    except (DatasetError, ParameterFileError) as exc:
        print(f"{ap.prog}: {exc}", file=sys.stderr)
        return 2
    extra: dict[str, Any] = {"input_scale": args.input_scale, "input_limit_v": args.input_limit, "data": ds.report.summary()}
    params = given = base.params
    if args.calibrate:
        try:
            params, record = calibrate(ds, params, window_s=args.window, whole=args.calibrate_on == "whole",
                                       progress=not args.quiet)
        except ValueError as exc:
            print(f"{ap.prog}: {exc}", file=sys.stderr)
            return 2
        base = ModelConfig(params=params, effects=base.effects, name=f"{base.name or 'model'}_calibrated", source="calibrated")
        args.out.mkdir(parents=True, exist_ok=True)
        dump_config(base, args.out / "calibrated.yaml")
        extra["calibration"] = record
    d = diagnose(ds, params=params, window_s=args.window, parameters=not args.no_parameters, terms=not args.no_terms,
                 progress=not args.quiet)
    if args.whole:
        extra["pure_simulation_rms_rad"] = {"given": pure_simulation_rms(ds, given),
                                            **({"calibrated": pure_simulation_rms(ds, params)} if args.calibrate else {}),
                                            "extended": pure_simulation_rms(ds, d.params, d.effects)}
    rep = write_report(d, args.out, str(args.data), base, extra)
    print(f"verdict: {d.verdict}" + (f" ({d.reason})" if d.reason else ""))
    if d.rms_nominal_rad:
        print(f"  validation error: {left_text(d)}")
    if args.calibrate:
        print(f"  calibration: {record['status']} ({record['message']}); validation fit {record['fit_before']} -> {record['fit_after']}")
    for f in d.findings:
        print(f"  {f.effect} on {f.channel}" + (f" ({f.group})" if f.group else "") + ": "
              + parameters_text(f.parameters, f.at_bound) + f"; gain {f.gain}")
    if args.whole:
        print(f"  whole-record simulation RMS (rad): {extra['pure_simulation_rms_rad']}")
    if d.change:
        print(f"  note: {change_text(d.change)}")
    if d.fit_nominal:
        print(f"  validation fit: nominal {d.fit_nominal}, extended {d.fit_extended}")
    print(f"  report: {args.out / 'report.md'}" + (f"; extended model: {rep['extended_parameter_file']}"
                                                    if "extended_parameter_file" in rep else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
