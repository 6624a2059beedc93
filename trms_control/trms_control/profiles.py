"""Set-point and voltage profiles: step, ramp, square, sine, staircase and PRBS, defined in YAML.

A profile is a mapping with ``shape`` and that shape's fields (angles in rad or voltages in V,
times in s)::

    pitch: {shape: step, initial: 0.0, final: 0.2, t0: 2.0}
    yaw:   {shape: staircase, levels: [0.0, 0.5, 0.0], dwell_s: 20.0}

Shapes and fields (all times >= 0 s):

- ``step``: initial, final, t0
- ``ramp``: initial, slope (per s), t0, t1 (the ramp holds after t1)
- ``square``: offset, amplitude, period_s, t0
- ``sine``: offset, amplitude, frequency_hz, t0
- ``staircase``: levels (list), dwell_s; ``up_down: true`` appends the levels back down
- ``prbs``: offset, amplitude, bit_s, seed, t0 (a maximal-length 9-bit LFSR sequence)

:func:`static_characteristic_staircase` is the thesis's open-loop staircase 0 -> 5 -> 0 V in
0.5 V steps, i.e. -2.5 -> 2.5 -> -2.5 V in the model convention.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["ProfileError", "Profile", "profile_from_mapping", "profiles_from_mapping", "static_characteristic_staircase"]

_FIELDS: dict[str, dict[str, Any]] = {
    "step": {"initial": 0.0, "final": 0.0, "t0": 0.0},
    "ramp": {"initial": 0.0, "slope": 0.0, "t0": 0.0, "t1": math.inf},
    "square": {"offset": 0.0, "amplitude": 0.0, "period_s": 1.0, "t0": 0.0},
    "sine": {"offset": 0.0, "amplitude": 0.0, "frequency_hz": 0.1, "t0": 0.0},
    "staircase": {"levels": [0.0], "dwell_s": 1.0, "up_down": False, "t0": 0.0},
    "prbs": {"offset": 0.0, "amplitude": 0.0, "bit_s": 0.1, "seed": 1, "t0": 0.0},
}
_TIMES = {"t0", "t1", "period_s", "dwell_s", "bit_s"}


class ProfileError(ValueError):
    """A profile definition is invalid; the message names the field."""


@dataclass(frozen=True)
class Profile:
    """A time function defined by a shape and its fields; call :meth:`value`."""

    shape: str
    fields: Mapping[str, Any] = field(default_factory=dict)

    def value(self, t: float) -> float:
        """The profile's value at time t (s)."""
        f = self.fields
        t0 = f["t0"]
        if self.shape == "step":
            return f["final"] if t >= t0 - 1e-9 else f["initial"]
        if self.shape == "ramp":
            return f["initial"] + f["slope"] * (min(max(t, t0), f["t1"]) - t0)
        if t < t0 - 1e-9:
            return f.get("offset", f["levels"][0] if self.shape == "staircase" else 0.0)
        tau = t - t0
        if self.shape == "square":
            phase = (tau % f["period_s"]) / f["period_s"]
            return f["offset"] + (f["amplitude"] if phase < 0.5 else -f["amplitude"])
        if self.shape == "sine":
            return f["offset"] + f["amplitude"] * math.sin(2 * math.pi * f["frequency_hz"] * tau)
        if self.shape == "staircase":
            levels = list(f["levels"]) + (list(f["levels"][-2::-1]) if f["up_down"] else [])
            return levels[min(int(tau // f["dwell_s"] + 1e-9), len(levels) - 1)]
        bits = _prbs_bits(int(f["seed"]))
        k = int(tau // f["bit_s"] + 1e-9) % len(bits)
        return f["offset"] + (f["amplitude"] if bits[k] else -f["amplitude"])

    @property
    def duration_s(self) -> float:
        """Time after which the profile no longer changes (inf for periodic shapes)."""
        f = self.fields
        if self.shape == "step":
            return f["t0"]
        if self.shape == "ramp":
            return f["t1"]
        if self.shape == "staircase":
            n = len(f["levels"]) * (2 if f["up_down"] else 1) - (1 if f["up_down"] else 0)
            return f["t0"] + n * f["dwell_s"]
        return math.inf


def _prbs_bits(seed: int) -> list[int]:
    """One period (511 bits) of the 9-bit maximal-length LFSR x^9 + x^5 + 1."""
    state = (seed % 511) or 1
    out = []
    for _ in range(511):
        bit = ((state >> 8) ^ (state >> 4)) & 1
        out.append(state & 1)
        state = ((state << 1) | bit) & 0x1FF
    return out


def profile_from_mapping(spec: Mapping[str, Any], *, where: str = "profile") -> Profile:
    """Build and validate one profile; errors name ``where`` and the field."""
    if not isinstance(spec, Mapping):
        raise ProfileError(f"{where}: expected a mapping with 'shape', got {spec!r}")
    shape = spec.get("shape")
    if shape not in _FIELDS:
        raise ProfileError(f"{where}.shape: unknown shape {shape!r}; use one of {', '.join(_FIELDS)}")
    values = dict(_FIELDS[shape])
    for key, v in spec.items():
        if key == "shape":
            continue
        if key not in values:
            raise ProfileError(f"{where}.{key}: not a field of shape {shape!r} (fields: {', '.join(values)})")
        values[key] = v
    for key, v in values.items():
        if key == "levels":
            if not isinstance(v, (list, tuple)) or not v or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
                raise ProfileError(f"{where}.levels: must be a non-empty list of finite numbers, got {v!r}")
            continue
        if key == "up_down":
            if not isinstance(v, bool):
                raise ProfileError(f"{where}.up_down: must be true or false, got {v!r}")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
            raise ProfileError(f"{where}.{key}: must be a number, got {v!r}")
        if key in _TIMES and v < 0:
            raise ProfileError(f"{where}.{key}: a duration or time must be >= 0 s, got {v!r}")
        if key in ("period_s", "dwell_s", "bit_s") and v == 0:
            raise ProfileError(f"{where}.{key}: must be > 0 s")
    if shape == "ramp" and values["t1"] < values["t0"]:
        raise ProfileError(f"{where}.t1: must be >= t0, got {values['t1']!r} < {values['t0']!r}")
    return Profile(shape, values)


def profiles_from_mapping(spec: Mapping[str, Any], *, source: str = "profiles") -> dict[str, Profile]:
    """Profiles per axis (``pitch``, ``yaw``) or channel (``main``, ``tail``)."""
    out = {}
    for name, p in spec.items():
        if name not in ("pitch", "yaw", "main", "tail"):
            raise ProfileError(f"{source}: unknown axis or channel {name!r}; use pitch, yaw, main or tail")
        out[name] = profile_from_mapping(p, where=f"{source}.{name}")
    return out


def static_characteristic_staircase(dwell_s: float = 30.0, *, t0: float = 0.0) -> Profile:
    """The thesis's staircase 0 -> 5 -> 0 V (card) in 0.5 V steps: -2.5 -> 2.5 -> -2.5 V, model convention."""
    levels = [round(-2.5 + 0.5 * i, 10) for i in range(11)]
    return profile_from_mapping({"shape": "staircase", "levels": levels, "dwell_s": dwell_s, "up_down": True, "t0": t0})
