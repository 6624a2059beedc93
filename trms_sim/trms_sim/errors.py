"""Errors of the trms_sim package; each subclasses the matching builtin so callers may catch either."""

from __future__ import annotations

__all__ = ["TrmsSimError", "ParameterFileError", "SimulationInputError"]


class TrmsSimError(Exception):
    """Base class of every error raised by trms_sim."""


class ParameterFileError(TrmsSimError, ValueError):
    """A model parameter file is unreadable, incomplete, misspelt or physically invalid."""


class SimulationInputError(TrmsSimError, ValueError):
    """Inputs or options given to a simulation have the wrong shape or value."""
