"""Reproduce the thesis's IOPID tables (4.2 elevation, 4.4 azimuth) from its gains and models.

Each row's gains close the loop around the identified linear model (eq. 3.1 or 3.2) with an ideal
derivative ``Kd*s`` (as the thesis's figures were computed); the unit step response is measured
with :func:`trms_control.metrics.step_metrics` (10-90 % rise, 2 % settling) and printed beside the
thesis's columns. ``python -m trms_control.thesis_table`` prints the comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import control as ct
import numpy as np
import yaml

from .metrics import StepMetrics, step_metrics

__all__ = ["ThesisRow", "load_rows", "models", "closed_loop_metrics", "compare", "format_table", "main"]

HORIZON_S = 60.0  # s; every row settles within 20 s
DT = 0.001


@dataclass(frozen=True)
class ThesisRow:
    """One printed row: tuner (GA, PSO, NM), criterion (ITSE, ITAE, ISE, IAE), gains and figures."""

    axis: str
    tuner: str
    criterion: str
    kp: float
    ki: float
    kd: float
    overshoot: float
    rise_time: float
    settling_time: float

    @property
    def name(self) -> str:
        return f"{self.tuner}-{self.criterion}"


def _data() -> dict:
    return yaml.safe_load((resources.files("trms_control") / "data" / "thesis_iopid.yaml").read_text())


def load_rows(axis: str) -> list[ThesisRow]:
    """The thesis's rows for ``axis`` ("elevation" or "azimuth")."""
    return [ThesisRow(axis, *row) for row in _data()["rows"][axis]]


def models() -> dict[str, ct.TransferFunction]:
    """The identified linear models: eq. 3.1 (elevation) and eq. 3.2 (azimuth)."""
    return {k: ct.tf(v["num"], v["den"]) for k, v in _data()["models"].items()}


def closed_loop_metrics(plant: ct.TransferFunction, kp: float, ki: float, kd: float) -> StepMetrics:
    """Unit-step metrics of ``C G / (1 + C G)`` with ``C = Kp + Ki/s + Kd s``."""
    s = ct.tf("s")
    loop = ct.feedback((kp + ki / s + kd * s) * plant, 1)
    t = np.arange(0.0, HORIZON_S + DT / 2, DT)
    resp = ct.step_response(loop, t)
    return step_metrics(resp.time, np.squeeze(resp.outputs), setpoint=1.0, final_value=1.0)


def compare(axis: str) -> list[tuple[ThesisRow, StepMetrics]]:
    """Every row of ``axis`` with its computed metrics."""
    plant = models()[axis]
    return [(row, closed_loop_metrics(plant, row.kp, row.ki, row.kd)) for row in load_rows(axis)]


def _pct(computed: float, printed: float) -> float:
    return (computed - printed) / printed * 100.0


def format_table(axis: str, results: list[tuple[ThesisRow, StepMetrics]]) -> str:
    """The thesis's columns beside the computed ones, with the difference of each in percent."""
    head = f"{axis}: row        Mp% thesis  computed   | tr thesis computed  diff%  | ts thesis computed  diff%"
    lines = [head, "-" * len(head)]
    for row, m in results:
        lines.append(
            f"{axis[:4]} {row.name:<10} {row.overshoot:9.3f} {m.overshoot:9.3f}   | "
            f"{row.rise_time:8.4f} {m.rise_time:8.4f} {_pct(m.rise_time, row.rise_time):+6.1f}  | "
            f"{row.settling_time:8.4f} {m.settling_time:8.4f} {_pct(m.settling_time, row.settling_time):+6.1f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None, prog: str = "trms thesis table") -> int:
    """Print both tables."""
    import argparse

    argparse.ArgumentParser(prog=prog, description="The thesis's IOPID Tables 4.2 and 4.4 (elevation, azimuth) beside the "
                            "rise and settling times and overshoot its printed gains give on its identified models.").parse_args(argv)
    for axis in ("elevation", "azimuth"):
        print(format_table(axis, compare(axis)))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
