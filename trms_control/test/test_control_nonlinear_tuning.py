"""Tuning both axes on the nonlinear model, and the demo's shipped gains against their targets."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import yaml

from trms_control.nonlinear_tuning import DEMO_BOUNDS, NonlinearProblem, StepProfile, main, profile_metrics, tune_nonlinear

SHORT = StepProfile(pitch=((1.0, 0.2), (15.0, 0.0)), yaw=((8.0, 0.4), (22.0, -0.2)), horizon_s=30.0)


def test_tuning_lowers_the_criterion_and_stays_in_the_box():
    problem = NonlinearProblem(profile=SHORT, bounds=dict(DEMO_BOUNDS), penalty=100.0)
    lo, hi = problem.box()
    start = problem.cost((lo + hi) / 2)
    res = tune_nonlinear(problem, "pso", iterations=4, population=10, seed=1)
    assert res.optim.fun < start and np.all(res.optim.x >= lo) and np.all(res.optim.x <= hi)
    assert set(res.pitch) == {"kp", "ki", "kd", "lambda", "mu"} and set(res.yaw) == {"kp", "ki", "kd", "yaw_decoupling"}
    assert res.metrics["overshoot_pct"] >= 0 and res.metrics["yaw_disturbance_rad"] >= 0


def test_profile_metrics_measure_overshoot_and_the_coupling():
    problem = NonlinearProblem(profile=SHORT)
    t = problem.t
    st = np.zeros((1, t.size, 7))
    st[0, :, 0] = SHORT.series("pitch", t) * 1.1  # every pitch step 10 % too far
    st[0, :, 2] = SHORT.series("yaw", t)
    st[0, (t > 2) & (t < 3), 2] = 0.05  # yaw thrown off while pitch steps
    m = profile_metrics(t, st, SHORT)
    assert m["overshoot_pitch_pct"][0] == pytest.approx(10.0, abs=1e-9) and m["overshoot_yaw_pct"][0] == 0.0
    assert m["yaw_disturbance_rad"][0] == pytest.approx(0.05)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"bounds": {**DEMO_BOUNDS, "kp": (5.0, 1.0)}}, "kp needs finite low < high"),
    ({"bounds": {**DEMO_BOUNDS, "mu": (0.5, 2.5)}}, "mu must lie in (0, 2]"),
    ({"criterion": "itxe"}, "criterion"),
    ({"pitch_mode": "pid"}, "pitch_mode"),
])
def test_bad_problems_are_refused_with_the_name(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("]", r"\]")):
        NonlinearProblem(**kwargs)


def test_an_effect_outside_the_equations_is_refused_before_the_search(tmp_path, capsys):
    model = tmp_path / "extended.yaml"
    model.write_text(yaml.safe_dump({"base": "feedback_33_220", "parameters": {},
                                     "effects": {"backlash": {"channel": "main", "width_v": 0.2}}}))
    assert main(["--model-file", str(model), "--iterations", "1", "--population", "2", "--quiet", "--out", str(tmp_path)]) == 2
    assert "only effects acting inside the equations" in capsys.readouterr().err


def test_the_demo_gains_meet_their_targets_on_the_demo_step():
    """The shipped demo gains (tuned by trms tune nonlinear) on the demo's own steps: at most 10 % overshoot on each axis and
    0.1 rad of yaw thrown off by the pitch step (the same law and model as the nodes run in lock-step)."""
    cfg = yaml.safe_load((resources.files("trms_bringup") / "data" / "demo_closed_loop.yaml").read_text())
    sp = cfg["setpoints"]
    demo = StepProfile(pitch=((sp["pitch"]["t0"], sp["pitch"]["final"]),), yaw=((sp["yaw"]["t0"], sp["yaw"]["final"]),),
                       horizon_s=cfg["duration_s"])
    problem = NonlinearProblem(profile=demo, pitch_mode=cfg["pitch_controller"]["mode"], yaw_mode=cfg["yaw_controller"]["mode"])
    x = np.array([cfg[f"{n.split('.')[0]}_controller"][n.split(".")[1]] for n in problem.names])
    states, _, ok = problem.simulate(x[None, :])
    m = {k: float(v[0]) for k, v in profile_metrics(problem.t, states, demo).items()}
    assert ok[0] and m["overshoot_pitch_pct"] <= 10.0 and m["overshoot_yaw_pct"] <= 10.0 and m["yaw_disturbance_rad"] <= 0.1
