"""Console commands of trms_identification: ``trms bag export`` and ``trms identify``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trms_identification.datasets import DatasetError, load, write_csv

__all__ = ["bag_to_csv_main", "identify_main"]


def bag_to_csv_main(argv: list[str] | None = None, prog: str = "trms bag export") -> int:
    """``trms bag export BAG [CSV] [--dt S]``: a recorded experiment as an interchange CSV."""
    ap = argparse.ArgumentParser(prog=prog, description="Export a recorded bag (or a CSV) as an interchange CSV "
                                 "(t, u_main, u_tail, pitch, yaw, extras) at a uniform sample time.")
    ap.add_argument("bag", type=Path, help="bag folder (or .mcap/.db3 file)")
    ap.add_argument("csv", type=Path, nargs="?", help="output file (default: <bag>.csv)")
    ap.add_argument("--dt", type=float, default=0.01, help="sample time of the output, s (default 0.01)")
    args = ap.parse_args(argv)
    out = args.csv or args.bag.with_suffix(".csv")
    try:
        ds = load(args.bag, dt=args.dt)
    except DatasetError as exc:
        print(f"trms bag export: {exc}", file=sys.stderr)
        return 2
    write_csv(ds, out)
    print(f"{ds.report.summary()}\nwrote {out}: {ds.t.size} rows, columns t, u_main, u_tail, pitch, yaw"
          + (", " + ", ".join(ds.extras) if ds.extras else ""))
    return 0


def identify_main(argv: list[str] | None = None, prog: str = "trms identify") -> int:
    """``trms identify DATA [--out DIR]``: the identification report (see :mod:`trms_identification.report`)."""
    from trms_identification.report import main

    return main(argv, prog)
