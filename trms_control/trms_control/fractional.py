"""Fractional operators s^alpha: Oustaloup and refined Oustaloup approximations, their discretisation,
a short-memory Grunwald-Letnikov operator, and the approximation's error against (j w)^alpha.

FOMCON's conventions: band [wb, wh] = [1e-3, 1e3] rad/s, order N = 5 (2N+1 zero/pole pairs),
refined method with b = 10, d = 9. A discretised filter runs sample by sample in plain Python
(first-order sections, plus one biquad for the refined method), cheap enough for a controller
update at 100 Hz.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Approximation",
    "oustaloup",
    "DiscreteFilter",
    "discretize",
    "GrunwaldLetnikov",
    "FrequencyError",
    "frequency_error",
]


@dataclass(frozen=True)
class Approximation:
    """A continuous rational approximation of s^alpha: ``gain * prod(s - zeros) / prod(s - poles)``."""

    alpha: float
    wb: float  # rad/s
    wh: float  # rad/s
    order: int
    method: str  # "oustaloup" or "refined"
    zeros: tuple[float, ...]
    poles: tuple[float, ...]
    gain: float

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Complex frequency response at w (rad/s)."""
        s = 1j * np.asarray(w, dtype=float)
        num = np.prod([s - z for z in self.zeros], axis=0) if self.zeros else 1.0
        den = np.prod([s - p for p in self.poles], axis=0) if self.poles else 1.0
        return self.gain * num / den

    def to_tf(self):
        """The approximation as a python-control TransferFunction."""
        import control as ct

        return ct.zpk(list(self.zeros), list(self.poles), self.gain)


def _check_band(wb: float, wh: float, order: int) -> None:
    if not (math.isfinite(wb) and math.isfinite(wh) and 0 < wb < wh):
        raise ValueError(f"the approximation band needs 0 < wb < wh (rad/s), got wb={wb!r}, wh={wh!r}")
    if int(order) != order or order < 1:
        raise ValueError(f"the approximation order N must be a positive integer, got {order!r}")


def oustaloup(alpha: float, wb: float = 1e-3, wh: float = 1e3, order: int = 5, *, refined: bool = False,
              b: float = 10.0, d: float = 9.0) -> Approximation:
    """Oustaloup's recursive approximation of s^alpha on [wb, wh] rad/s with 2N+1 zero/pole pairs.

    ``alpha`` must lie in (-1, 1) (split larger orders into an integer power times the rest);
    ``refined=True`` applies the refined method (Xue, Chen; FOMCON's ``new_fod`` placement, gain
    normalised at the band centre), for 0 < alpha < 1.

    Examples
    --------
    >>> a = oustaloup(0.5)
    >>> round(abs(complex(a.freqresp([1.0])[0])), 4)  # |(j 1)^0.5| = 1
    1.0
    """
    _check_band(wb, wh, order)
    if not (math.isfinite(alpha) and -1.0 < alpha < 1.0):
        raise ValueError(f"alpha must lie in (-1, 1) for an Oustaloup filter, got {alpha!r}")
    if alpha == 0.0:
        return Approximation(0.0, wb, wh, order, "oustaloup", (), (), 1.0)
    n = int(order)
    k = np.arange(-n, n + 1)
    mu = wh / wb
    zeros = -wb * mu ** ((k + n + 0.5 - 0.5 * alpha) / (2 * n + 1))
    poles = -wb * mu ** ((k + n + 0.5 + 0.5 * alpha) / (2 * n + 1))
    if not refined:
        return Approximation(alpha, wb, wh, n, "oustaloup", tuple(zeros), tuple(poles), wh**alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"the refined Oustaloup method needs 0 < alpha < 1, got {alpha!r}")
    # FOMCON's new_fod: w_k = (b wh/d)^((alpha+2k)/(2N+1)), w'_k = (d wb/b)^((alpha-2k)/(2N+1)),
    # times (d s^2 + b wh s) / (d (1 - alpha) s^2 + b wh s + d alpha). Its printed gain (d wh/b)^alpha
    # leaves a constant magnitude error ((d/b)^(2 alpha): 0.9 dB at alpha = 0.5); the gain here is
    # instead set so that the magnitude is exact at the band's centre sqrt(wb wh).
    poles = -((b * wh / d) ** ((alpha + 2 * k) / (2 * n + 1)))
    zeros = -((d * wb / b) ** ((alpha - 2 * k) / (2 * n + 1)))
    all_zeros = tuple(np.concatenate([zeros, np.real(np.roots([d, b * wh, 0.0]))]))
    all_poles = tuple(np.concatenate([poles, np.real(np.roots([d * (1.0 - alpha), b * wh, d * alpha]))]))
    unit = Approximation(alpha, wb, wh, n, "refined", all_zeros, all_poles, 1.0)
    wc = math.sqrt(wb * wh)
    gain = wc**alpha / abs(complex(unit.freqresp(np.array([wc]))[0]))
    return Approximation(alpha, wb, wh, n, "refined", all_zeros, all_poles, gain)


class DiscreteFilter:
    """A discrete-time filter as a cascade of sections, run one sample at a time.

    Each section is ``(b0, b1, b2, a1, a2)`` of ``(b0 + b1 q^-1 + b2 q^-2) / (1 + a1 q^-1 + a2 q^-2)``
    in transposed direct form II.
    """

    def __init__(self, sections: list[tuple[float, float, float, float, float]], gain: float, dt: float) -> None:
        self.sections = [tuple(float(v) for v in s) for s in sections]
        self.gain = float(gain)
        self.dt = float(dt)
        self._state = [[0.0, 0.0] for _ in self.sections]

    @property
    def dc_gain(self) -> float:
        """Gain at z = 1 (steady state for a constant input)."""
        g = self.gain
        for b0, b1, b2, a1, a2 in self.sections:
            g *= (b0 + b1 + b2) / (1.0 + a1 + a2)
        return g

    def reset(self, x: float = 0.0) -> None:
        """Set the state to the steady state of a constant input x."""
        u = self.gain * x
        for i, (b0, b1, b2, a1, a2) in enumerate(self.sections):
            y = u * (b0 + b1 + b2) / (1.0 + a1 + a2)
            self._state[i] = [b1 * u - a1 * y + b2 * u - a2 * y, b2 * u - a2 * y]
            u = y

    def step(self, x: float) -> float:
        """Filter one sample."""
        u = self.gain * x
        for st, (b0, b1, b2, a1, a2) in zip(self._state, self.sections):
            y = b0 * u + st[0]
            st[0] = b1 * u - a1 * y + st[1]
            st[1] = b2 * u - a2 * y
            u = y
        return u

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Complex frequency response at w (rad/s), z = exp(j w dt)."""
        zi = np.exp(-1j * np.asarray(w, dtype=float) * self.dt)
        h = np.full(zi.shape, self.gain, dtype=complex)
        for b0, b1, b2, a1, a2 in self.sections:
            h *= (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)
        return h


def discretize(approx: Approximation, dt: float) -> DiscreteFilter:
    """Tustin (bilinear) discretisation at sample time dt (s), one section per real zero/pole pair.

    Tustin keeps the filter stable for any band; at Ts = 0.01 s it gives about 0.3 degrees of phase
    error over 0.1-10 rad/s for the FOMCON defaults (poles above pi/dt are folded, not lost).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample time must be a positive number of seconds, got {dt!r}")
    c = 2.0 / dt
    zeros = sorted(approx.zeros)
    poles = sorted(approx.poles)
    gain = approx.gain
    sections = []
    for i in range(max(len(zeros), len(poles))):
        z = zeros[i] if i < len(zeros) else None
        p = poles[i] if i < len(poles) else None
        # (s - z) -> c (1 - q^-1)/(1 + q^-1) - z  ->  ((c - z) - (c + z) q^-1) / (1 + q^-1)
        nb = (c - z, -(c + z)) if z is not None else (1.0, 1.0)
        da = (c - p, -(c + p)) if p is not None else (1.0, 1.0)
        sections.append((nb[0] / da[0], nb[1] / da[0], 0.0, da[1] / da[0], 0.0))
    return DiscreteFilter(sections, gain, dt)


class GrunwaldLetnikov:
    """Short-memory Grunwald-Letnikov operator: D^alpha x ~ dt^-alpha * sum_j w_j x[k-j], j < memory.

    Works for derivatives (alpha > 0); for integrals (alpha < 0) a truncated memory loses the
    infinite DC gain, which is why controllers build s^-lambda as (1/s) s^(1-lambda).
    """

    def __init__(self, alpha: float, dt: float, memory: int = 1000) -> None:
        if not (math.isfinite(alpha) and math.isfinite(dt) and dt > 0 and memory >= 1):
            raise ValueError(f"need a finite alpha, dt > 0 s and memory >= 1 samples, got {alpha!r}, {dt!r}, {memory!r}")
        w = np.empty(int(memory))
        w[0] = 1.0
        for j in range(1, int(memory)):
            w[j] = w[j - 1] * (1.0 - (alpha + 1.0) / j)
        self.alpha, self.dt = float(alpha), float(dt)
        self.weights = w * dt ** (-alpha)
        self._buf: deque[float] = deque(maxlen=int(memory))

    def reset(self) -> None:
        """Forget the memory."""
        self._buf.clear()

    def step(self, x: float) -> float:
        """Apply the operator to the newest sample x."""
        self._buf.appendleft(float(x))
        n = len(self._buf)
        return float(np.dot(self.weights[:n], np.fromiter(self._buf, float, n)))

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Complex frequency response at w (rad/s)."""
        zi = np.exp(-1j * np.outer(np.asarray(w, dtype=float), np.arange(self.weights.size)) * self.dt)
        return zi @ self.weights


@dataclass(frozen=True)
class FrequencyError:
    """How far an approximation is from (j w)^alpha over a frequency range."""

    w_min: float
    w_max: float
    max_magnitude_error_db: float
    max_phase_error_deg: float

    def as_dict(self) -> dict[str, float]:
        return {"w_min_rad_s": self.w_min, "w_max_rad_s": self.w_max,
                "max_magnitude_error_db": self.max_magnitude_error_db, "max_phase_error_deg": self.max_phase_error_deg}


def frequency_error(op, alpha: float, w_min: float, w_max: float, points: int = 400) -> FrequencyError:
    """Largest magnitude (dB) and phase (degrees) error of ``op.freqresp`` against (j w)^alpha on [w_min, w_max]."""
    w = np.logspace(math.log10(w_min), math.log10(w_max), points)
    h = op.freqresp(w)
    mag_err = 20 * np.log10(np.abs(h)) - 20 * alpha * np.log10(w)
    phase_err = np.degrees(np.unwrap(np.angle(h))) - 90.0 * alpha
    phase_err = (phase_err + 180.0) % 360.0 - 180.0
    return FrequencyError(float(w_min), float(w_max), float(np.max(np.abs(mag_err))), float(np.max(np.abs(phase_err))))
