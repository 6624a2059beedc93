"""Model parameters from a tape measure and a scale: the thesis's "Part 1" model (ch. 1.3, Table 1.1).

The thesis derives the TRMS twice: from the masses and lengths of its parts (Part 1, Table 1.1) and
with the manual's identified constants (Part 2, Table 1.2, the project's nominal model). The parts'
masses and lengths give the three mechanical constants of the nominal equations directly:

- ``I1``, the pitch inertia: eq. 1.11-1.19 (point masses of the rotors, rods about their ends,
  the shields as a disc and a ring at their distance);
- ``Mg``, the gravity torque amplitude: eq. 1.3 is ``g [(A - B) cos(theta) - C sin(theta)]``, i.e.
  ``Mg sin(psi)`` with ``Mg = g sqrt((A - B)^2 + C^2)`` about the angle where the beam balances
  (the spec's pitch zero);
- ``I2``, the yaw inertia at that level: eq. 1.28-1.29, ``J_h = E + F`` at theta = 0;

and the yaw friction ``B1phi`` is Table 1.1's ``k_h``. Everything else (rotor lags, torque
coefficients, the Coulomb terms, the cross reaction) has no counterpart among masses and lengths (the
Part 1 thrust polynomials eq. 1.5/1.6 do not give forces of a laboratory rig as printed) and stays at
the manual's values. A user with another rig measures the parts, writes a geometry file like
``data/feedback_33_220_geometry.yaml`` and starts calibration (``trms diagnose --calibrate --params``)
from the result.

    python -m trms_sim.first_principles [GEOMETRY.yaml] --out my_rig.yaml [--figure compare.png]
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from .errors import ParameterFileError
from .params import ModelConfig, ModelParams, default_params, dump_config

__all__ = ["GEOMETRY_FIELDS", "default_geometry_path", "load_geometry", "params_from_geometry", "first_principles_params", "main"]

#: Table 1.1: what each geometry field is, with its unit.
GEOMETRY_FIELDS: dict[str, str] = {
    "m_m": "mass of the beam part holding the main rotor, kg",
    "m_mr": "mass of the main rotor (with its motor), kg",
    "m_ms": "mass of the main shield, kg",
    "m_t": "mass of the beam part holding the tail rotor, kg",
    "m_tr": "mass of the tail rotor (with its motor), kg",
    "m_ts": "mass of the tail shield, kg",
    "m_cb": "mass of the counterweight, kg",
    "m_b": "mass of the counterweight beam, kg",
    "l_m": "length of the main part of the beam, m",
    "l_t": "length of the tail part of the beam, m",
    "l_cb": "distance between the counterweight and the pivot, m",
    "l_b": "length of the counterweight beam, m",
    "r_ms": "radius of the main shield, m",
    "r_ts": "radius of the tail shield, m",
    "k_h": "yaw friction constant, N m s/rad",
    "g": "gravitational acceleration, m/s^2",
}


def default_geometry_path() -> Path:
    """The Feedback 33-220's Table 1.1 as a geometry file."""
    return Path(str(resources.files("trms_sim") / "data" / "feedback_33_220_geometry.yaml"))


def load_geometry(path: str | Path | None = None) -> dict[str, float]:
    """Read a geometry file (``geometry: {m_m: ..., ...}``); every field of :data:`GEOMETRY_FIELDS`,
    each a positive number; errors name the file and the field."""
    p = Path(path) if path else default_geometry_path()
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParameterFileError(f"{p}: cannot read geometry file ({exc.strerror or exc})") from exc
    except yaml.YAMLError as exc:
        raise ParameterFileError(f"{p}: not valid YAML ({exc})") from exc
    values = doc.get("geometry") if isinstance(doc, dict) else None
    if not isinstance(values, dict):
        raise ParameterFileError(f"{p}: expected a mapping with a 'geometry' key")
    unknown = sorted(set(values) - set(GEOMETRY_FIELDS))
    missing = [k for k in GEOMETRY_FIELDS if k not in values]
    if unknown or missing:
        raise ParameterFileError(f"{p}: " + "; ".join(([f"unknown field(s) {', '.join(unknown)}"] if unknown else [])
                                                      + ([f"missing field(s) {', '.join(missing)}"] if missing else [])))
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ParameterFileError(f"{p}: {k} ({GEOMETRY_FIELDS[k]}) must be a positive number, got {v!r}")
    return {k: float(values[k]) for k in GEOMETRY_FIELDS}


def params_from_geometry(geo: Mapping[str, float]) -> dict[str, float]:
    """``I1`` (kg m^2), ``Mg`` (N m), ``I2`` (kg m^2) and ``B1phi`` (N m s/rad) from the parts' masses
    and lengths (thesis eq. 1.3, 1.10-1.19, 1.28-1.29).

    Examples
    --------
    >>> p = params_from_geometry(load_geometry())
    >>> round(p["I1"], 4), round(p["Mg"], 4), round(p["I2"], 4)
    (0.0553, 0.1908, 0.0559)
    """
    m_m, m_mr, m_ms, m_t, m_tr, m_ts = (geo[k] for k in ("m_m", "m_mr", "m_ms", "m_t", "m_tr", "m_ts"))
    m_cb, m_b, l_m, l_t, l_cb, l_b = (geo[k] for k in ("m_cb", "m_b", "l_m", "l_t", "l_cb", "l_b"))
    r_ms, r_ts = geo["r_ms"], geo["r_ts"]
    a = (m_t / 2 + m_tr + m_ts) * l_t           # tail side's static moment, kg m
    b = (m_m / 2 + m_mr + m_ms) * l_m           # main side's
    c = m_b / 2 * l_b + m_cb * l_cb             # counterweight's
    j_v = (m_mr * l_m ** 2 + m_m * l_m ** 2 / 3 + m_cb * l_cb ** 2 + m_b * l_b ** 2 / 3 + m_tr * l_t ** 2 + m_t * l_t ** 2 / 3
           + m_ms * r_ms ** 2 / 2 + m_ms * l_m ** 2 + m_ts * r_ts ** 2 + m_ts * l_t ** 2)
    e = (m_m / 3 + m_mr + m_ms) * l_m ** 2 + (m_t / 3 + m_tr + m_ts) * l_t ** 2
    f = m_ms * r_ms ** 2 + m_ts / 2 * r_ts ** 2
    return {"I1": j_v, "Mg": geo["g"] * math.hypot(a - b, c), "I2": e + f, "B1phi": geo["k_h"]}


def first_principles_params(geometry: str | Path | Mapping[str, float] | None = None, base: ModelParams | None = None) -> ModelParams:
    """The nominal parameters with ``I1``, ``Mg``, ``I2`` and ``B1phi`` from a geometry (a file, a
    mapping, or Table 1.1 when None); the others from ``base`` (the manual's Table 1.2)."""
    geo = geometry if isinstance(geometry, Mapping) else load_geometry(geometry)
    return (base or default_params()).replace(**params_from_geometry(geo))


def _figure(params: dict[str, ModelParams], path: Path) -> Path:
    """Open-loop responses of each parameter set (yaw locked: a main-rotor step; pitch locked: a tail step)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .figures import save_figure
    from .integrate import simulate

    dt, n = 0.01, 3000
    u_main = np.zeros((n, 2))
    u_main[100:, 0] = 1.0
    u_tail = np.zeros((n, 2))
    u_tail[100:, 1] = 1.0
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for label, p in params.items():
        t = simulate(u_main, dt, params=p, lock_yaw=True)
        axes[0].plot(t.t, t.pitch, label=label)
        t = simulate(u_tail, dt, params=p, lock_pitch=True)
        axes[1].plot(t.t, t.yaw, label=label)
    axes[0].set_title("main rotor 0 -> 1 V at 1 s, yaw locked", fontsize=9)
    axes[1].set_title("tail rotor 0 -> 1 V at 1 s, pitch locked", fontsize=9)
    axes[0].set_ylabel("pitch [rad]")
    axes[1].set_ylabel("yaw [rad]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
    return save_figure(fig, list(axes), "Manual's parameters (Table 1.2) against masses and lengths (Table 1.1)", path)


def main(argv: list[str] | None = None) -> int:
    """Entry point: write the parameter file of a geometry (and a figure comparing it with the manual's set)."""
    ap = argparse.ArgumentParser(prog="python -m trms_sim.first_principles", description=__doc__.splitlines()[0])
    ap.add_argument("geometry", nargs="?", default=None, help="geometry file (default: Table 1.1 of the Feedback 33-220)")
    ap.add_argument("--out", type=Path, required=True, help="parameter file to write")
    ap.add_argument("--figure", type=Path, default=None, help="PNG comparing the responses with the manual's set")
    args = ap.parse_args(argv)
    try:
        p = first_principles_params(args.geometry)
    except ParameterFileError as exc:
        print(f"first_principles: {exc}", file=sys.stderr)
        return 2
    dump_config(ModelConfig(params=p, name=args.out.stem), args.out)
    derived: dict[str, Any] = {k: getattr(p, k) for k in ("I1", "Mg", "I2", "B1phi")}
    print(f"wrote {args.out}: " + ", ".join(f"{k} = {v:.4g}" for k, v in derived.items()))
    if args.figure:
        print(f"figure: {_figure({'manual (Table 1.2)': default_params(), 'masses and lengths (Table 1.1)': p}, args.figure)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
