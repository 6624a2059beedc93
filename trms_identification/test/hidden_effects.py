"""Harness of the hidden-effect suite: data from the simulator with effects drawn by a seeded random
draw, sensor noise and quantisation, under open- or closed-loop excitation. The diagnosis under test
sees only the returned dataset; the drawn truth stays here."""

from __future__ import annotations

from dataclasses import dataclass, field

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
#: Closed-loop excitations: set-point ranges (pitch, yaw) scaled, and the dither on both voltages (V).
#: ``closed_loop`` (the first suite's) drives both loops into saturation and loops the beam over the
#: top; ``closed_loop_calm`` keeps the beam within its range, as a rig's record would.
CLOSED_LOOP = {"closed_loop": ((1.0, 1.0), 0.3), "closed_loop_calm": ((0.6, 0.4), 0.1)}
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


#: Parameter groups a drawn rig may have wrong (spec names, one factor each), with the channel a
#: diagnosis should name: a heavier beam, a stiffer bearing, a slower or weaker motor.
PARAMETER_TRUTH = {"gravity": ("pitch", ("Mg",)), "pitch_inertia": ("pitch", ("I1",)), "pitch_friction": ("pitch", ("B1psi",)),
                   "yaw_inertia": ("yaw", ("I2",)), "yaw_friction": ("yaw", ("B1phi",)), "main_lag": ("main", ("T11",)),
                   "tail_lag": ("tail", ("T21",)), "main_thrust": ("main", ("a1", "b1")), "tail_thrust": ("tail", ("a2", "b2"))}


def draw_parameters(rng, n_groups: int, lo: float = 0.05, hi: float = 0.3) -> dict[str, float]:
    """Factors on the parameters of ``n_groups`` groups, each off by lo..hi (up or down)."""
    out: dict[str, float] = {}
    for g in rng.choice(sorted(PARAMETER_TRUTH), size=n_groups, replace=False):
        f = 1.0 + float(rng.choice([-1, 1])) * rng.uniform(lo, hi)
        for name in PARAMETER_TRUTH[str(g)][1]:
            out[name] = f
    return out


@dataclass
class Case:
    seed: int
    excitation: str
    effects: list[Effect]
    data: Dataset
    factors: dict[str, float] = field(default_factory=dict)  # parameter -> true factor on the nominal value
    outside: str = ""  # an effect outside the vocabulary (amplifier saturation, encoder scale error)


#: A drawn rig whose beam leaves this pitch range goes over the top (a real one meets its stops): drawn again.
PITCH_RANGE_RAD = 1.3


def make_case(seed: int, excitation: str, duration_s: float = 120.0, *, n_effects: int | None = None, n_groups: int = 0,
              outside: str = "", noise_rad: float = NOISE_RAD, _attempt: int = 0) -> Case:
    """Draw none (1 in 5), one (3 in 5) or two effects (1 in 5) (or ``n_effects``), ``n_groups`` parameter groups
    off by 5-30 %, an effect ``outside`` the vocabulary, and simulate the experiment. Wrong parameters
    can make the beam loop over the top under the same excitation (not a record a rig gives): such a
    draw of the parameters is replaced by the next one."""
    rng = np.random.default_rng(seed)
    r = rng.random()
    if n_effects is None:
        n_effects = 0 if r < 0.2 else (1 if r < 0.8 else 2)
    factors = draw_parameters(np.random.default_rng(seed + 10_000 + 7919 * _attempt), n_groups) if n_groups else {}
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

    nominal = default_params()
    true = nominal.replace(**{k: getattr(nominal, k) * f for k, f in factors.items()})
    plant = PlantSimulator(ModelConfig(params=true, effects=effects_spec(effects)), dt=DT, substeps=2,
                           noise_std_rad=(noise_rad, noise_rad), quantum_rad=QUANTUM_RAD, seed=seed)
    saturation_v = float(rng.uniform(1.2, 1.6)) if outside == "saturation" else np.inf
    scale = 1.0 + float(rng.choice([-1, 1])) * float(rng.uniform(0.1, 0.2)) if outside == "encoder_scale" else 1.0
    n = round(duration_s / DT)
    hold = int(rng.integers(100, 250))
    lv1 = rng.uniform(-0.7, 1.8, n // hold + 2)
    lv2 = rng.uniform(-1.4, 1.4, n // hold + 2) + (0.6 if any(isinstance(e, YawStopper) for e in effects) else 0.0) * rng.choice([-1, 1])
    if excitation in CLOSED_LOOP:
        sp_scale, dither = CLOSED_LOOP[excitation]
        P = default_params()
        if excitation == "closed_loop":
            pitch_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=2.0, ki=0.6, kd=1.2, dt=DT, pitch_trim=True,
                                                     trim_params=(P.a1, P.b1, P.Mg, P.k1, P.T10)))
            yaw_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=1.5, ki=0.2, kd=0.8, dt=DT))
        else:  # the demo's gains (derivative on the measurement, yaw decoupled from the main rotor)
            pitch_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=1.5, ki=0.8, kd=1.2, dt=DT, pitch_trim=True,
                                                     derivative_on_measurement=True, trim_params=(P.a1, P.b1, P.Mg, P.k1, P.T10)))
            yaw_c = PIDController(ControllerConfig(mode=Mode.IOPID, kp=3.0, ki=1.0, kd=2.0, dt=DT, yaw_decoupling=1.0,
                                                   derivative_on_measurement=True))
        sp_pitch = rng.uniform(-0.3, 0.6, n // 500 + 2) * sp_scale[0]
        sp_yaw = rng.uniform(-1.5, 1.5, n // 500 + 2) * sp_scale[1]
    rows = []
    redraw = bool(factors) and _attempt < 20
    reading = plant.reading()
    for k in range(n):
        if k < 200:
            u1 = u2 = 0.0  # the rig held at rest first
        elif excitation in CLOSED_LOOP:
            u1 = pitch_c.update(float(sp_pitch[k // 500]), scale * reading.pitch).u + dither * (lv1[k // hold] - 0.55)
            u2 = yaw_c.update(float(sp_yaw[k // 500]), reading.yaw, u_main=u1).u + dither * lv2[k // hold]
        else:
            u1, u2 = float(lv1[k // hold]), float(lv2[k // hold])
        u1, u2 = float(np.clip(u1, -2.5, 2.5)), float(np.clip(u2, -2.5, 2.5))
        rows.append((reading.t, u1, u2, scale * reading.pitch, reading.yaw, scale * reading.pitch_rate + rng.normal(0, 0.01),
                     reading.yaw_rate + rng.normal(0, 0.01)))
        if redraw and abs(rows[-1][3]) > PITCH_RANGE_RAD:
            break  # this draw goes over the top: the rest of its record would be thrown away
        reading = plant.step(float(np.clip(u1, -saturation_v, saturation_v)), float(np.clip(u2, -saturation_v, saturation_v)))
    arr = np.array(rows)
    if redraw and np.max(np.abs(arr[:, 3])) > PITCH_RANGE_RAD:
        return make_case(seed, excitation, duration_s, n_effects=n_effects, n_groups=n_groups, outside=outside, noise_rad=noise_rad,
                         _attempt=_attempt + 1)
    cols = {name: arr[:, i] for i, name in enumerate(("t", "u_main", "u_tail", "pitch", "yaw", "pitch_rate", "yaw_rate"))}
    return Case(seed, excitation, effects, from_columns(f"hidden case {seed}", cols), factors, outside)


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
