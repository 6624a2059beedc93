"""What the diagnosis can name: every effect of the vocabulary on each channel it can act on
(:class:`Candidate`, from the parameters each effect class declares), and the physical groups of
the spec's parameters that may simply be wrong for a rig (:class:`ParameterGroup`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from trms_identification.datasets import Dataset
from trms_sim.effects import (
    Backlash,
    CrossCoupling,
    DeadZone,
    Effect,
    InputDelay,
    ParameterSpec,
    SensorOffset,
    ThrustAsymmetry,
    ThrustDrift,
    YawCable,
    YawStopper,
)
from trms_sim.params import ModelParams

__all__ = ["Candidate", "ParameterGroup", "PARAMETER_GROUPS", "candidates", "parameter_groups", "excited_rotors",
           "PARAMETER_DETECTION_LOG", "PARAMETER_BOUND_LOG", "PARAMETER_PROBE_LOG"]

#: The rotor effects, in the order they are tried on each excited rotor.
ROTOR_EFFECTS: tuple[type[Effect], ...] = (DeadZone, ThrustAsymmetry, Backlash, InputDelay, ThrustDrift)
#: Smallest factor on a parameter that is taken as a change (log), and the search bounds of a factor (log).
PARAMETER_DETECTION_LOG = math.log(1.03)
PARAMETER_BOUND_LOG = math.log(20.0)
PARAMETER_PROBE_LOG = math.log(1.05)


@dataclass(frozen=True)
class Candidate:
    """One effect class on one channel, with the coarse grid of each fitted parameter (the class's own grid,
    scaled to the record where the class says so)."""

    cls: type[Effect]
    channel: str
    grids: dict[str, np.ndarray]
    least: dict[str, float] = field(default_factory=dict)  # parameter -> the smallest value the record allows (a stop's limit)

    @property
    def effect(self) -> str:
        return self.cls.name

    @property
    def key(self) -> str:
        return f"{self.effect}:{self.channel}"

    @property
    def specs(self) -> dict[str, ParameterSpec]:
        return self.cls.PARAMETERS

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        return {n: (max(s.bounds[0], self.least.get(n, -np.inf)), s.bounds[1]) for n, s in self.cls.PARAMETERS.items()}

    def build(self, p: dict[str, np.ndarray | float]) -> Effect:
        """The effect with the parameters ``p`` (floats, or arrays: one value per member of a batch)."""
        return self.cls(self.channel, **p) if len(self.cls.CHANNELS) > 1 else self.cls(**p)

    def beyond_limits(self, p: dict[str, float]) -> bool:
        """The fitted parameters depart from "no effect" by at least their detection limits, and none lies below what
        the record allows (a yaw stop the beam went past by more than a stop lets it is no stop)."""
        for name, v in p.items():
            spec = self.cls.PARAMETERS[name]
            if spec.neutral is not None and abs(v - spec.neutral) <= spec.detection_limit:
                return False
            if v < self.least.get(name, -np.inf):
                return False
        return True


#: How far the measured yaw may go past a stop's limit (rad): a stop of 20 N m/rad holds the beam within a few
#: hundredths of a radian of it.
STOP_PENETRATION_RAD = 0.1


def _candidate(cls: type[Effect], channel: str, yaw_span: float = 1.0, least: dict[str, float] | None = None) -> Candidate:
    """The candidate with the class's grids (scaled to the record where it says so; starting at ``least`` where the
    record rules smaller values out)."""
    least = dict(least or {})
    grids = {}
    for n, s in cls.PARAMETERS.items():
        g = np.array(s.grid) * yaw_span if s.grid_scale == "yaw_span" else np.array(s.grid)
        if n in least and g.min() < least[n]:
            g = np.linspace(least[n], max(g.max(), least[n] + 1e-3), g.size)
        grids[n] = g
    return Candidate(cls, channel, grids, least)


def excited_rotors(ds: Dataset) -> list[str]:
    """The rotors whose voltage changes in the record (nothing about an unexcited rotor can be told)."""
    return [ch for i, ch in enumerate(("main", "tail")) if np.std(ds.u[:, i]) > 1e-3]


def candidates(ds: Dataset) -> list[Candidate]:
    """Every candidate of the vocabulary that the data can speak to."""
    rotors = excited_rotors(ds)
    out = [_candidate(cls, ch) for ch in rotors for cls in ROTOR_EFFECTS]
    if len(rotors) == 2:
        out.append(_candidate(InputDelay, "both"))
    yaw_span = float(np.max(np.abs(ds.yaw)))
    if 0.05 < yaw_span < 2 * math.pi:  # a yaw that went round has met no stop
        out.append(_candidate(YawStopper, "yaw", yaw_span, {"limit_rad": yaw_span - STOP_PENETRATION_RAD}))
    out += [_candidate(YawCable, "yaw"), _candidate(SensorOffset, "pitch"), _candidate(SensorOffset, "yaw"),
            _candidate(CrossCoupling, "yaw")]
    return out


@dataclass(frozen=True)
class ParameterGroup:
    """A physical group of the spec's parameters that may be wrong for a rig (a cause named ``parameter``).

    Each entry of ``free`` is one factor, fitted in log space, on the spec parameters it names (the
    thrust gain scales ``a1`` and ``b1`` together)."""

    name: str
    channel: str
    free: tuple[tuple[str, ...], ...]

    @property
    def key(self) -> str:
        return f"parameter:{self.name}"

    @property
    def effect(self) -> str:
        return "parameter"


#: The parameter groups the diagnosis tests as causes. The cross reaction's gain ``kc`` is the
#: vocabulary's ``cross_coupling``; the group here is the shape of its lead-lag filter.
PARAMETER_GROUPS = (
    ParameterGroup("gravity", "pitch", (("Mg",),)),
    ParameterGroup("pitch_inertia", "pitch", (("I1",),)),
    ParameterGroup("pitch_friction", "pitch", (("B1psi",), ("B2psi",))),
    ParameterGroup("gyroscopic", "pitch", (("Kgy",),)),
    ParameterGroup("yaw_inertia", "yaw", (("I2",),)),
    ParameterGroup("yaw_friction", "yaw", (("B1phi",), ("B2phi",))),
    ParameterGroup("cross_reaction", "yaw", (("T0",), ("Tp",))),
    ParameterGroup("main_lag", "main", (("T11",),)),
    ParameterGroup("main_thrust", "main", (("a1", "b1"),)),
    ParameterGroup("tail_lag", "tail", (("T21",),)),
    ParameterGroup("tail_thrust", "tail", (("a2", "b2"),)),
)


def parameter_groups(ds: Dataset, params: ModelParams, *, lock_pitch: bool = False, lock_yaw: bool = False) -> list[ParameterGroup]:
    """The parameter groups the data can speak to (an axis that moves, a rotor that is excited; no
    factor on a parameter that is zero)."""
    rotors = excited_rotors(ds)
    main, tail = "main" in rotors, "tail" in rotors
    values = params.as_dict()
    out = []
    for g in PARAMETER_GROUPS:
        if (g.channel == "pitch" and lock_pitch) or (g.channel == "yaw" and lock_yaw):
            continue
        if g.channel in ("main", "tail") and not (main if g.channel == "main" else tail):
            continue
        if (g.name == "cross_reaction" and not main) or (g.name == "gyroscopic" and (lock_yaw or not main)):
            continue
        free = tuple(names for names in g.free if all(values[n] != 0.0 for n in names))
        if free:
            out.append(ParameterGroup(g.name, g.channel, free))
    return out
