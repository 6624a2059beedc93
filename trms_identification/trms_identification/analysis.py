"""Analysis of an identified linear model (the thesis's sections 3.4.3 and 3.4.4).

Poles and zeros, the Routh-Hurwitz table, controllable and observable canonical realisations, the
ranks of the controllability, output controllability and observability matrices, open-loop step
metrics, and Bode and root-locus plots as PNG.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from trms_control.metrics import StepMetrics, step_metrics
from trms_sim.figures import save_figure

__all__ = ["StateSpace", "ModelAnalysis", "routh_table", "canonical_forms", "analyse", "plot_bode", "plot_root_locus"]


@dataclass(frozen=True)
class StateSpace:
    """A realisation ``x' = A x + B u, y = C x + D u``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


@dataclass(frozen=True)
class ModelAnalysis:
    """Everything :func:`analyse` finds about one SISO transfer function."""

    poles: np.ndarray
    zeros: np.ndarray
    routh: np.ndarray
    routh_sign_changes: int  # number of right-half-plane poles
    stable: bool
    controllable_form: StateSpace
    observable_form: StateSpace
    controllability_rank: int
    output_controllability_rank: int
    observability_rank: int
    order: int
    step: StepMetrics


def routh_table(den: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """The Routh-Hurwitz array of a polynomial (highest power first); a zero pivot is replaced by eps."""
    a = np.trim_zeros(np.asarray(den, dtype=float), "f")
    n = a.size
    cols = (n + 1) // 2
    table = np.zeros((n, cols))
    table[0, : len(a[0::2])] = a[0::2]
    table[1, : len(a[1::2])] = a[1::2]
    for i in range(2, n):
        pivot = table[i - 1, 0] if table[i - 1, 0] != 0 else eps
        for j in range(cols - 1):
            table[i, j] = (pivot * table[i - 2, j + 1] - table[i - 2, 0] * table[i - 1, j + 1]) / pivot
        if not np.any(table[i]):  # a row of zeros: use the derivative of the auxiliary polynomial
            order = n - i + 1  # power of s of the row above
            aux = table[i - 1] * np.array([order - 2 * k for k in range(cols)], dtype=float)
            table[i] = np.where(np.isfinite(aux), aux, 0.0)
    return table


def canonical_forms(tf: ct.TransferFunction) -> tuple[StateSpace, StateSpace]:
    """Controllable and observable canonical realisations of a proper SISO transfer function."""
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num, den = num / den[0], den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(n + 1 - num.size), num])
    d = num[0]
    b = num[1:] - d * den[1:]  # strictly proper part, highest power first
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = b.reshape(1, n)
    D = np.array([[d]])
    controllable = StateSpace(A, B, C, D)
    observable = StateSpace(A.T.copy(), C.T.copy(), B.T.copy(), D.copy())
    return controllable, observable


def analyse(tf: ct.TransferFunction, *, step_horizon_s: float = 150.0, dt: float = 0.001) -> ModelAnalysis:
    """Analyse a SISO transfer function (continuous time)."""
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    table = routh_table(den)
    first = table[:, 0]
    changes = int(np.sum(np.diff(np.sign(first[first != 0])) != 0))
    cf, of = canonical_forms(tf)
    n = cf.A.shape[0]
    ctrb = ct.ctrb(cf.A, cf.B)
    obsv = ct.obsv(cf.A, cf.C)
    out_ctrb = np.hstack([cf.C @ ctrb, cf.D])
    t = np.arange(0.0, step_horizon_s + dt / 2, dt)
    resp = ct.step_response(tf, t)
    return ModelAnalysis(
        poles=np.sort_complex(ct.poles(tf)), zeros=np.sort_complex(ct.zeros(tf)), routh=table,
        routh_sign_changes=changes, stable=changes == 0 and bool(np.all(first != 0)),
        controllable_form=cf, observable_form=of,
        controllability_rank=int(np.linalg.matrix_rank(ctrb)), output_controllability_rank=int(np.linalg.matrix_rank(out_ctrb)),
        observability_rank=int(np.linalg.matrix_rank(obsv)), order=n,
        step=step_metrics(resp.time, np.squeeze(resp.outputs), final_value=float(ct.dcgain(tf))),
    )


def plot_bode(tf: ct.TransferFunction, path: Path, title: str = "Bode plot") -> Path:
    """Bode magnitude (dB) and phase (deg) against frequency (rad/s), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(-2, 2, 500)
    mag, phase, w = ct.frequency_response(tf, w)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.semilogx(w, 20 * np.log10(np.squeeze(mag)))
    a1.set_ylabel("magnitude [dB]")
    a2.semilogx(w, np.degrees(np.unwrap(np.squeeze(phase))))
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [rad/s]")
    return save_figure(fig, (a1, a2), title, path)


def plot_root_locus(tf: ct.TransferFunction, path: Path, title: str = "Root locus") -> Path:
    """Root locus of ``tf`` under proportional feedback (real and imaginary axes in 1/s), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gains = np.concatenate([[0.0], np.logspace(-4, 1, 400)])
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    num = np.concatenate([np.zeros(den.size - num.size), num])
    roots = np.array([np.sort_complex(np.roots(den + k * num)) for k in gains])
    fig, ax = plt.subplots(figsize=(7, 6))
    for i in range(roots.shape[1]):
        ax.plot(roots[:, i].real, roots[:, i].imag, ".", markersize=2)
    ax.plot(roots[0].real, roots[0].imag, "kx", label="open-loop poles")
    ax.set_xlabel("real [1/s]")
    ax.set_ylabel("imaginary [1/s]")
    ax.legend(loc="best")
    return save_figure(fig, (ax,), title, path)
