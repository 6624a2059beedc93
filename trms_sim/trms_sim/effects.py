"""Optional physical terms added to the nominal model, without touching its equations.

An :class:`Effect` can act at four places of the model, each a method with a neutral
default:

- :meth:`Effect.input_stage`: on the zero-order-held voltages, once per sample (dead zone,
  backlash, transport delay); it may keep state, cleared by :meth:`Effect.reset`;
- :meth:`Effect.rotor_gains`: factors on the rotor torques M1, M2 (asymmetric thrust,
  thrust drift);
- :meth:`Effect.cross_gain`: a factor on the main rotor's reaction torque on yaw;
- :meth:`Effect.extra_torques`: torques added to the pitch and yaw equations (cable,
  stopper);
- :meth:`Effect.output_stage`: on the measured angles (sensor offset).

Effects named in a parameter file are looked up in :data:`EFFECTS`; every entry there is a
class whose constructor takes the file's parameters as keyword arguments.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from .errors import ParameterFileError

__all__ = ["Effect", "EFFECTS", "register_effect", "validate_effects", "build_effects"]


class Effect:
    """Base class of a model extension; every hook defaults to "no change"."""

    #: Vocabulary name of the effect (shared/spec/trms-model.md).
    name: ClassVar[str] = ""

    def reset(self) -> None:
        """Clear any internal state (delay line, backlash position)."""

    def input_stage(self, u: np.ndarray, t: float) -> np.ndarray:
        """Map commanded voltages ``u[..., 0:2]`` (V) to the voltages the rotors see, at time t (s)."""
        return u

    def rotor_gains(self, tau1: Any, tau2: Any, t: float) -> tuple[Any, Any] | None:
        """Factors on the main and tail rotor torques, or None for none."""
        return None

    def cross_gain(self) -> float | None:
        """Factor on the cross-reaction torque M_R, or None for none."""
        return None

    def extra_torques(
        self, psi: Any, dpsi: Any, phi: Any, dphi: Any, t: float, sign: Callable[[Any], Any]
    ) -> tuple[Any, Any] | None:
        """Torques (N m) added to the pitch and yaw equations, or None for none."""
        return None

    def output_stage(self, pitch: Any, yaw: Any) -> tuple[Any, Any]:
        """Map true angles (rad) to what the sensors read."""
        return pitch, yaw

    def parameters(self) -> dict[str, float]:
        """The effect's parameters, as written to a parameter file."""
        return {}


#: Registry of the effects a parameter file may name.
EFFECTS: dict[str, type[Effect]] = {}


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: make an effect available to parameter files under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    EFFECTS[cls.name] = cls
    return cls


def build_effects(spec: Mapping[str, Mapping[str, Any]]) -> list[Effect]:
    """Instantiate the effects of a parameter file's ``effects`` mapping."""
    out: list[Effect] = []
    for name, kwargs in spec.items():
        cls = EFFECTS.get(name)
        if cls is None:
            known = ", ".join(sorted(EFFECTS)) or "none are defined yet"
            raise ParameterFileError(f"unknown effect {name!r} (known: {known})")
        if not isinstance(kwargs, Mapping):
            raise ParameterFileError(f"effect {name!r}: parameters must be a mapping")
        try:
            out.append(cls(**dict(kwargs)))
        except (TypeError, ValueError) as exc:
            raise ParameterFileError(f"effect {name!r}: {exc}") from None
    return out


def validate_effects(spec: Mapping[str, Mapping[str, Any]]) -> None:
    """Raise :class:`ParameterFileError` when an ``effects`` mapping cannot be built."""
    build_effects(spec)
