"""The diagnosis's statistics: the data's noise, the paired test over windows, the window-clustered
covariance of a least-squares fit, intervals, and where a record's error changes within it.

The window, not the sample, is the unit: output-error residuals are correlated within a window, so a
sample-level F-test would be invalid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from .windows import OUTPUTS

__all__ = ["NOISE_FLOOR_RAD", "CHANGE_COST_RATIO", "CHANGE_MIN_WINDOWS", "NOISE_CLIP", "noise_level", "paired_test", "signed_rank_exact",
           "FEW_WINDOWS", "FEW_WINDOWS_FACTOR", "few_windows_vouch", "clustered_covariance", "wald_p", "ci95", "change_point"]

NOISE_FLOOR_RAD = 1e-4
#: The nominal model's error changes at a boundary between windows when every window on one side costs at
#: least this many times more than every window on the other, with this many windows on each side at least
#: (what a diagnosis of that side alone needs: three to estimate, three to validate).
CHANGE_COST_RATIO = 5.0
CHANGE_MIN_WINDOWS = 6
#: The second differences within this many of their own standard deviations count towards the noise
#: (:func:`noise_level`), and at most this many fixed-point steps find it.
NOISE_CLIP = 3.0
NOISE_ITERATIONS = 30
_CLIPPED_VARIANCE = 1.0 - 2.0 * NOISE_CLIP * stats.norm.pdf(NOISE_CLIP) / (2.0 * stats.norm.cdf(NOISE_CLIP) - 1.0)


def noise_level(y: np.ndarray) -> float:
    """Standard deviation (rad) of the measurement noise on y: white noise from the second differences
    (robustly), and at least the encoder's quantisation noise q / sqrt(12) (q: the smallest step seen)
    and :data:`NOISE_FLOOR_RAD` (resampled or filtered records hide their noise).

    The second differences' spread is their root mean square within :data:`NOISE_CLIP` of itself (a
    late sample, a rotor reversal, a yaw stop's impact fall outside), scaled by the normal distribution's
    variance within that clip, found by a fixed-point iteration from their median absolute deviation. The
    median alone is no estimate on an encoder's record: its second differences are whole multiples of
    the encoder's step, so their median is one too, and the noise came out in steps of
    1.4826 q / sqrt(6) (0.93 mrad at 4096 counts a turn), 0.69-1.25 times the noise on the truth plant's
    records (5-95 %); the clipped mean of squares is not quantised (0.99-1.02). It measures the noise as
    the residuals see it: the sensor's noise with the encoder's rounding, sqrt(sigma^2 + q^2 / 12).

    Examples
    --------
    >>> import numpy as np
    >>> y = np.sin(np.linspace(0, 10, 2000)) + np.random.default_rng(0).normal(0, 0.002, 2000)
    >>> round(noise_level(y), 3)
    0.002
    """
    d2 = np.diff(y, 2)
    d = d2 - np.median(d2)
    spread = 1.4826 * float(np.median(np.abs(d)))
    if spread <= 0.0:
        spread = float(np.std(d))
    for _ in range(NOISE_ITERATIONS):
        inside = d[np.abs(d) <= NOISE_CLIP * spread]
        if inside.size == 0:
            break
        new = math.sqrt(float(np.mean(inside * inside)) / _CLIPPED_VARIANCE)
        done = abs(new - spread) <= 1e-9 * spread
        spread = new
        if done:
            break
    white = spread / math.sqrt(6.0)
    steps = np.abs(np.diff(y))
    steps = steps[steps > 1e-12]
    quantum = float(np.min(steps)) if steps.size else 0.0
    return float(max(white, quantum / math.sqrt(12.0), NOISE_FLOOR_RAD))


def paired_test(d: np.ndarray) -> tuple[float, float]:
    """One-sided Wilcoxon signed-rank test over windows that d (model minus candidate cost per window) is > 0.

    Rank-based: a few windows with a large error (a rotor reversal, a yaw stop) do not swamp the
    others, as they would a t-test's variance.
    """
    if not np.any(d != 0):
        return 0.0, 1.0
    d = np.asarray(d, dtype=float)
    nz = d[d != 0]
    if d.size <= 13 and (nz.size < d.size or np.unique(np.abs(nz)).size < nz.size):
        return signed_rank_exact(nz)
    res = stats.wilcoxon(d, alternative="greater", zero_method="wilcox")
    return float(res.statistic), float(res.pvalue)


#: A candidate that changes this many windows or fewer cannot pass the signed-rank test at 0.05 whatever the data
#: (its smallest p over n windows is 2^-n): a yaw stop the beam met in three windows of a record.
FEW_WINDOWS = 4
#: ... there a window counts as changed where its cost moves by at least this many times what the measurement
#: noise alone gives a window, and each such window must improve.
FEW_WINDOWS_FACTOR = 10.0


def few_windows_vouch(d_val: np.ndarray, d_est: np.ndarray, noise_per_window: float) -> bool:
    """The two folds' differences (model minus candidate cost per window: fitted on the estimation windows and
    judged on the validation ones, and the other way round) vouch for a candidate the signed-rank test cannot:
    it changes :data:`FEW_WINDOWS` windows or fewer by :data:`FEW_WINDOWS_FACTOR` times the noise's cost of a
    window or more, at least one in each fold, and improves every one of them, predicted by a fit that did not
    see it; what it changes elsewhere costs less than one such window. Truth-plant seeds 255 and 368: a yaw stop
    met in three and four windows, each 100 to 20000 times the noise's cost better, the test over both folds at
    p = 0.054 and 0.058."""
    big = FEW_WINDOWS_FACTOR * noise_per_window
    d = np.r_[np.asarray(d_val, float), np.asarray(d_est, float)]
    changed = np.abs(d) >= big
    n_val = int(np.count_nonzero(changed[:np.size(d_val)]))
    n = int(np.count_nonzero(changed))
    if not (1 <= n_val < n <= FEW_WINDOWS):
        return False
    return bool(np.all(d[changed] > 0) and d[~changed].sum() > -big)


def signed_rank_exact(nz: np.ndarray) -> tuple[float, float]:
    """The one-sided signed-rank test of the nonzero differences ``nz`` (13 or fewer) with ties: the rank sum
    of the positive ones against all 2^m sign assignments. It is what :func:`scipy.stats.wilcoxon` computes
    there by its permutation test, counted over one array instead of one call per assignment (the same
    p-values: counts over a power of two). The ranks are whole or half numbers, so their sums are exact."""
    ranks = stats.rankdata(np.abs(nz), method="average")
    observed = float(np.sum(ranks[nz > 0]))
    m = nz.size
    signs = (np.arange(2 ** m)[:, None] >> np.arange(m)[None, :]) & 1  # every assignment of signs, as bits
    null = signs @ ranks
    return observed, float(np.count_nonzero(null >= observed)) / 2 ** m


def clustered_covariance(jac: np.ndarray, fun: np.ndarray, n_params: int, n_windows: int) -> np.ndarray:
    """Window-clustered (sandwich) covariance of the first ``n_params`` parameters of a least-squares fit with
    Jacobian ``jac`` and residuals ``fun`` there (every column of ``jac`` counted): residuals are correlated
    within a window (output error), the windows are the independent units."""
    k = jac.shape[1]
    J = jac.reshape(n_windows, -1, k)
    r = fun.reshape(n_windows, -1)
    g = np.einsum("wnk,wn->wk", J, r)
    bread = np.linalg.pinv(jac.T @ jac)
    return (bread @ (g.T @ g) @ bread * n_windows / max(n_windows - k, 1))[:n_params, :n_params]


def wald_p(x: np.ndarray, cov: np.ndarray) -> float:
    """p-value of "all these log factors are 0" (the nominal values) under the covariance."""
    try:
        q = float(x @ np.linalg.solve(cov, x))
    except np.linalg.LinAlgError:
        q = float(x @ np.linalg.pinv(cov) @ x)
    return float(stats.chi2.sf(q, x.size))


def ci95(value: float, log_factor: float, sd: float) -> list[float] | None:
    """The 95 % interval of ``value * exp(log_factor)`` from the standard deviation of the log factor;
    None when the data do not bound it (beyond a factor of 1e4 either way)."""
    half = float(stats.norm.ppf(0.975)) * sd
    if not math.isfinite(half) or half > math.log(1e4):
        return None
    return [value * math.exp(log_factor - half), value * math.exp(log_factor + half)]


def change_point(costs: np.ndarray, t_from: np.ndarray, t_to: np.ndarray, rms_rad: np.ndarray | None = None
                 ) -> dict[str, Any] | None:
    """Where the windows' costs (in time order, from ``t_from`` to ``t_to`` s) jump: the boundary at which every
    window on one side costs at least :data:`CHANGE_COST_RATIO` times more than every one on the other (the
    largest such ratio), or None. A rig changed during its record (a mass put on the beam, a brake applied)
    shows so; a drift grows by degrees, and an effect met in a few windows (a stop, a reversal) is on both
    sides. ``rms_rad`` (windows, outputs) gives each side's RMS range per output."""
    costs = np.asarray(costs, float)
    n, best = costs.size, None
    for k in range(CHANGE_MIN_WINDOWS, n - CHANGE_MIN_WINDOWS + 1):
        before, after = costs[:k], costs[k:]
        up = after.min() / max(before.max(), 1e-300)
        down = before.min() / max(after.max(), 1e-300)
        ratio = max(up, down)
        if ratio >= CHANGE_COST_RATIO and (best is None or ratio > best[0]):
            best = (ratio, k, "rises" if up >= down else "falls")
    if best is None:
        return None
    ratio, k, how = best
    # the change is at the boundary or late inside the last window before it (which it then costs little)
    out: dict[str, Any] = {"at_s": round(float(t_from[k]), 2), "last_window_before_s": [round(float(t_from[k - 1]), 2),
                           round(float(t_to[k - 1]), 2)], "error": how, "cost_ratio": round(float(ratio), 1),
                           "windows_before": k, "windows_after": n - k}
    if rms_rad is not None:
        out["rms_rad"] = {side: {o: [round(float(v), 4) for v in (r[:, i].min(), r[:, i].max())] for i, o in enumerate(OUTPUTS)}
                          for side, r in (("before", rms_rad[:k]), ("after", rms_rad[k:]))}
    return out
