"""Harness of the hidden-effect suite: data from the simulator with effects drawn by a seeded random
draw, sensor noise and quantisation, under open- or closed-loop excitation. The diagnosis under test
sees only the returned dataset; the drawn truth stays here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trms_control.controller import ControllerConfig, Mode, PIDController
from trms_identification.datasets import Dataset, from_columns
from trms_sim.effects import (
    Backlash,
    CrossCoupling,
    DeadZone,
    Effect,
    InputDelay,
    SensorOffset,
    ThrustAsymmetry,
    ThrustDrift,
    YawCable,
    YawStopper,
)
from trms_sim.params import ModelConfig, default_params
from trms_sim.plant import PlantSimulator

DT = 0.01
NOISE_RAD = 0.001
QUANTUM_RAD = 2 * np.pi / 4096


def _away_from_one(rng, lo, hi):
    """A factor in [lo, hi] or [1/hi, 1/lo] (weaker or stronger), never close to 1."""
    f = rng.uniform(lo, hi)
    return f if rng.random() < 0.5 else 1.0 / f


def draw_effect(rng, kind: str) -> Effect:
    """One effect of ``kind`` with random parameters in physically sensible, detectable ranges."""
    rotor = str(rng.choice(["main", "tail"]))
    if kind == "dead_zone":
        return DeadZone(rotor, rng.uniform(0.15, 0.5))
    if kind == "thrust_asymmetry":
        return ThrustAsymmetry(rotor, _away_from_one(rng, 0.5, 0.8))
    if kind == "backlash":
        return Backlash(rotor, rng.uniform(0.2, 0.6))
    if kind == "input_delay":
        return InputDelay(str(rng.choice(["main", "tail", "both"])), round(rng.uniform(0.05, 0.3), 2))
    if kind == "yaw_cable":
        return YawCable(rng.uniform(0.02, 0.15), rng.uniform(-0.5, 0.5))
    if kind == "yaw_stopper":
        return YawStopper(rng.uniform(0.8, 2.0))
    if kind == "thrust_drift":
        return ThrustDrift(rotor, float(rng.choice([-1, 1])) * rng.uniform(0.06, 0.2))
    if kind == "sensor_offset":  # a yaw offset is unobservable without a restoring torque: pitch only
        return SensorOffset("pitch", float(rng.choice([-1, 1])) * rng.uniform(0.03, 0.15))
    if kind == "cross_coupling":
        return CrossCoupling(_away_from_one(rng, 0.5, 0.75))
    raise ValueError(kind)


KINDS = ("dead_zone", "thrust_asymmetry", "backlash", "input_delay", "yaw_cable", "yaw_stopper", "thrust_drift",
         "sensor_offset", "cross_coupling")
SLOT = {"dead_zone": "input", "backlash": "input", "input_delay": "input", "thrust_asymmetry": "gain", "thrust_drift": "gain",
        "yaw_cable": "yaw", "yaw_stopper": "yaw", "sensor_offset": "sensor", "cross_coupling": "cross"}


def _touches(e: Effect) -> set[str]:
    """What an effect acts through: the rotors it changes, or the output."""
    ch = getattr(e, "channel", "yaw")
    return {"main", "tail"} if ch == "both" else ({"main"} if e.name == "cross_coupling" else {ch})


def channel_of(e: Effect) -> str:
    return getattr(e, "channel", "yaw")


@dataclass
class Case:
    seed: int
    excitation: str
    effects: list[Effect]
    data: Dataset


def make_case(seed: int, excitation: str, duration_s: float = 120.0) -> Case:
    """Draw none (1 in 5), one (3 in 5) or two effects (1 in 5) and simulate the experiment."""
    rng = np.random.default_rng(seed)
    r = rng.random()
    n_effects = 0 if r < 0.2 else (1 if r < 0.8 else 2)
    effects: list[Effect] = []
    kinds = list(rng.permutation(KINDS))
    for kind in kinds:
        if len(effects) == n_effects:
            break
        e = draw_effect(rng, kind)
        if any(SLOT[kind] == SLOT[o.name] or _touches(e) & _touches(o) for o in effects):
            continue  # two effects at different places of the model, on different channels
        effects.append(e)
    from trms_sim.effects import effects_spec

    plant = PlantSimulator(ModelConfig(params=default_params(), effects=effects_spec(effects)), dt=DT, substeps=2,
                           noise_std_rad=(NOISE_RAD, NOISE_RAD), quantum_rad=QUANTUM_RAD, seed=seed)
    n = round(duration_s / DT)
    hold = int(rng.integers(100, 250))
    lv1 = rng.uniform(-0.7, 1.8, n // hold + 2)
    lv2 = rng.uniform(-1.4, 1.4, n // hold + 2) + (0.6 if any(isinstance(e, YawStopper) for e in effects) else 0.0) * rng.choice([-1, 1])
    if excitation == "closed_loop":
        P = default_params()
        pitch_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=2.0, ki=0.6, kd=1.2, dt=DT, pitch_trim=True,
                                                 trim_params=(P.a1, P.b1, P.Mg, P.k1, P.T10)))
        yaw_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=1.5, ki=0.2, kd=0.8, dt=DT))
        sp_pitch = rng.uniform(-0.3, 0.6, n // 500 + 2)
        sp_yaw = rng.uniform(-1.5, 1.5, n // 500 + 2)
    rows = []
    reading = plant.reading()
    for k in range(n):
        if k < 200:
            u1 = u2 = 0.0  # the rig held at rest first
        elif excitation == "closed_loop":
            u1 = pitch_c.update(float(sp_pitch[k // 500]), reading.pitch).u + 0.3 * (lv1[k // hold] - 0.55)
            u2 = yaw_c.update(float(sp_yaw[k // 500]), reading.yaw, u_main=u1).u + 0.3 * lv2[k // hold]
        else:
            u1, u2 = float(lv1[k // hold]), float(lv2[k // hold])
        u1, u2 = float(np.clip(u1, -2.5, 2.5)), float(np.clip(u2, -2.5, 2.5))
        rows.append((reading.t, u1, u2, reading.pitch, reading.yaw, reading.pitch_rate + rng.normal(0, 0.01),
                     reading.yaw_rate + rng.normal(0, 0.01)))
        reading = plant.step(u1, u2)
    arr = np.array(rows)
    cols = {name: arr[:, i] for i, name in enumerate(("t", "u_main", "u_tail", "pitch", "yaw", "pitch_rate", "yaw_rate"))}
    return Case(seed, excitation, effects, from_columns(f"hidden case {seed}", cols))


def parameters_close(truth: Effect, found: dict[str, dict], rel: float = 0.2) -> bool:
    """Every fitted parameter within ``rel`` of the truth (rest angles and offsets: 0.1 rad absolute)."""
    true = truth.parameters()
    for name, entry in found.items():
        t, v = float(true[name]), float(entry["value"])
        if name == "rest_rad":
            if abs(v - t) > 0.1:
                return False
        elif abs(v - t) > rel * abs(t):
            return False
    return True
