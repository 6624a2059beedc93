"""Datasets from CSV: the real rig data, resampling, and what loading reports or refuses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trms_identification.datasets import DatasetError, load_csv

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "data.csv"
    p.write_text(text)
    return p


@pytest.mark.skipif(not REAL.is_dir(), reason="shared/data/real is not beside the repository")
@pytest.mark.parametrize("name", ["aero_open_loop_steps.csv", "aero_pid_nominal.csv", "aero_pid_added_mass.csv", "aero_pid_friction.csv"])
def test_every_real_file_loads_at_100_hz_with_its_extra_columns(name):
    ds = load_csv(REAL / name)
    assert ds.report.source_dt_s == pytest.approx(0.002) and ds.report.resampled
    assert np.allclose(np.diff(ds.t), 0.01)
    assert ds.u.shape == ds.y.shape == (ds.t.size, 2)
    assert set(ds.extras) >= ({"omega_main", "omega_tail"} if "open_loop" in name else {"pitch_ref", "yaw_ref"})
    assert np.all(np.isfinite(ds.y))


def test_inputs_are_held_and_outputs_interpolated_when_resampling(tmp_path):
    t = np.arange(0, 1.0001, 0.002)
    rows = "\n".join(f"{a:.6f},{1.0 if a >= 0.501 else 0.0},0.0,{2 * a:.6f},0.0" for a in t)
    ds = load_csv(write(tmp_path, "t,u_main,u_tail,pitch,yaw\n" + rows))
    k = int(np.argmax(ds.u[:, 0]))
    assert ds.t[k] == pytest.approx(0.51)  # held: switches at the first grid point after 0.501 s
    assert np.allclose(ds.pitch, 2 * ds.t)


def test_duplicates_and_gaps_are_reported(tmp_path):
    text = "t,u_main,u_tail,pitch,yaw\n0,0,0,0,0\n0.01,0,0,0,0\n0.01,0,0,0,0\n0.02,0,0,0,0\n0.05,0,0,0,0\n0.06,0,0,0,0\n"
    r = load_csv(write(tmp_path, text)).report
    assert r.duplicates == 1 and r.gaps == [(0.02, 0.05)]
    assert "duplicates 1" in r.summary() and "0.020-0.050 s" in r.summary()


@pytest.mark.parametrize(
    ("text", "pattern"),
    [("t,u_main,pitch,yaw\n0,0,0,0\n1,0,0,0\n", "missing column.*u_tail"),
     ("t,u_main,u_tail,pitch,yaw\n0,0,0,0,0\n0.01,0,0,nan,0\n0.02,0,0,nan,0\n", r"column 'pitch' has NaN.*lines 3-4"),
     ("t,u_main,u_tail,pitch,yaw\n0,0,0,0,0\n0.02,0,0,0,0\n0.01,0,0,0,0\n", "goes backwards at line 4"),
     ("t,u_main,u_tail,pitch,yaw\n0,0,0,0,0\n0.01,0,x,0,0\n", "line 3 is not all numbers")],
)
def test_bad_files_are_refused_naming_file_and_problem(tmp_path, text, pattern):
    with pytest.raises(DatasetError, match=pattern) as info:
        load_csv(write(tmp_path, text))
    assert "data.csv" in str(info.value)


def test_jittered_stamps_of_a_fixed_rate_record_are_taken_as_its_samples_and_a_stamp_far_off_is_not():
    """A rig sampled every 10 ms and stamped on arrival (up to 4 ms late): the samples are kept as they are, on the
    grid, and the report says how far the stamps were off; with one stamp two periods off, the record is resampled."""
    from trms_identification.datasets import from_columns

    rng = np.random.default_rng(2)
    n = 2000
    k = np.arange(n)
    t = 0.01 * k + rng.uniform(0.0, 0.004, n)
    cols = {"t": t, "u_main": np.sin(0.01 * k), "u_tail": np.cos(0.01 * k), "pitch": 0.001 * np.round(k / 7.0),
            "yaw": 0.002 * k}
    ds = from_columns("jittered", cols)
    assert not ds.report.resampled and 0.0 < ds.report.jitter_s < 0.005
    assert np.allclose(ds.t, 0.01 * k) and np.array_equal(ds.y[:, 0], cols["pitch"])  # the counts as taken, not blurred
    assert "of a fixed grid" in ds.report.summary()
    off = dict(cols, t=t.copy())
    off["t"][1000:] += 0.02  # a stamp two periods late, and the rest after it: no longer one slot per sample
    far = from_columns("late", off)
    assert far.report.jitter_s == 0.0 and (far.report.resampled or far.report.gaps)
