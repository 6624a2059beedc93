"""The thesis's open-loop figures (section 2): the shapes it describes."""

from __future__ import annotations

import numpy as np
import pytest

from trms_sim.figures import STEP_TIME_S, figure_runs, plot_figures


@pytest.fixture(scope="module")
def runs():
    return figure_runs(duration_s=60.0)


def envelope(t, y, a, b):
    sel = (t >= a) & (t < b)
    return np.ptp(y[sel])


def test_main_rotor_steps_make_pitch_oscillate_then_settle_and_yaw_grow_without_bound(runs):
    _, curves = runs["fig2_7_2_8"]
    finals = []
    for run in curves:
        t, pitch, yaw = run.trajectory.t, run.trajectory.pitch, run.trajectory.yaw
        after = t > STEP_TIME_S + 1.0
        mean = np.mean(pitch[t > 50])
        crossings = np.count_nonzero(np.diff(np.sign(pitch[after & (t < 20)] - mean)))
        assert crossings >= 6, run.label  # oscillates
        assert envelope(t, pitch, 50, 60) < 0.05 * envelope(t, pitch, 2, 12), run.label  # settles
        rate = np.gradient(yaw, t)
        assert rate[-1] > 1.0 and yaw[-1] > 50.0, run.label  # yaw grows ...
        assert np.all(np.diff(yaw[t > 5]) > 0), run.label  # ... monotonically, no bound
        finals.append(mean)
    assert finals[0] < finals[1] < finals[2]  # more voltage, more pitch


def test_tail_rotor_step_moves_yaw_and_not_pitch(runs):
    (run,) = runs["fig2_5"][1]
    assert np.all(run.trajectory.pitch == 0.0)
    assert run.trajectory.yaw[-1] > 30.0


def test_steps_to_zero_let_pitch_fall_back_and_yaw_coast_to_rest(runs):
    (run,) = runs["fig2_3"][1]
    t, pitch = run.trajectory.t, run.trajectory.pitch
    assert np.max(pitch[t < STEP_TIME_S]) > 0.3
    assert abs(pitch[-1]) < 0.02
    assert abs(run.trajectory.x[-1, 3]) < 0.01  # yaw rate, rad/s
    (tail,) = runs["fig2_6"][1]
    assert abs(tail.trajectory.x[-1, 3]) < 0.01 and np.all(tail.trajectory.pitch == 0.0)


def test_plots_are_written_as_png(tmp_path):
    paths = plot_figures(tmp_path, duration_s=5.0)
    assert [p.name for p in paths] == ["fig2_3.png", "fig2_4.png", "fig2_5.png", "fig2_6.png", "fig2_7_2_8.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
