"""What the diagnosis is worth for control: gains tuned on the diagnosed model against gains tuned on the nominal one.

    trms tune payoff [--out tuning-payoff] [--cases all]

For each case, a rig whose parameters are off or that has an effect the nominal model leaves out:

1. a closed-loop record of it (120 s at 100 Hz, the nominal demo gains, random set-point steps and a
   dither, 1 mrad sensor noise and encoder quantisation), as a user records a rig;
2. :func:`trms_identification.diagnosis.diagnose` on that record: the corrected parameters and the
   effects it names make the extended model;
3. the loop tuned on the extended model (:mod:`trms_control.nonlinear_tuning`, the demo's command and
   budget, its first swarm holding the gains in use) against the demo's gains (tuned the same way on
   the nominal model);
4. both sets of gains run on the true plant: the criterion and the step metrics of the tuning profile.

The true plant stays here; the diagnosis and the tuner see only the record. Writes ``payoff.json`` and
``payoff.md`` (the table of the README).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["CASES", "PayoffCase", "record", "run_case", "main"]


@dataclass(frozen=True)
class PayoffCase:
    """A rig: factors on nominal parameters and effects (``trms_sim.effects`` spec)."""

    name: str
    description: str
    factors: dict[str, float] = field(default_factory=dict)
    effects: dict[str, Any] = field(default_factory=dict)


CASES = (
    PayoffCase("heavy_beam", "beam 20 % heavier (Mg x 1.2), pitch bearing 40 % stiffer (B1psi x 1.4)", {"Mg": 1.2, "B1psi": 1.4}),
    PayoffCase("weak_main_rotor", "main rotor thrust 20 % weaker (a1, b1 x 0.8)", {"a1": 0.8, "b1": 0.8}),
    PayoffCase("thrust_asymmetry", "main rotor gives 60 % thrust backwards", effects={"thrust_asymmetry": {"channel": "main",
                                                                                                            "backward_gain": 0.6}}),
    PayoffCase("yaw_cable", "a cable pulls yaw back (0.1 N m/rad about 0.3 rad)", effects={"yaw_cable": {"stiffness_nm_per_rad": 0.1,
                                                                                                         "rest_rad": 0.3}}),
    PayoffCase("coupling_and_yaw_friction", "cross reaction 50 % stronger, yaw friction 30 % higher",
               {"B1phi": 1.3}, {"cross_coupling": {"gain": 1.5}}),
)


def _demo_config() -> dict:
    return yaml.safe_load((resources.files("trms_bringup") / "data" / "demo_closed_loop.yaml").read_text())


def _true_plant(case: PayoffCase) -> tuple[Any, list[Any]]:
    from trms_sim.effects import build_effects
    from trms_sim.params import default_params

    p = default_params()
    return p.replace(**{k: getattr(p, k) * f for k, f in case.factors.items()}), build_effects(case.effects)


def record(case: PayoffCase, *, duration_s: float = 120.0, seed: int = 1, noise_rad: float = 0.001) -> Any:
    """A closed-loop record of the case's rig under the demo's gains (the controllers as the nodes run them)."""
    from trms_control.controller import ControllerConfig, Mode, PIDController
    from trms_identification.datasets import from_columns
    from trms_sim.params import ModelConfig, default_params
    from trms_sim.plant import PlantSimulator

    dt = 0.01
    true, _ = _true_plant(case)
    plant = PlantSimulator(ModelConfig(params=true, effects=case.effects), dt=dt, substeps=2, noise_std_rad=(noise_rad, noise_rad),
                           quantum_rad=2 * np.pi / 4096, seed=seed)
    cfg = _demo_config()
    nominal = default_params()  # the controllers' trim is the nominal model's: the user's rig is not known yet
    trim = (nominal.a1, nominal.b1, nominal.Mg, nominal.k1, nominal.T10)

    def law(section: dict, **extra: Any) -> PIDController:
        mode = Mode(section["mode"])
        return PIDController(ControllerConfig(mode=mode, kp=section["kp"], ki=section["ki"], kd=section["kd"],
                                              lam=section.get("lambda", 1.0) if mode is Mode.FOPID else 1.0,
                                              mu=section.get("mu", 1.0) if mode is Mode.FOPID else 1.0, dt=dt,
                                              derivative_on_measurement=True, **extra))

    pitch_c = law(cfg["pitch_controller"], pitch_trim=True, trim_params=trim)
    yaw_c = law(cfg["yaw_controller"], yaw_decoupling=cfg["yaw_controller"].get("yaw_decoupling", 0.0))
    rng = np.random.default_rng(seed)
    n = round(duration_s / dt)
    sp_pitch = rng.uniform(-0.15, 0.35, n // 800 + 2)
    sp_yaw = rng.uniform(-0.8, 0.8, n // 800 + 2)
    dither = rng.uniform(-0.1, 0.1, (n // 150 + 2, 2))
    rows, reading, u1_prev = [], plant.reading(), 0.0
    for k in range(n):
        if k < 200:
            u1 = u2 = 0.0
        else:
            u1 = pitch_c.update(float(sp_pitch[k // 800]), reading.pitch).u + dither[k // 150, 0]
            u2 = yaw_c.update(float(sp_yaw[k // 800]), reading.yaw, u_main=u1_prev).u + dither[k // 150, 1]
        u1, u2 = float(np.clip(u1, -2.5, 2.5)), float(np.clip(u2, -2.5, 2.5))
        rows.append((reading.t, u1, u2, reading.pitch, reading.yaw))
        u1_prev = u1
        reading = plant.step(u1, u2)
    arr = np.array(rows)
    return from_columns(f"payoff {case.name}", {k: arr[:, i] for i, k in enumerate(("t", "u_main", "u_tail", "pitch", "yaw"))})


def _demo_x(problem: Any) -> np.ndarray:
    cfg = _demo_config()
    return np.array([cfg[f"{n.split('.')[0]}_controller"][n.split(".")[1]] for n in problem.names])


def run_case(case: PayoffCase, *, iterations: int = 40, population: int = 40, seed: int = 0) -> dict[str, Any]:
    """Record, diagnose, tune on the extended model, run both sets of gains on the true plant."""
    from trms_control.nonlinear_tuning import DEMO_BOUNDS, DEMO_PENALTY, NonlinearProblem, profile_metrics, tune_nonlinear
    from trms_identification.diagnosis import diagnose

    started = time.perf_counter()
    ds = record(case)
    d = diagnose(ds)
    usable = [e for e in d.effects if e.kernel_terms() is not None or e.cross_gain() is not None]
    left_out = [e.name for e in d.effects if e not in usable]
    kw = {"bounds": dict(DEMO_BOUNDS), "penalty": DEMO_PENALTY}
    extended = NonlinearProblem(params=d.params, effects=tuple(usable), **kw)
    x_nom = _demo_x(extended)  # the gains in use: the retuning starts from them, as a user's would
    res = tune_nonlinear(extended, "pso", seed=seed, iterations=iterations, population=population,
                         x0=dict(zip(extended.names, x_nom)))
    true_params, true_effects = _true_plant(case)
    truth = NonlinearProblem(params=true_params, effects=tuple(true_effects), **kw)
    X = np.stack([x_nom, res.optim.x])
    cost = truth.batch_cost(X)
    states, _, _ = truth.simulate(X)
    m = profile_metrics(truth.t, states, truth.profile)

    def row(i: int) -> dict[str, float]:
        return {"cost": float(cost[i]), "itae": float(m["itae_pitch"][i] + m["itae_yaw"][i]),
                "overshoot_pitch_pct": float(m["overshoot_pitch_pct"][i]), "overshoot_yaw_pct": float(m["overshoot_yaw_pct"][i]),
                "yaw_disturbance_rad": float(m["yaw_disturbance_rad"][i])}

    findings = [f.effect if f.effect != "parameter" else f"parameter {f.group}" for f in d.findings]
    return {"case": case.name, "description": case.description, "verdict": d.verdict, "findings": findings,
            "left_out": left_out, "nominal_gains_on_true_plant": row(0), "extended_gains_on_true_plant": row(1),
            "extended_gains": {"pitch": res.pitch, "yaw": res.yaw}, "wall_s": time.perf_counter() - started}


def format_table(rows: list[dict[str, Any]]) -> str:
    """The README's payoff table."""
    out = ["| case (the true rig) | the diagnosis named | cost, nominal-tuned gains | cost, extended-tuned gains | "
           "ITAE nominal / extended | overshoot % pitch, yaw: nominal / extended | yaw thrown off, rad: nominal / extended |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        a, b = r["nominal_gains_on_true_plant"], r["extended_gains_on_true_plant"]
        named = ", ".join(r["findings"]) or "nothing"
        if r["left_out"]:
            named += f" (not in the closed-loop tuner: {', '.join(r['left_out'])})"
        out.append(f"| {r['description']} | {named} | {a['cost']:.2f} | {b['cost']:.2f} | {a['itae']:.2f} / {b['itae']:.2f} | "
                   f"{a['overshoot_pitch_pct']:.1f}, {a['overshoot_yaw_pct']:.1f} / {b['overshoot_pitch_pct']:.1f}, "
                   f"{b['overshoot_yaw_pct']:.1f} | {a['yaw_disturbance_rad']:.3f} / {b['yaw_disturbance_rad']:.3f} |")
    return "\n".join(out)


def main(argv: list[str] | None = None, prog: str = "trms tune payoff") -> int:
    """Entry point of ``trms tune payoff``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("tuning-payoff"))
    ap.add_argument("--cases", nargs="+", default=["all"], help=f"cases to run: all or some of {', '.join(c.name for c in CASES)}")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--population", type=int, default=40)
    args = ap.parse_args(argv)
    names = [c.name for c in CASES]
    unknown = [c for c in args.cases if c != "all" and c not in names]
    if unknown:
        print(f"trms tune payoff: unknown case(s) {', '.join(unknown)}; one of {', '.join(names)} or all", file=sys.stderr)
        return 2
    chosen = [c for c in CASES if "all" in args.cases or c.name in args.cases]
    from tqdm import tqdm

    rows = [run_case(c, iterations=args.iterations, population=args.population) for c in tqdm(chosen, desc="cases", unit="case")]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "payoff.json").write_text(json.dumps(rows, indent=1))
    table = format_table(rows)
    (args.out / "payoff.md").write_text(table + "\n")
    print(table)
    better = sum(r["extended_gains_on_true_plant"]["cost"] < r["nominal_gains_on_true_plant"]["cost"] for r in rows)
    worse = sum(r["extended_gains_on_true_plant"]["cost"] > r["nominal_gains_on_true_plant"]["cost"] * 1.001 for r in rows)
    print(f"extended-model gains better on {better} of {len(rows)} cases, worse on {worse}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
