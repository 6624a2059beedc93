"""Model parameters of the TRMS: the nominal set, YAML files, and their validation.

A parameter file is YAML with the keys ``name`` (optional), ``base`` (optional),
``parameters``, ``effects`` (optional) and ``terms`` (optional). Without ``base`` the file must
give every parameter; with ``base: feedback_33_220`` it starts from the built-in Feedback 33-220
set and replaces only what it names. ``effects`` maps effect names to their parameters (the
effects are defined in :mod:`trms_sim.effects`); ``terms`` maps an equation (``pitch``, ``yaw``) to
library functions and their coefficients in N m (:mod:`trms_sim.terms`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from .effects import validate_effects
from .errors import ParameterFileError
from .terms import validate_terms

__all__ = [
    "ModelParams",
    "ModelConfig",
    "PARAMETER_UNITS",
    "DEFAULT_PARAMS_NAME",
    "default_params_path",
    "default_params",
    "load_config",
    "load_params",
    "params_from_mapping",
    "dump_config",
]

DEFAULT_PARAMS_NAME = "feedback_33_220"

#: Unit of each parameter, as written in parameter files and reports.
PARAMETER_UNITS: dict[str, str] = {
    "I1": "kg m^2", "I2": "kg m^2",
    "a1": "N m", "b1": "N m", "a2": "N m", "b2": "N m",
    "Mg": "N m", "Kgy": "s/rad",
    "B1psi": "N m s/rad", "B2psi": "N m", "B1phi": "N m s/rad", "B2phi": "N m",
    "k1": "1/V", "k2": "1/V",
    "T11": "s", "T10": "-", "T21": "s", "T20": "-",
    "Tp": "s", "T0": "s", "kc": "N m",
}

# Parameters that may be zero (a term switched off); all others must be strictly positive,
# except kc whose sign is the direction of the main rotor's reaction on yaw.
_MAY_BE_ZERO = frozenset({"a1", "a2", "Kgy", "B2psi", "B2phi", "T0"})
_ANY_SIGN = frozenset({"kc"})
_TOP_LEVEL_KEYS = frozenset({"name", "description", "base", "parameters", "effects", "terms"})


@dataclass(frozen=True)
class ModelParams:
    """Physical parameters of the nominal TRMS model (shared/spec/trms-model.md, Table 1.2).

    Units are in :data:`PARAMETER_UNITS`. Construction validates every value and raises
    :class:`~trms_sim.errors.ParameterFileError` naming the field.
    """

    I1: float
    I2: float
    a1: float
    b1: float
    a2: float
    b2: float
    Mg: float
    Kgy: float
    B1psi: float
    B2psi: float
    B1phi: float
    B2phi: float
    k1: float
    k2: float
    T11: float
    T10: float
    T21: float
    T20: float
    Tp: float
    T0: float
    kc: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            problem = _check_value(f.name, value)
            if problem:
                raise ParameterFileError(f"parameter {f.name!r}: {problem}")
            object.__setattr__(self, f.name, float(value))

    def as_dict(self) -> dict[str, float]:
        """Return the parameters as a plain ``{name: value}`` dict (a new one: the caller may change it)."""
        return dict(self.__dict__)  # the fields are floats (__post_init__): no deep copy needed

    def replace(self, **changes: float) -> ModelParams:
        """Return a copy with some parameters changed (validated)."""
        unknown = set(changes) - set(PARAMETER_UNITS)
        if unknown:
            raise ParameterFileError(_unknown_message(sorted(unknown)[0], "parameter"))
        return replace(self, **changes)


@dataclass(frozen=True)
class ModelConfig:
    """A parameter file's content: the physical parameters, the configured effects and missing terms."""

    params: ModelParams
    effects: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    terms: Mapping[str, Mapping[str, float]] = field(default_factory=dict)  # equation -> {library function: N m}
    name: str = ""
    source: str = ""


def _check_value(name: str, value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, got {value!r}"
    if not math.isfinite(value):
        return f"must be finite, got {value!r}"
    if name in _ANY_SIGN:
        return ""
    if name in _MAY_BE_ZERO:
        return "" if value >= 0 else f"must be >= 0 ({PARAMETER_UNITS[name]}), got {value!r}"
    return "" if value > 0 else f"must be > 0 ({PARAMETER_UNITS[name]}), got {value!r}"


def _unknown_message(key: str, what: str) -> str:
    pool = PARAMETER_UNITS if what == "parameter" else _TOP_LEVEL_KEYS
    close = difflib.get_close_matches(key, list(pool), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {what} {key!r}{hint}"


def default_params_path() -> Path:
    """Path of the built-in Feedback 33-220 parameter file."""
    return Path(str(resources.files("trms_sim") / "data" / f"{DEFAULT_PARAMS_NAME}.yaml"))


def params_from_mapping(values: Mapping[str, Any], *, source: str = "<mapping>") -> ModelParams:
    """Build :class:`ModelParams` from a complete mapping; errors name ``source`` and the field."""
    for key in values:
        if key not in PARAMETER_UNITS:
            raise ParameterFileError(f"{source}: {_unknown_message(str(key), 'parameter')}")
    missing = [k for k in PARAMETER_UNITS if k not in values]
    if missing:
        raise ParameterFileError(f"{source}: missing parameter(s) {', '.join(missing)}")
    try:
        return ModelParams(**{k: values[k] for k in PARAMETER_UNITS})
    except ParameterFileError as exc:
        raise ParameterFileError(f"{source}: {exc}") from None


def load_config(path: str | Path | None = None) -> ModelConfig:
    """Read a parameter file (the built-in Feedback set when ``path`` is None or empty).

    Raises
    ------
    ParameterFileError
        The file cannot be read or parsed, or a key is unknown, missing or invalid; the
        message names the file and the field.
    """
    p = Path(path) if path else default_params_path()
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterFileError(f"{src}: cannot read parameter file ({exc.strerror or exc})") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterFileError(f"{src}: not valid YAML ({exc})") from exc
    if not isinstance(doc, dict):
        raise ParameterFileError(f"{src}: expected a mapping with a 'parameters' key")
    for key in doc:
        if key not in _TOP_LEVEL_KEYS:
            raise ParameterFileError(f"{src}: {_unknown_message(str(key), 'key')}")
    values = doc.get("parameters")
    if not isinstance(values, dict):
        raise ParameterFileError(f"{src}: 'parameters' must be a mapping of name: value")
    base = doc.get("base")
    merged: dict[str, Any] = {}
    if base is not None:
        if base != DEFAULT_PARAMS_NAME:
            raise ParameterFileError(
                f"{src}: unknown base {base!r}; the built-in set is {DEFAULT_PARAMS_NAME!r}"
            )
        merged.update(load_config(None).params.as_dict())
    merged.update(values)
    params = params_from_mapping(merged, source=src)
    effects = doc.get("effects") or {}
    if not isinstance(effects, dict):
        raise ParameterFileError(f"{src}: 'effects' must be a mapping of effect name: parameters")
    terms = doc.get("terms") or {}
    if not isinstance(terms, dict):
        raise ParameterFileError(f"{src}: 'terms' must be a mapping of equation (pitch, yaw): {{library function: N m}}")
    try:
        validate_effects(effects)
        validate_terms(terms)
    except ParameterFileError as exc:
        raise ParameterFileError(f"{src}: {exc}") from None
    return ModelConfig(params=params, effects=effects, terms={str(k): dict(v) for k, v in terms.items()},
                       name=str(doc.get("name", "")), source=src)


def load_params(path: str | Path | None = None) -> ModelParams:
    """Read only the physical parameters of a file (see :func:`load_config`)."""
    return load_config(path).params


def default_params() -> ModelParams:
    """The Feedback 33-220 nominal parameters."""
    return load_params(None)


def dump_config(config: ModelConfig, path: str | Path) -> None:
    """Write a complete parameter file that :func:`load_config` reads back unchanged."""
    doc = {
        "name": config.name or Path(path).stem,
        "parameters": config.params.as_dict(),
        "effects": {k: ([dict(e) for e in v] if isinstance(v, list) else dict(v)) for k, v in config.effects.items()},
    }
    if config.terms:
        doc["terms"] = {eq: {f: float(c) for f, c in coefficients.items()} for eq, coefficients in config.terms.items()}
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
