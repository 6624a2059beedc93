"""The accounts that compete on the added-mass record's part with the mass (33-60 s): each fitted from
up to 65 starts on one half of the windows and judged on the other, both ways (the table in
docs/real-data-diagnosis.md). Run from the repository root, the rig data beside it:

    .venv/bin/python docs/real-data/added_mass_accounts.py [DATA_DIR]   (default ../shared/data/real)

It uses the diagnosis's internals (its windows and least squares) on purpose: the costs are the ones the
selection compares."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

from trms_identification.datasets import Dataset, load
from trms_identification.diagnosis import candidates, parameter_groups
from trms_identification.diagnosis.fitting import Fit, fit_grid, lsq, overrides
from trms_identification.diagnosis.report import check_inputs
from trms_identification.diagnosis.windows import Windows
from trms_sim.params import load_config

#: (vocabulary effect or None, parameter groups, label)
ACCOUNTS = (
    ("dead_zone:main", ("yaw_inertia",), "dead_zone main + I2"),
    ("sensor_offset:pitch", ("yaw_inertia",), "sensor_offset pitch + I2"),
    (None, ("gravity", "pitch_inertia", "yaw_inertia"), "Mg + I1 + I2"),
    (None, ("gravity", "main_thrust", "yaw_inertia"), "Mg + main thrust + I2"),
    (None, ("gravity", "pitch_inertia", "main_thrust", "yaw_inertia"), "Mg + I1 + main thrust + I2"),
)


def main(data_dir: Path) -> None:
    base = load_config("docs/real-data/aero_pid_nominal.calibrated.yaml")
    ds = load(data_dir / "aero_pid_added_mass.csv", dt=0.01)
    keep = ds.t >= 33.0  # as --from 33
    ds = Dataset(ds.t[keep], ds.u[keep], ds.y[keep], {k: v[keep] for k, v in ds.extras.items()}, ds.dt, ds.report)
    ds = check_inputs(ds, 0.104, 24.0)  # --input-scale 0.104 --input-limit 24
    win = Windows(ds, base.params, 3.0, False, False)  # --window 3
    w = win.starts.size
    est, val = np.arange(0, w, 2), np.arange(1, w, 2)
    c0 = win.costs(win.simulate([], 1, np.arange(w)), np.arange(w))[0]
    print(f"{w} windows; the calibrated model's cost: estimation {c0[est].sum():.1f}, validation {c0[val].sum():.1f}")
    groups = {g.name: g for g in parameter_groups(ds, base.params)}
    effects = {c.key: c for c in candidates(ds)}

    def fit(key: str | None, names: tuple[str, ...], on: np.ndarray, judge: np.ndarray) -> tuple[float, float, Fit]:
        """The account fitted on windows ``on`` from up to 65 starts (log factors), its cost there and on ``judge``."""
        free = [t for n in names for t in groups[n].free]
        grid = [np.array(s, float) for s in itertools.product(*[[-0.7, 0.0, 0.7, 2.0]] * len(free))]
        slots = [(effects[key], fit_grid(win, effects[key], [], on)[0])] if key else []  # the effect's grids, once
        best = None
        for start in [np.zeros(len(free)), *grid[:: max(1, len(grid) // 64)]]:
            f = lsq(win, [], on, free, start, max_nfev=80, slots=slots)
            best = f if best is None or f.cost < best.cost else best
        fx = [effects[key].build(best.effect_values[0])] if key else []
        over = overrides(base.params.as_dict(), free, best.x[None]) if free else None
        y = win.simulate(fx, 1, judge, overrides=over)
        return best.cost, float(win.costs(y, judge)[0].sum()), best

    for key, names, label in ACCOUNTS:
        fe, ve, b = fit(key, names, est, val)
        fv, ev, _ = fit(key, names, val, est)
        print(f"{label:28s} fitted on est. {fe:7.3f} -> val. {ve:7.3f} | fitted on val. {fv:7.3f} -> est. {ev:7.3f} | "
              f"both folds {ve + ev:7.3f}; factors {np.round(np.exp(b.x), 3).tolist()} {b.effect_values}", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/real"))
