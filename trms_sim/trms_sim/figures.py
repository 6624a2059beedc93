"""The thesis's open-loop figures of the nonlinear model (section 2, Figures 2.3 to 2.8) as PNG plots.

``trms thesis figures --out DIR`` writes one PNG per figure. The runs themselves come from
:func:`figure_runs`, which the tests use to check the shapes the thesis describes: pitch
oscillates and settles, yaw grows without bound, the tail rotor does not move pitch.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .integrate import Trajectory, simulate
from .params import ModelParams, default_params

__all__ = ["FigureRun", "STEP_TIME_S", "step_input", "figure_runs", "plot_figures", "save_figure", "main"]

STEP_TIME_S = 1.0  # s, when the step is applied
DT = 0.01  # s


@dataclass(frozen=True)
class FigureRun:
    """One curve of a figure: its label, the voltages before and after the step, the response."""

    label: str
    u_before: tuple[float, float]
    u_after: tuple[float, float]
    trajectory: Trajectory


def step_input(u_before: tuple[float, float], u_after: tuple[float, float], duration_s: float, dt: float = DT) -> np.ndarray:
    """Voltage samples (N, 2), V: ``u_before`` until :data:`STEP_TIME_S`, ``u_after`` from then on."""
    t = dt * np.arange(round(duration_s / dt))
    return np.where((t >= STEP_TIME_S)[:, None], np.array(u_after), np.array(u_before))


def _run(label: str, before, after, duration_s: float, params: ModelParams, x0=None) -> FigureRun:
    u = step_input(before, after, duration_s)
    return FigureRun(label, tuple(before), tuple(after), simulate(u, DT, params=params, x0=x0))


def _steady_state(u: tuple[float, float], params: ModelParams) -> list[float]:
    """Rotor and filter states at rest under constant voltages (beam at rest at 0 rad)."""
    tau1 = params.k1 * u[0] / params.T10
    tau2 = params.k2 * u[1] / params.T20
    return [0.0, 0.0, 0.0, 0.0, tau1, tau2, tau1]


def figure_runs(params: ModelParams | None = None, duration_s: float = 60.0) -> dict[str, tuple[str, list[FigureRun]]]:
    """Every run of Figures 2.3-2.8: ``{figure: (title, runs)}``."""
    p = params or default_params()
    one = (1.0, 1.0)
    return {
        "fig2_3": ("Fig. 2.3: both rotors stepped from 1 V to 0 V", [
            _run("u1, u2: 1 -> 0 V", one, (0.0, 0.0), duration_s, p, _steady_state(one, p))]),
        "fig2_4": ("Fig. 2.4: main rotor 0 -> 1 V, tail rotor 0 V", [
            _run("u1: 0 -> 1 V, u2 = 0", (0.0, 0.0), (1.0, 0.0), duration_s, p)]),
        "fig2_5": ("Fig. 2.5: tail rotor 0 -> 1 V, main rotor 0 V", [
            _run("u2: 0 -> 1 V, u1 = 0", (0.0, 0.0), (0.0, 1.0), duration_s, p)]),
        "fig2_6": ("Fig. 2.6: tail rotor 1 -> 0 V, main rotor 0 V (no yaw stopper in the nominal model)", [
            _run("u2: 1 -> 0 V, u1 = 0", (0.0, 1.0), (0.0, 0.0), duration_s, p, _steady_state((0.0, 1.0), p))]),
        "fig2_7_2_8": ("Figs. 2.7 and 2.8: main rotor stepped to 1, 1.5 and 2 V, tail 0 V", [
            _run(f"u1 = {v:g} V", (0.0, 0.0), (v, 0.0), duration_s, p) for v in (1.0, 1.5, 2.0)]),
    }


def save_figure(fig, axes, title: str, path: Path) -> Path:
    """Grid every axis, title the figure, write it as PNG (100 dpi) and close it."""
    import matplotlib.pyplot as plt

    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_figures(out_dir: Path, params: ModelParams | None = None, duration_s: float = 60.0) -> list[Path]:
    """Write one PNG per figure (pitch and yaw against time) into ``out_dir``; return the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, (title, runs) in figure_runs(params, duration_s).items():
        fig, (ax_p, ax_y) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for run in runs:
            ax_p.plot(run.trajectory.t, run.trajectory.pitch, label=run.label)
            ax_y.plot(run.trajectory.t, run.trajectory.yaw, label=run.label)
        ax_p.set_ylabel("pitch [rad]")
        ax_y.set_ylabel("yaw [rad]")
        ax_y.set_xlabel("time [s]")
        for ax in (ax_p, ax_y):
            ax.legend(loc="best")
        paths.append(save_figure(fig, (ax_p, ax_y), title, out_dir / f"{key}.png"))
    return paths


def main(argv: list[str] | None = None, prog: str = "trms thesis figures") -> int:
    """Entry point of ``trms thesis figures``."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("figures"), help="output folder for the PNG files")
    ap.add_argument("--duration", type=float, default=60.0, help="length of each run, s")
    ap.add_argument("--params", type=Path, default=None, help="model parameter file (default: Feedback 33-220)")
    args = ap.parse_args(argv)
    from .params import load_params

    for path in plot_figures(args.out, load_params(args.params), args.duration):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
