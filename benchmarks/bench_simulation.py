"""Benchmark: trms_sim's fixed-step RK4 against python-control's input_output_response.

Both integrate the same right-hand side (trms_sim.model) on the same zero-order-held inputs; a
tight-tolerance solve_ivp run, integrated segment by segment between input changes, is the
reference for accuracy. Prints one JSON line per figure: measured times, baseline times, ratio.

    .venv/bin/python benchmarks/bench_simulation.py [--batch 200] [--repeat 3]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from trms_sim import default_params, simulate, simulate_batch
from trms_sim.model import clip_voltage, make_derivative

DT = 0.01  # s, the thesis's sample time
DURATION = 60.0  # s


def step_inputs(n: int) -> np.ndarray:
    """Steps on both rotors, V: main 0.5 -> 1 V at 5 s -> 1.5 V at 30 s; tail 0.2 -> 0.5 V at 10 s -> -0.5 V at 40 s."""
    t = DT * np.arange(n)
    u = np.empty((n, 2))
    u[:, 0] = 0.5 + np.where(t >= 5.0, 0.5, 0.0) + np.where(t >= 30.0, 0.5, 0.0)
    u[:, 1] = 0.2 + np.where(t >= 10.0, 0.3, 0.0) - np.where(t >= 40.0, 1.0, 0.0)
    return u


def initial_state(params) -> np.ndarray:
    """Beam released at 0.2 rad pitch, rotors spinning at the first inputs' steady state.

    Starting at rest would put Coulomb friction (sign(rate), sign(0) = 0) into a sliding mode
    while the rotor torque is below the friction level: an adaptive solver at tight tolerance then
    takes steps of 1e-10 s forever, so no solve_ivp reference exists for it. From this state
    every zero crossing of a rate is a clean crossing.
    """
    tau1 = params.k1 * 0.5 / params.T10
    tau2 = params.k2 * 0.2 / params.T20
    return np.array([0.2, 0.0, 0.0, 0.0, tau1, tau2, tau1])


def reference(u: np.ndarray, params) -> np.ndarray:
    """Tight-tolerance solve_ivp (DOP853, rtol 1e-11, atol 1e-12) with exact stick-slip friction.

    The Coulomb terms sign(rate) (sign(0) = 0) make the model discontinuous: when an axis comes to
    rest with a net torque below its Coulomb level, the exact (Filippov) solution sticks, and an
    adaptive solver that ignores this chatters with steps of 1e-10 s. The reference therefore
    integrates between events: a rate crossing zero (stick if the net torque is below the Coulomb
    level), and a stuck axis's net torque reaching that level (slip). Inputs are constant between
    events and sample boundaries, so each piece is smooth.
    """
    f = make_derivative(params)
    n = u.shape[0]
    # (rate index, Coulomb level N m, inertia kg m^2) of pitch and yaw
    axes = [(1, params.B2psi, params.I1), (3, params.B2phi, params.I2)]
    x = initial_state(params)
    out = np.empty((n + 1, 7))
    out[0] = x
    stuck = [False, False]
    change = [0] + [k for k in range(1, n) if np.any(u[k] != u[k - 1])] + [n]
    for a, b in itertools.pairwise(change):
        u1, u2 = clip_voltage(u[a])

        def net_torque(y, i, u1=u1, u2=u2):
            y = np.array(y)
            y[axes[i][0]] = 0.0  # sign(0) = 0: the derivative at rest is the net torque without Coulomb
            return axes[i][2] * f(0.0, *y, u1, u2)[axes[i][0]]

        t, t_end = a * DT, b * DT
        while t < t_end - 1e-12:
            def rhs(tt, y, u1=u1, u2=u2, st=tuple(stuck)):
                d = list(f(tt, *y, u1, u2))
                for i, (r, _, _) in enumerate(axes):
                    if st[i]:
                        d[r - 1] = d[r] = 0.0
                return d

            events = []
            for i, (r, level, _) in enumerate(axes):
                if stuck[i]:
                    def ev(tt, y, i=i, level=level):  # slips when the net torque reaches the Coulomb level
                        return abs(net_torque(y, i)) - level
                    ev.direction = 1.0
                else:
                    moving = x[r] if x[r] != 0.0 else net_torque(x, i)

                    def ev(tt, y, r=r):  # the rate crosses zero
                        return y[r]
                    ev.direction = -np.sign(moving) if moving != 0.0 else 0.0
                ev.terminal = True
                events.append(ev)
            sol = solve_ivp(rhs, (t, t_end), x, method="DOP853", rtol=1e-11, atol=1e-12,
                            events=events, dense_output=True)
            t_stop = sol.t[-1]
            k0, k1 = int(np.floor(t / DT + 1e-9)) + 1, int(np.floor(t_stop / DT + 1e-9))
            if k1 >= k0:
                out[k0:k1 + 1] = sol.sol(DT * np.arange(k0, k1 + 1)).T
            x = sol.y[:, -1].copy()
            if sol.status == 1:  # an event stopped the integration
                for i, (r, level, _) in enumerate(axes):
                    if len(sol.t_events[i]):
                        if stuck[i]:
                            stuck[i] = False
                        else:
                            x[r] = 0.0
                            stuck[i] = abs(net_torque(x, i)) <= level
            t = t_stop
        for i, (r, _, _) in enumerate(axes):
            if stuck[i]:
                x[r] = 0.0
    return out


def python_control(u: np.ndarray, params, **solve_ivp_kwargs) -> np.ndarray:
    """python-control's nlsys + input_output_response, the same right-hand side and ZOH input.

    With its default tolerances (RK45, rtol 1e-3) it misses the accuracy bound on pitch;
    ``max_step=DT`` brings it within the bound, so that is the baseline at equal accuracy.
    (Tighter rtol makes RK45 chatter on the Coulomb friction: over 200 s for this run.)
    """
    f = make_derivative(params)
    uc = clip_voltage(u)
    n = u.shape[0]

    def updfcn(t, x, _u, _params):
        k = min(int(t / DT + 1e-9), n - 1)  # zero-order hold of the sampled input
        return np.array(f(t, *x, uc[k, 0], uc[k, 1]))

    sys = ct.nlsys(updfcn, None, inputs=2, states=7, outputs=7, name="trms")
    T = DT * np.arange(n + 1)
    resp = ct.input_output_response(sys, T, np.zeros((2, n + 1)), initial_state(params),
                                    solve_ivp_kwargs=solve_ivp_kwargs)
    return resp.states.T


def errors(x: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    yaw_excursion = float(np.ptp(ref[:, 2]))
    return {
        "pitch_max_abs_err_rad": float(np.max(np.abs(x[:, 0] - ref[:, 0]))),
        "yaw_max_rel_err": float(np.max(np.abs(x[:, 2] - ref[:, 2])) / yaw_excursion),
    }


def timed(fn, repeat: int):
    best, result = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=200, help="experiments in the batch figure")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing (best is kept)")
    args = ap.parse_args()
    params = default_params()
    n = round(DURATION / DT)
    u = step_inputs(n)
    ref = reference(u, params)
    x0 = initial_state(params)

    t_ours, tr = timed(lambda: simulate(u, DT, params=params, x0=x0, substeps=1), args.repeat)
    t_pc, x_pc = timed(lambda: python_control(u, params, max_step=DT), 1)
    t_pc_default, x_pc_default = timed(lambda: python_control(u, params), 1)
    print(json.dumps({
        "figure": "single_60s_experiment", "sim_seconds": DURATION,
        "trms_sim_s": round(t_ours, 4), "python_control_s": round(t_pc, 4),
        "ratio": round(t_pc / t_ours, 1), "required_ratio": 5,
        "baseline": "input_output_response, RK45, max_step = 0.01 s (equal accuracy)",
        "trms_sim_accuracy": errors(tr.x, ref), "python_control_accuracy": errors(x_pc, ref),
        "python_control_default_tolerances_s": round(t_pc_default, 4),
        "ratio_vs_default_tolerances": round(t_pc_default / t_ours, 1),
        "python_control_default_accuracy": errors(x_pc_default, ref),
        "accuracy_required": {"pitch_max_abs_err_rad": 1e-3, "yaw_max_rel_err": 1e-4},
        "step": "RK4, h = 0.01 s (one step per sample)",
    }))

    rng = np.random.default_rng(1)
    sets = [params.replace(I1=params.I1 * s1, kc=params.kc * s2, B1phi=params.B1phi * s3)
            for s1, s2, s3 in rng.uniform(0.8, 1.2, size=(args.batch, 3))]
    simulate_batch(u[:10], DT, params=sets[:2])  # load or compile the kernel outside the timing
    t_batch, btr = timed(lambda: simulate_batch(u, DT, params=sets, x0=x0), args.repeat)
    check = simulate(u, DT, params=sets[-1], x0=x0)
    sim_seconds = args.batch * DURATION
    ours_tp = sim_seconds / t_batch
    pc_tp = DURATION / t_pc
    print(json.dumps({
        "figure": "batch_throughput", "experiments": args.batch, "sim_seconds": sim_seconds,
        "trms_sim_batch_s": round(t_batch, 4), "python_control_one_experiment_s": round(t_pc, 4),
        "trms_sim_sim_s_per_s": round(ours_tp, 1), "python_control_sim_s_per_s": round(pc_tp, 1),
        "ratio": round(ours_tp / pc_tp, 1), "required_ratio": 200,
        "batch_vs_single_max_abs_diff": float(np.max(np.abs(btr.x[-1] - check.x))),
    }))


if __name__ == "__main__":
    main()
