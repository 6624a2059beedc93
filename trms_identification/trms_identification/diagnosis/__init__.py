"""Discrepancy diagnosis: where the nominal model departs from measured data, which cause explains it
(an effect of the vocabulary, a wrong parameter group), with what parameters, and how much better the
extended model predicts. docs/diagnosis.md describes the method and how to read a report.

The package, by concept: :mod:`.windows` (the windowed simulation of a record), :mod:`.statistics`
(noise, the paired test over windows, covariance, change points), :mod:`.candidates` (what can be
named), :mod:`.fitting` (grids and least squares), :mod:`.model` (the model under selection),
:mod:`.selection` (forward selection, elimination, replacement, the final refit), :mod:`.findings`,
:mod:`.core` (:func:`diagnose`), :mod:`.calibration`, :mod:`.report` and :mod:`.cli`.
"""

from .calibration import CALIBRATED, calibrate, pure_simulation_rms
from .candidates import PARAMETER_GROUPS, Candidate, ParameterGroup, candidates, parameter_groups
from .core import Diagnosis, Verdict, diagnose
from .findings import Finding
from .statistics import change_point, noise_level
from .windows import OUTPUTS

__all__ = ["Candidate", "ParameterGroup", "PARAMETER_GROUPS", "Finding", "Diagnosis", "Verdict", "CALIBRATED", "OUTPUTS",
           "calibrate", "candidates", "parameter_groups", "diagnose", "noise_level", "pure_simulation_rms", "change_point"]
