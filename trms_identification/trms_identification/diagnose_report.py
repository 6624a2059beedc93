"""The diagnosis report's former module: now :mod:`trms_identification.diagnosis.report` and
:mod:`trms_identification.diagnosis.cli` (kept for scripts written against it for one release)."""

from trms_identification.diagnosis.cli import main
from trms_identification.diagnosis.report import check_inputs, report_dict, write_report

__all__ = ["check_inputs", "report_dict", "write_report", "main"]
