"""Offline tuning: the minimisers, the closed loop they search on, and tuning the thesis's model."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from trms_control.controller import ControllerConfig
from trms_control.optimize import FAILURE_COST, ga, nelder_mead, pso
from trms_control.thesis_table import load_rows, models
from trms_control.tuning import THESIS_BOUNDS, LoopModel, TuningProblem, parse_bounds, tune

CENTRE = np.array([0.3, -1.2, 2.0])


def sphere(x):
    return float(np.sum((x - CENTRE) ** 2))


def rosenbrock(x):
    return float((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2)


@pytest.mark.parametrize("method, kwargs", [(pso, {"iterations": 60}), (ga, {"generations": 60}), (nelder_mead, {})])
def test_each_minimiser_finds_a_shifted_minimum_inside_the_box(method, kwargs):
    res = method(sphere, [-3.0] * 3, [3.0] * 3, **kwargs)
    assert np.allclose(res.x, CENTRE, atol=0.01) and res.fun < 1e-3
    assert res.evaluations > 0 and res.history == sorted(res.history, reverse=True)  # the best never gets worse


@pytest.mark.parametrize("method, kwargs", [(pso, {"iterations": 100, "particles": 30}),
                                            (ga, {"generations": 100, "population": 30}),
                                            (nelder_mead, {"evaluations": 2000})])
def test_each_minimiser_follows_the_rosenbrock_valley(method, kwargs):
    res = method(rosenbrock, [-2.0, -1.0], [2.0, 3.0], **kwargs)
    assert np.allclose(res.x, [1.0, 1.0], atol=0.05)


def test_a_minimum_on_the_edge_of_the_box_is_found_and_never_left():
    res = pso(sphere, [0.5, -1.0, 0.0], [1.0, 1.0, 1.0], iterations=40)
    assert np.allclose(res.x, [0.5, -1.0, 1.0], atol=1e-3)
    assert all(lo <= v <= hi for v, lo, hi in zip(res.x, [0.5, -1.0, 0.0], [1.0, 1.0, 1.0]))


def test_same_seed_same_search_and_failures_cost_the_failure_cost():
    a, b = ga(sphere, [-3.0] * 3, [3.0] * 3, seed=4), ga(sphere, [-3.0] * 3, [3.0] * 3, seed=4)
    c = ga(sphere, [-3.0] * 3, [3.0] * 3, seed=5)
    assert np.array_equal(a.x, b.x) and a.history == b.history and not np.array_equal(a.x, c.x)
    assert nelder_mead(lambda x: math.nan, [0.0], [1.0]).fun == FAILURE_COST
    assert pso(lambda x: 1.0 / 0.0, [0.0], [1.0], iterations=2).fun == FAILURE_COST


def test_bad_bounds_are_refused_with_the_parameter_named():
    with pytest.raises(ValueError, match=r"parameter\(s\) \[1\]"):
        pso(sphere, [0.0, 2.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="'kp=1' is not NAME=LO:HI"):
        parse_bounds("kp=1", THESIS_BOUNDS)
    with pytest.raises(ValueError, match="finite LO < HI"):
        parse_bounds("mu=2:1", THESIS_BOUNDS)
    assert parse_bounds("kd=0:0.5", THESIS_BOUNDS)["kd"] == (0.0, 0.5)


def test_the_closed_loop_of_a_p_controller_settles_where_the_algebra_says():
    # G = 2/(s + 1), C = kp: y_inf = 2 kp / (1 + 2 kp) r, the ZOH discretisation is exact at steady state
    loop = LoopModel(ct.tf([2.0], [1.0, 1.0]), 0.01)
    y, u = loop.closed_loop(ControllerConfig(kp=1.5, u_min=-100, u_max=100), 1.0, 2000)
    assert y[0] == 0.0 and u[0] == 1.5  # from rest: the first voltage is kp * r
    assert y[-1] == pytest.approx(3.0 / 4.0, rel=1e-9)
    with pytest.raises(ValueError, match="strictly proper"):
        LoopModel(ct.tf([1.0, 0.0], [1.0, 1.0]), 0.01)


def test_fopid_with_integer_orders_costs_what_iopid_costs():
    loop = LoopModel(models()["elevation"], 0.01)
    io = TuningProblem(loop, mode="iopid", horizon_s=20.0, bounds=THESIS_BOUNDS)
    fo = TuningProblem(loop, mode="fopid", horizon_s=20.0, bounds=THESIS_BOUNDS)
    gains = np.array([0.0015, 0.0093, 0.0059])
    assert fo.cost(np.r_[gains, 1.0, 1.0]) == pytest.approx(io.cost(gains), rel=1e-9)
    assert fo.cost(np.r_[gains, 0.8, 0.6]) != pytest.approx(io.cost(gains), rel=1e-3)


def test_tuning_the_thesis_elevation_model_beats_the_thesis_gains_under_the_same_criterion():
    loop = LoopModel(models()["elevation"], 0.01)
    problem = TuningProblem(loop, mode="iopid", criterion="itae", horizon_s=30.0, setpoint=1.0, bounds=THESIS_BOUNDS)
    printed = next(r for r in load_rows("elevation") if r.tuner == "PSO" and r.criterion == "ITAE")
    at_printed = problem.cost(np.array([printed.kp, printed.ki, printed.kd]))
    result = tune(problem, "pso", seed=0, iterations=8, population=10)
    assert result.optim.evaluations == 90
    assert result.criteria["itae"] == pytest.approx(result.optim.fun) and result.criteria["itae"] < at_printed
    assert all(THESIS_BOUNDS[n][0] <= v <= THESIS_BOUNDS[n][1] for n, v in result.parameters.items())
    assert result.metrics.settling_time < 30.0 and abs(result.metrics.steady_state_error) < 0.02
    nm = tune(problem, "nm", iterations=8, population=10, x0={"kp": printed.kp, "ki": printed.ki, "kd": printed.kd})
    assert nm.optim.fun < at_printed  # Nelder-Mead from the thesis's gains improves on them


def test_a_problem_that_cannot_be_tuned_is_refused_with_the_field_named():
    loop = LoopModel(models()["azimuth"], 0.01)
    with pytest.raises(ValueError, match="criterion"):
        TuningProblem(loop, criterion="iae2")
    with pytest.raises(ValueError, match=r"bounds: no range for \['lambda', 'mu'\]"):
        TuningProblem(loop, mode="fopid", bounds={"kp": (0, 1), "ki": (0, 1), "kd": (0, 1)})
    with pytest.raises(ValueError, match="method"):
        tune(TuningProblem(loop, horizon_s=1.0), "sa")
