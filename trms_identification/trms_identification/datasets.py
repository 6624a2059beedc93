"""Measured or recorded experiments as aligned arrays at a uniform sample time.

:func:`load_csv` reads the project's interchange CSV (columns ``t, u_main, u_tail, pitch, yaw`` in
s, V, rad; extra columns kept) and resamples it to ``dt``: inputs by zero-order hold (they were
held by the rig), outputs by linear interpolation. What it finds is reported, not hidden:
duplicate stamps (the first kept), gaps longer than 1.5 source periods, and the source rate. A
missing column, a non-numeric or NaN value, or a time axis that goes backwards is a
:class:`DatasetError` naming the file, the column and the rows.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["REQUIRED_COLUMNS", "DatasetError", "DataReport", "Dataset", "load_csv", "resample"]

REQUIRED_COLUMNS = ("t", "u_main", "u_tail", "pitch", "yaw")


class DatasetError(ValueError):
    """A data file cannot give a trustworthy dataset; the message names the file and the problem."""


@dataclass(frozen=True)
class DataReport:
    """What loading found in the source."""

    source: str
    samples: int
    source_dt_s: float  # median sample period of the source
    duplicates: int  # samples dropped because their stamp repeated the previous one
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (start, end) s of stretches > 1.5 periods
    resampled: bool = False

    def summary(self) -> str:
        gaps = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in self.gaps[:5]) or "none"
        return (f"{self.source}: {self.samples} samples at {1.0 / self.source_dt_s:.1f} Hz; duplicates {self.duplicates}; "
                f"gaps {gaps}{' (and more)' if len(self.gaps) > 5 else ''}; {'resampled' if self.resampled else 'not resampled'}")


@dataclass(frozen=True)
class Dataset:
    """An experiment on a uniform grid: ``t`` (N,) s, ``u`` (N, 2) V [main, tail], ``y`` (N, 2) rad [pitch, yaw]."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    extras: dict[str, np.ndarray]
    dt: float
    report: DataReport

    @property
    def pitch(self) -> np.ndarray:
        return self.y[:, 0]

    @property
    def yaw(self) -> np.ndarray:
        return self.y[:, 1]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return list(zip(starts.tolist(), ends.tolist()))


def resample(t: np.ndarray, columns: dict[str, np.ndarray], dt: float, held: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Columns on the grid ``t[0] + k dt``: names in ``held`` by zero-order hold, the others linearly."""
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    out = {}
    idx = np.clip(np.searchsorted(t, grid + 1e-9, side="right") - 1, 0, t.size - 1)
    for name, v in columns.items():
        out[name] = v[idx] if name in held else np.interp(grid, t, v)
    return grid, out


def load_csv(path: str | Path, *, dt: float = 0.01) -> Dataset:
    """Load an interchange CSV and resample it to ``dt`` (s); see the module docstring."""
    p = Path(path)
    src = str(p)
    try:
        with p.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise DatasetError(f"{src}: cannot read ({exc.strerror or exc})") from exc
    if not rows:
        raise DatasetError(f"{src}: empty file")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise DatasetError(f"{src}: missing column(s) {', '.join(missing)} (has {', '.join(header)})")
    body = rows[1:]
    if len(body) < 2:
        raise DatasetError(f"{src}: fewer than 2 samples")
    try:
        data = np.array(body, dtype=float)
    except ValueError:
        for i, r in enumerate(body, start=2):
            try:
                np.array(r, dtype=float)
            except ValueError:
                raise DatasetError(f"{src}: line {i} is not all numbers: {r!r}") from None
        raise DatasetError(f"{src}: rows of different lengths") from None
    cols = {name: data[:, i] for i, name in enumerate(header)}
    for name in REQUIRED_COLUMNS:
        bad = _runs(~np.isfinite(cols[name]))
        if bad:
            where = ", ".join(f"lines {a + 2}-{b + 2}" for a, b in bad[:3])
            raise DatasetError(f"{src}: column {name!r} has NaN or infinite values ({where}{', ...' if len(bad) > 3 else ''})")
    t = cols["t"]
    dts = np.diff(t)
    back = np.flatnonzero(dts < 0)
    if back.size:
        i = int(back[0])
        raise DatasetError(f"{src}: the time axis goes backwards at line {i + 3} ({t[i]:.6g} s -> {t[i + 1]:.6g} s)")
    keep = np.concatenate([[True], dts > 0])
    duplicates = int(np.sum(~keep))
    t = t[keep]
    cols = {k: v[keep] for k, v in cols.items()}
    src_dt = float(np.median(np.diff(t)))
    gap_idx = np.flatnonzero(np.diff(t) > 1.5 * src_dt)
    gaps = [(float(t[i]), float(t[i + 1])) for i in gap_idx]
    do_resample = abs(src_dt - dt) > 1e-9 or bool(gaps)
    data_cols = {k: v for k, v in cols.items() if k != "t"}
    if do_resample:
        t, data_cols = resample(t, data_cols, dt, held=("u_main", "u_tail"))
    report = DataReport(src, int(keep.sum()), src_dt, duplicates, gaps, do_resample)
    u = np.column_stack([data_cols["u_main"], data_cols["u_tail"]])
    y = np.column_stack([data_cols["pitch"], data_cols["yaw"]])
    extras = {k: v for k, v in data_cols.items() if k not in REQUIRED_COLUMNS}
    return Dataset(t, u, y, extras, dt, report)
