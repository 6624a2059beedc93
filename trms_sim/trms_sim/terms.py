"""Missing torque terms (docs/model.md, "A missing term"): additive torques on the right-hand side of the
pitch or yaw equation, each a sparse sum of library functions of the state with coefficients in N m.

:data:`TERM_LIBRARY` holds the functions under the spec's names, with the equations each may act in (a
function with the shape of a parameter or an effect is never a term: ``sin(psi)``, ``cos(psi)`` on pitch).
:class:`TermTorques` is the model extension that adds them (an :class:`~trms_sim.effects.Effect`, so every
path that runs effects runs terms: the float and NumPy simulations, the compiled kernels, the plant and the
simulator node). In a parameter file: ``terms: {pitch: {"dphi^2*sin(psi)*cos(psi)": 0.004}, yaw: {...}}``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .effects import Effect, build_effects
from .errors import ParameterFileError

__all__ = ["TermFunction", "TERM_LIBRARY", "TERM_NAMES", "EQUATIONS", "TermTorques", "build_terms", "terms_spec",
           "validate_terms", "evaluate", "allowed", "check_function", "model_effects"]

EQUATIONS = ("pitch", "yaw")


@dataclass(frozen=True)
class TermFunction:
    """One function of the term library: its value at a state (``f(psi, dpsi, phi, dphi, tau1, tau2, xp)``, with
    ``xp`` the math or NumPy module) and the equations it may act in (with the reason where it may not)."""

    name: str
    value: Callable[..., Any]
    meaning: str
    not_on: Mapping[str, str]  # equation -> why the function is no term there


#: The library, in the spec's order and with its names exactly.
TERM_LIBRARY: dict[str, TermFunction] = {t.name: t for t in (
    TermFunction("1", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: 1.0 + 0.0 * psi, "a constant torque", {}),
    TermFunction("sin(psi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: xp.sin(psi), "a torque with the pitch angle",
                 {"pitch": "it is the gravity torque's shape (the parameter Mg)"}),
    TermFunction("cos(psi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: xp.cos(psi), "a torque with the pitch angle",
                 {"pitch": "it is a gravity angle, the effect sensor_offset on pitch"}),
    TermFunction("dpsi*abs(dpsi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: dpsi * abs(dpsi), "quadratic air drag on pitch", {}),
    TermFunction("phi^3", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: phi * phi * phi, "a torque with the yaw angle", {}),
    TermFunction("sin(phi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: xp.sin(phi), "a torque with the yaw angle", {}),
    TermFunction("cos(phi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: xp.cos(phi), "a torque with the yaw angle", {}),
    TermFunction("dphi*abs(dphi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: dphi * abs(dphi), "quadratic air drag on yaw", {}),
    TermFunction("dphi^2*sin(psi)*cos(psi)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: dphi * dphi * xp.sin(psi) * xp.cos(psi),
                 "the centrifugal torque of a beam spinning in yaw", {}),
    TermFunction("dpsi*dphi", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: dpsi * dphi, "a rate product the Kgy term does not have",
                 {}),
    TermFunction("tau1", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: tau1 + 0.0 * psi, "the main rotor", {}),
    TermFunction("tau1*abs(tau1)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: tau1 * abs(tau1), "the main rotor", {}),
    TermFunction("tau2", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: tau2 + 0.0 * psi, "the tail rotor (on pitch: a tilted tail rotor)",
                 {}),
    TermFunction("tau2*abs(tau2)", lambda psi, dpsi, phi, dphi, tau1, tau2, xp: tau2 * abs(tau2), "the tail rotor", {}),
)}
TERM_NAMES = tuple(TERM_LIBRARY)


def allowed(equation: str) -> list[str]:
    """The library's functions that may be a term of ``equation``."""
    return [n for n, t in TERM_LIBRARY.items() if equation not in t.not_on]


def evaluate(psi: Any, dpsi: Any, phi: Any, dphi: Any, tau1: Any, tau2: Any, names: list[str] | tuple[str, ...] = TERM_NAMES,
             xp: Any = np) -> list[Any]:
    """The library functions ``names`` at the states (floats with ``xp=math``, arrays with NumPy)."""
    return [TERM_LIBRARY[n].value(psi, dpsi, phi, dphi, tau1, tau2, xp) for n in names]


def _coefficient(v: Any, where: str) -> Any:
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a finite number (N m), got {v!r}") from None
    if isinstance(v, bool) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{where} must be a finite number (N m), got {v!r}")
    return float(arr) if arr.ndim == 0 else arr


class TermTorques(Effect):
    """Additive torques (N m) on the pitch or yaw equation: ``sum(coefficient * function(state))`` over the
    library functions named in ``coefficients`` (floats, or arrays (B,) for a batch)."""

    name = "term"
    CHANNELS = EQUATIONS

    def __init__(self, channel: str, coefficients: Mapping[str, Any]) -> None:
        if channel not in EQUATIONS:
            raise ValueError(f"a term acts in the pitch or the yaw equation, got {channel!r}")
        self.channel = channel
        out = {}
        for fname, v in dict(coefficients).items():
            check_function(channel, fname)
            out[fname] = _coefficient(v, f"term {channel} {fname!r}")
        self.coefficients = out

    def torque(self, psi: Any, dpsi: Any, phi: Any, dphi: Any, tau1: Any, tau2: Any, xp: Any) -> Any:
        total: Any = 0.0
        for fname, c in self.coefficients.items():
            total = total + c * TERM_LIBRARY[fname].value(psi, dpsi, phi, dphi, tau1, tau2, xp)
        return total

    def extra_torques(self, psi, dpsi, phi, dphi, t, sign, tau1=0.0, tau2=0.0):
        import math

        xp = math if isinstance(psi, float | int) else np
        m = self.torque(psi, dpsi, phi, dphi, tau1, tau2, xp)
        return (m, 0.0) if self.channel == "pitch" else (0.0, m)

    def parameters(self) -> dict[str, Any]:
        return {"channel": self.channel,
                "coefficients": {k: (float(v) if np.ndim(v) == 0 else np.asarray(v).tolist()) for k, v in self.coefficients.items()}}

    def kernel_terms(self) -> dict[str, Any]:
        return {f"term_{self.channel}_{TERM_NAMES.index(k)}": v for k, v in self.coefficients.items()}


def check_function(equation: str, fname: str) -> None:
    """Raise ValueError when ``fname`` is not a term of ``equation`` (not in the library, or the shape of a
    parameter or an effect there), naming what is."""
    if equation not in EQUATIONS:
        raise ValueError(f"terms act in the pitch or the yaw equation, got {equation!r}")
    t = TERM_LIBRARY.get(fname)
    if t is None:
        raise ValueError(f"{fname!r} is not a function of the term library; its functions are {', '.join(TERM_NAMES)}")
    if equation in t.not_on:
        raise ValueError(f"{fname!r} is no term of the {equation} equation: {t.not_on[equation]}; "
                         f"its terms are {', '.join(allowed(equation))}")


def build_terms(spec: Mapping[str, Any] | None) -> list[TermTorques]:
    """The term effects of a parameter file's ``terms`` mapping (``{pitch: {function: N m}, yaw: {...}}``)."""
    out = []
    for equation, coefficients in (spec or {}).items():
        if not isinstance(coefficients, Mapping):
            raise ParameterFileError(f"terms {equation!r}: a mapping of library function: coefficient (N m)")
        try:
            if coefficients:
                out.append(TermTorques(str(equation), coefficients))
        except ValueError as exc:
            raise ParameterFileError(f"terms: {exc}") from None
    return out


def validate_terms(spec: Mapping[str, Any] | None) -> None:
    """Raise :class:`ParameterFileError` when a ``terms`` mapping cannot be built."""
    build_terms(spec)


def terms_spec(effects: list[Effect]) -> dict[str, dict[str, float]]:
    """The ``terms`` mapping of a parameter file that builds the term effects among ``effects`` again."""
    out: dict[str, dict[str, float]] = {}
    for e in effects:
        if isinstance(e, TermTorques):
            out.setdefault(e.channel, {}).update({k: float(v) for k, v in e.coefficients.items()})
    return out


def model_effects(config: Any) -> list[Effect]:
    """Every extension of a parameter file's model (a :class:`~trms_sim.params.ModelConfig`): its effects, then its terms."""
    return [*build_effects(config.effects), *build_terms(getattr(config, "terms", None))]
