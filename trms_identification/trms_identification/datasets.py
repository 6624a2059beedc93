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
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["REQUIRED_COLUMNS", "DatasetError", "DataReport", "Dataset", "from_columns", "load", "load_bag", "load_csv", "resample",
           "write_csv"]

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
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (start, end) s of stretches > 1.5 periods, from the start
    resampled: bool = False
    start_s: float = 0.0  # the source's first time stamp, s (the dataset's times count from it)
    jitter_s: float = 0.0  # taken as samples of a fixed grid: the largest distance of a stamp from its slot, s

    def summary(self) -> str:
        gaps = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in self.gaps[:5]) or "none"
        start = f"; times from its first stamp ({self.start_s:.3f} s)" if self.start_s else ""
        how = "resampled" if self.resampled else (f"stamps within {self.jitter_s * 1e3:.1f} ms of a fixed grid: taken as its samples"
                                                  if self.jitter_s else "not resampled")
        return (f"{self.source}: {self.samples} samples at {1.0 / self.source_dt_s:.1f} Hz{start}; duplicates {self.duplicates}; "
                f"gaps {gaps}{' (and more)' if len(self.gaps) > 5 else ''}; {how}")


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
    return from_columns(src, cols, dt=dt, rows=lambda a, b: f"line {a + 2}" if a == b else f"lines {a + 2}-{b + 2}")


def from_columns(src: str, cols: dict[str, np.ndarray], *, dt: float = 0.01,
                 rows: Callable[[int, int], str] = lambda a, b: f"sample {a}" if a == b else f"samples {a}-{b}") -> Dataset:
    """A :class:`Dataset` from named columns (``t, u_main, u_tail, pitch, yaw`` and extras) of any source.

    ``u_main``/``u_tail`` at row k are the voltages held from ``t[k]`` to ``t[k+1]``; ``rows(a, b)``
    names rows a..b of the source in messages.
    """
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise DatasetError(f"{src}: missing column(s) {', '.join(missing)} (has {', '.join(cols)})")
    if len(cols["t"]) < 2:
        raise DatasetError(f"{src}: fewer than 2 samples")
    for name in REQUIRED_COLUMNS:
        bad = _runs(~np.isfinite(cols[name]))
        if bad:
            where = ", ".join(rows(a, b) for a, b in bad[:3])
            raise DatasetError(f"{src}: column {name!r} has NaN or infinite values ({where}{', ...' if len(bad) > 3 else ''})")
    t = cols["t"]
    dts = np.diff(t)
    back = np.flatnonzero(dts < 0)
    if back.size:
        i = int(back[0])
        raise DatasetError(f"{src}: the time axis goes backwards at {rows(i + 1, i + 1)} ({t[i]:.6g} s -> {t[i + 1]:.6g} s)")
    keep = np.concatenate([[True], dts > 0])
    duplicates = int(np.sum(~keep))
    t = t[keep]
    if t.size < 2:
        raise DatasetError(f"{src}: fewer than 2 distinct time stamps")
    cols = {k: v[keep] for k, v in cols.items()}
    start = float(t[0])
    t = t - start  # times count from the record's start (a real-time bag's stamps are wall-clock seconds)
    src_dt = float(np.median(np.diff(t)))
    gap_idx = np.flatnonzero(np.diff(t) > 1.5 * src_dt)
    gaps = [(float(t[i]), float(t[i + 1])) for i in gap_idx]
    do_resample = abs(src_dt - dt) > 1e-9 or bool(gaps) or bool(np.any(np.abs(np.diff(t) - src_dt) > 1e-6 * src_dt + 1e-9))
    data_cols = {k: v for k, v in cols.items() if k != "t"}
    jitter = 0.0
    if do_resample and not gaps:
        # a rig sampled at a fixed rate and stamped on arrival: every sample one period after the one before, its stamp
        # off its slot by the link's jitter. Taken as the grid's samples, not interpolated (interpolation between
        # jittered stamps blurs the encoder's counts and mixes neighbouring samples)
        k = np.arange(t.size)
        slope = float(np.median(np.diff(t)))
        offset = float(np.median(t - slope * k))  # robust: a late first stamp (a link still starting) does not move it
        jitter = float(np.max(np.abs(t - (offset + slope * k))))
        if abs(slope / dt - 1.0) < 1e-3 and jitter < 1.5 * dt:  # no sample nearer another's slot than its own
            t, do_resample = k * dt, False
        else:
            jitter = 0.0
    if do_resample:
        t, data_cols = resample(t, data_cols, dt, held=("u_main", "u_tail", *SETPOINT_TOPICS))  # set-points are held too
    report = DataReport(src, int(keep.sum()), src_dt, duplicates, gaps, do_resample, start, jitter)
    u = np.column_stack([data_cols["u_main"], data_cols["u_tail"]])
    y = np.column_stack([data_cols["pitch"], data_cols["yaw"]])
    extras = {k: v for k, v in data_cols.items() if k not in REQUIRED_COLUMNS}
    return Dataset(t, u, y, extras, dt, report)


STATE_TOPIC = "/trms/state"
SETPOINT_TOPICS = {"pitch_ref": "/trms/setpoint/pitch", "yaw_ref": "/trms/setpoint/yaw"}


def load_bag(path: str | Path, *, dt: float = 0.01, state_topic: str = STATE_TOPIC) -> Dataset:
    """A recorded experiment (rosbag2 folder) as a :class:`Dataset` at ``dt`` (s).

    Samples are the plant states (header stamps; a re-published state is a duplicate and counted).
    A state carries the voltage applied during the period that *ends* at it, so the input held
    from ``t[k]`` on is the one the state at ``t[k+1]`` reports (the last sample repeats its
    predecessor's). Extras: rates, rotor states, and the set-points ``pitch_ref``/``yaw_ref`` (held
    from their stamps) when the bag has them.
    """
    from trms_identification.bag import BagError, read_topics

    p = Path(path)
    try:
        topics = read_topics(p, [state_topic])
        st = topics[state_topic]
    except BagError as exc:
        raise DatasetError(str(exc)) from exc
    if st["t"].size < 2:
        raise DatasetError(f"{p}: {state_topic} has {st['t'].size} message(s); at least 2 are needed")
    t = st["t"]
    keep = np.concatenate([[True], np.diff(t) != 0])  # drop re-published states before shifting the inputs
    cols = {k: v[keep] for k, v in st.items() if k not in ("bag_t", "has_rotor_states", "rejected_commands", "clipped_commands")}
    for name in ("u_main", "u_tail"):
        v = cols[name]
        cols[name] = np.concatenate([v[1:], v[-1:]])
    try:
        refs = read_topics(p, list(SETPOINT_TOPICS.values()))
    except BagError:
        refs = {}
    for name, topic in SETPOINT_TOPICS.items():
        sp = refs.get(topic)
        if sp is not None and sp["t"].size:
            idx = np.searchsorted(sp["t"], cols["t"] + 1e-9, side="right") - 1
            cols[name] = np.where(idx >= 0, sp["value"][np.clip(idx, 0, None)], np.nan)
    ds = from_columns(str(p), cols, dt=dt, rows=lambda a, b: f"{state_topic} message{'' if a == b else 's'} {a}"
                      + ("" if a == b else f"-{b}"))
    object.__setattr__(ds, "report", dataclasses.replace(ds.report, duplicates=ds.report.duplicates + int(np.sum(~keep))))
    return ds


def load(path: str | Path, *, dt: float = 0.01) -> Dataset:
    """A bag folder (or ``.mcap``/``.db3`` file) or an interchange CSV file as a :class:`Dataset`."""
    p = Path(path)
    if p.is_dir():
        return load_bag(p, dt=dt)
    if p.suffix in (".mcap", ".db3"):
        return load_bag(p.parent, dt=dt)
    return load_csv(p, dt=dt)


def write_csv(ds: Dataset, path: str | Path) -> Path:
    """Write a dataset as an interchange CSV (``t, u_main, u_tail, pitch, yaw``, then the extras)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    names = ["t", "u_main", "u_tail", "pitch", "yaw", *ds.extras]
    cols = [ds.t, ds.u[:, 0], ds.u[:, 1], ds.y[:, 0], ds.y[:, 1], *ds.extras.values()]
    np.savetxt(p, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return p
