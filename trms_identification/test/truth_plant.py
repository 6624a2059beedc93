"""An independent truth plant for the diagnosis's tests: the TRMS of the spec written again, apart from
``trms_sim`` and ``trms_control``.

Nothing here imports the project's model, effects, integrators or controllers. The plant has its own
integrator (Dormand-Prince's fifth-order formula at a fixed step of a quarter sample), its own
controller (two PIDs with a filtered derivative on the measurement, clamping and a hover feed-forward)
and its own sensor (an encoder of its own resolution, white noise, now and then a sample that comes late
and repeats the one before, and in some records a rate estimated by the rig from filtered differences).
Each effect has a physical form that differs from the diagnosis's parametrisation:

==================  ============================================================================
effect              here
==================  ============================================================================
dead_zone           a soft knee: the rotor sees ``sign(u) g(|u|)`` with ``g`` a smoothed ramp
thrust_asymmetry    the backward thrust gain blended in by ``tanh`` over small rotor states
backlash            a gear play on the rotor state (after the motor's lag), not on the voltage
input_delay         a transport delay of any length, at the integrator's resolution
yaw_cable           a cable that stiffens: ``-k e - k3 e^3``
yaw_stopper         a contact of stiffness and damping beyond the limit
thrust_drift        a thrust that saturates exponentially (a motor warming up)
sensor_offset       an encoder zero off by an offset
cross_coupling      a factor on the main rotor's reaction torque
==================  ============================================================================

Friction is Coulomb friction smoothed over 1 mrad/s. Parameters can be off (several groups at once)
and can change during the record (a mass put on the beam). The diagnosis sees only the record; the
:class:`Rig` stays with the test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from trms_identification.datasets import Dataset, from_columns

DT = 0.01
SUBSTEPS = 4
U_LIMIT = 2.5

#: The spec's Table 1.2, copied here (not imported): the truth plant's nominal rig.
NOMINAL = {"I1": 6.8e-2, "I2": 2e-2, "a1": 0.0135, "b1": 0.0924, "a2": 0.02, "b2": 0.09, "Mg": 0.32, "Kgy": 0.05,
           "B1psi": 6e-3, "B2psi": 1e-3, "B1phi": 1e-1, "B2phi": 1e-2, "k1": 1.1, "k2": 0.8, "T11": 1.1, "T10": 1.0,
           "T21": 1.0, "T20": 1.0, "Tp": 2.0, "T0": 3.5, "kc": -0.2}
PARAMS = tuple(NOMINAL)
NOMINAL_A1, NOMINAL_B1, NOMINAL_MG, NOMINAL_T10, NOMINAL_K1 = (NOMINAL[k] for k in ("a1", "b1", "Mg", "T10", "k1"))

#: Parameter groups a rig may have wrong (the spec's names), with the channel a diagnosis names them on.
GROUPS = {"gravity": ("pitch", ("Mg",)), "pitch_inertia": ("pitch", ("I1",)), "pitch_friction": ("pitch", ("B1psi", "B2psi")),
          "yaw_inertia": ("yaw", ("I2",)), "yaw_friction": ("yaw", ("B1phi", "B2phi")), "main_lag": ("main", ("T11",)),
          "tail_lag": ("tail", ("T21",)), "main_thrust": ("main", ("a1", "b1")), "tail_thrust": ("tail", ("a2", "b2"))}

# The effect table: one row of floats the compiled plant reads (index -> meaning).
(E_DZ_TH1, E_DZ_TH2, E_DZ_KNEE, E_ASYM1, E_ASYM2, E_PLAY1, E_PLAY2, E_DELAY1, E_DELAY2, E_CABLE_K, E_CABLE_K3, E_CABLE_REST,
 E_STOP_LIM, E_STOP_K, E_STOP_D, E_DRIFT1, E_DRIFT2, E_DRIFT_TAU, E_OFF_PITCH, E_OFF_YAW, E_CROSS, E_CHANGE_AT) = range(22)
E_TERMS = 22  # three slots of (function code, equation 0 pitch / 1 yaw, coefficient N m)
N_EFFECT = E_TERMS + 9
#: Extra torques the truth plant knows, by its own code: the library's functions a test hides as missing terms, and
#: one that no library function has (a yaw torque in sin(3 phi)).
TORQUES = {"1": 1, "dphi^2*sin(psi)*cos(psi)": 2, "tau2": 3, "dphi*abs(dphi)": 4, "dpsi*abs(dpsi)": 5, "sin(psi)": 6,
           "sin(3*phi)": 7, "tau1*abs(tau1)": 8, "cos(phi)": 9}


def neutral_effects() -> np.ndarray:
    """The effect row of a rig without effects."""
    e = np.zeros(N_EFFECT)
    e[[E_ASYM1, E_ASYM2, E_CROSS]] = 1.0
    e[E_STOP_LIM] = np.inf
    e[E_DRIFT_TAU] = 1.0
    e[E_CHANGE_AT] = np.inf
    return e


@dataclass
class TruthEffect:
    """One effect of a rig, in its physical form (``values``), with the vocabulary name and channel a right
    diagnosis gives it and the value of the diagnosis's parameter it corresponds to (``expected``)."""

    name: str
    channel: str
    values: dict[str, float]
    expected: dict[str, float] = field(default_factory=dict)


@dataclass
class Rig:
    """The truth of one record: parameter factors, effects, and a change during the record."""

    factors: dict[str, float] = field(default_factory=dict)  # spec parameter -> factor on the nominal value
    effects: list[TruthEffect] = field(default_factory=list)
    change_at_s: float | None = None  # from then on the factors of ``change`` apply on top
    change: dict[str, float] = field(default_factory=dict)

    @property
    def groups(self) -> list[str]:
        return [g for g, (_ch, names) in GROUPS.items() if any(n in self.factors for n in names)]

    def keys(self) -> set[tuple[str, str]]:
        """What a right diagnosis names: each effect with its channel, a missing term as ``term`` with its equation
        and function (``pitch:tau2``), and ``parameter`` on the channel of each wrong group (a torque outside the
        library: nothing, see :func:`judge`)."""
        out = {(e.name, e.channel) for e in self.effects if e.name != "outside_torque"}
        out |= {("parameter", GROUPS[g][0]) for g in self.groups}
        return out


@dataclass
class Experiment:
    """How the record is taken: open loop (held random voltages) or closed loop (set-point steps), its
    length, the sensor and the seed of every random draw of the run."""

    excitation: str
    duration_s: float
    noise_rad: float
    seed: int
    quantum_rad: float = 2 * math.pi / 4096
    late_probability: float = 0.003
    rates: bool = True


def _row(values: dict[str, float]) -> np.ndarray:
    return np.array([values[k] for k in PARAMS], float)


# ------------------------------------------------------------------------------------------ compiled plant
# parameter row indices
(P_I1, P_I2, P_A1, P_B1, P_A2, P_B2, P_MG, P_KGY, P_B1PSI, P_B2PSI, P_B1PHI, P_B2PHI, P_K1, P_K2, P_T11, P_T10, P_T21, P_T20,
 P_TP, P_T0, P_KC) = range(21)
FRICTION_SMOOTH = 1e-3  # rad/s


@numba.njit(cache=True)
def _knee(a, th, knee):  # pragma: no cover - compiled; a smoothed ramp max(a - th, 0) with g(0) = 0
    if th <= 0.0:
        return a
    c0 = 0.5 * (-th + math.sqrt(th * th + knee * knee))
    return 0.5 * ((a - th) + math.sqrt((a - th) * (a - th) + knee * knee)) - c0


@numba.njit(cache=True)
def _input(U, t, dt, delay, col, th, knee):  # pragma: no cover - compiled; the voltage the rotor sees at time t
    j = math.floor((t - delay) / dt + 1e-9)
    if j < 0:
        j = 0
    if j > U.shape[0] - 1:
        j = U.shape[0] - 1
    u = U[j, col]
    if u > U_LIMIT:
        u = U_LIMIT
    elif u < -U_LIMIT:
        u = -U_LIMIT
    a = _knee(abs(u), th, knee)
    return a if u >= 0.0 else -a


@numba.njit(cache=True)
def _rhs(x, pl1, pl2, t, U, dt, P, E, out):  # pragma: no cover - compiled; the plant's derivatives
    psi, dpsi, phi, dphi, m1, m2, xr = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    u1 = _input(U, t, dt, E[E_DELAY1], 0, E[E_DZ_TH1], E[E_DZ_KNEE])
    u2 = _input(U, t, dt, E[E_DELAY2], 1, E[E_DZ_TH2], E[E_DZ_KNEE])
    r1 = pl1 if E[E_PLAY1] > 0.0 else m1  # the propeller's state: behind a gear play, or the motor's own
    r2 = pl2 if E[E_PLAY2] > 0.0 else m2
    f1 = P[P_A1] * r1 * abs(r1) + P[P_B1] * r1
    f2 = P[P_A2] * r2 * abs(r2) + P[P_B2] * r2
    f1 *= 1.0 + (E[E_ASYM1] - 1.0) * 0.5 * (1.0 - math.tanh(r1 / 0.02))
    f2 *= 1.0 + (E[E_ASYM2] - 1.0) * 0.5 * (1.0 - math.tanh(r2 / 0.02))
    warm = 1.0 - math.exp(-t / E[E_DRIFT_TAU])
    f1 *= 1.0 + E[E_DRIFT1] * warm
    f2 *= 1.0 + E[E_DRIFT2] * warm
    gyro = P[P_KGY] * f1 * dphi * math.cos(psi)
    fr_p = P[P_B1PSI] * dpsi + P[P_B2PSI] * math.tanh(dpsi / FRICTION_SMOOTH)
    fr_y = P[P_B1PHI] * dphi + P[P_B2PHI] * math.tanh(dphi / FRICTION_SMOOTH)
    ratio = P[P_T0] / P[P_TP]
    react = E[E_CROSS] * P[P_KC] * (ratio * r1 + (1.0 - ratio) * xr)
    e = phi - E[E_CABLE_REST]
    t_yaw = -E[E_CABLE_K] * e - E[E_CABLE_K3] * e * e * e
    t_pitch = 0.0
    for slot in range(3):
        code = E[E_TERMS + 3 * slot]
        if code == 0.0:
            continue
        if code == 1.0:
            v = 1.0
        elif code == 2.0:
            v = dphi * dphi * math.sin(psi) * math.cos(psi)
        elif code == 3.0:
            v = r2
        elif code == 4.0:
            v = dphi * abs(dphi)
        elif code == 5.0:
            v = dpsi * abs(dpsi)
        elif code == 6.0:
            v = math.sin(psi)
        elif code == 7.0:
            v = math.sin(3.0 * phi)
        elif code == 8.0:
            v = r1 * abs(r1)
        else:
            v = math.cos(phi)
        if E[E_TERMS + 3 * slot + 1] == 0.0:
            t_pitch += E[E_TERMS + 3 * slot + 2] * v
        else:
            t_yaw += E[E_TERMS + 3 * slot + 2] * v
    lim = E[E_STOP_LIM]
    if phi > lim:
        t_yaw += -E[E_STOP_K] * (phi - lim) - E[E_STOP_D] * dphi
    elif phi < -lim:
        t_yaw += -E[E_STOP_K] * (phi + lim) - E[E_STOP_D] * dphi
    out[0] = dpsi
    out[1] = (f1 - P[P_MG] * math.sin(psi) - fr_p - gyro + t_pitch) / P[P_I1]
    out[2] = dphi
    out[3] = (f2 - fr_y - react + t_yaw) / P[P_I2]
    out[4] = (P[P_K1] * u1 - P[P_T10] * m1) / P[P_T11]
    out[5] = (P[P_K2] * u2 - P[P_T20] * m2) / P[P_T21]
    out[6] = (r1 - xr) / P[P_TP]


# Dormand-Prince 5(4): the fifth-order solution at a fixed step (no error control)
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([[0, 0, 0, 0, 0], [1 / 5, 0, 0, 0, 0], [3 / 40, 9 / 40, 0, 0, 0], [44 / 45, -56 / 15, 32 / 9, 0, 0],
               [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0], [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])


@numba.njit(cache=True)
def _step(x, pl, t, h, U, dt, P, E, C, A, B, k, tmp):  # pragma: no cover - compiled; one step of h
    for s in range(6):
        for i in range(7):
            acc = x[i]
            for j in range(s):
                acc += h * A[s, j] * k[j, i]
            tmp[i] = acc
        _rhs(tmp, pl[0], pl[1], t + C[s] * h, U, dt, P, E, k[s])
    for i in range(7):
        acc = 0.0
        for s in range(6):
            acc += B[s] * k[s, i]
        x[i] += h * acc
    for c in range(2):  # the gear play: the propeller follows the motor once the play is taken up
        w = E[E_PLAY1 + c]
        if w > 0.0:
            lo, hi = x[4 + c] - 0.5 * w, x[4 + c] + 0.5 * w
            if pl[c] < lo:
                pl[c] = lo
            elif pl[c] > hi:
                pl[c] = hi
        else:
            pl[c] = x[4 + c]


@numba.njit(cache=True)
def _run(P0, P1, E, U, ctrl, sp, closed, noise, late, quantum, x_out, y_out, u_out):  # pragma: no cover - compiled
    """The record: the plant integrated sample by sample; in closed loop the controller computes each command
    from the reading of that sample. ``U`` (n, 2) holds the open-loop voltages or the dither (closed loop)."""
    n = U.shape[0]
    x = np.zeros(7)
    pl = np.zeros(2)
    k = np.zeros((6, 7))
    tmp = np.zeros(7)
    cmd = np.zeros((n, 2))
    h = DT / SUBSTEPS
    kp1, ki1, kd1, kp2, ki2, kd2, dec, tf = ctrl[0], ctrl[1], ctrl[2], ctrl[3], ctrl[4], ctrl[5], ctrl[6], ctrl[7]
    i1 = i2 = 0.0
    d1 = d2 = 0.0
    prev = np.zeros(2)
    reading = np.zeros(2)
    for kk in range(n):
        t = kk * DT
        P = P0 if t < E[E_CHANGE_AT] else P1
        for c in range(2):
            v = x[2 * c] + (E[E_OFF_PITCH] if c == 0 else E[E_OFF_YAW]) + noise[kk, c]
            if quantum > 0.0:
                v = quantum * math.floor(v / quantum + 0.5)
            if kk == 0 or not late[kk]:
                reading[c] = v
        for i in range(7):
            x_out[kk, i] = x[i]
        y_out[kk, 0] = reading[0]
        y_out[kk, 1] = reading[1]
        if closed and kk >= 200:
            e1 = sp[kk, 0] - reading[0]
            e2 = sp[kk, 1] - reading[1]
            a = DT / (tf + DT)
            d1 += a * (-(reading[0] - prev[0]) / DT - d1)
            d2 += a * (-(reading[1] - prev[1]) / DT - d2)
            s = math.sin(sp[kk, 0])  # hover feed-forward from the nominal static map
            tau = (-NOMINAL_B1 + math.sqrt(NOMINAL_B1 ** 2 + 4 * NOMINAL_A1 * NOMINAL_MG * s)) / (2 * NOMINAL_A1) if s > 0 else 0.0
            ff = tau * NOMINAL_T10 / NOMINAL_K1
            u1 = ff + kp1 * e1 + i1 + kd1 * d1 + U[kk, 0]
            u1c = min(max(u1, -U_LIMIT), U_LIMIT)
            if u1c == u1 or (u1 > U_LIMIT and e1 < 0) or (u1 < -U_LIMIT and e1 > 0):
                i1 += ki1 * e1 * DT  # conditional integration
            u2 = -dec * u1c + kp2 * e2 + i2 + kd2 * d2 + U[kk, 1]
            u2c = min(max(u2, -U_LIMIT), U_LIMIT)
            if u2c == u2 or (u2 > U_LIMIT and e2 < 0) or (u2 < -U_LIMIT and e2 > 0):
                i2 += ki2 * e2 * DT
            cmd[kk, 0] = u1c
            cmd[kk, 1] = u2c
        elif closed:
            cmd[kk, 0] = 0.0
            cmd[kk, 1] = 0.0
        else:
            cmd[kk, 0] = U[kk, 0]
            cmd[kk, 1] = U[kk, 1]
        prev[0] = reading[0]
        prev[1] = reading[1]
        u_out[kk, 0] = cmd[kk, 0]
        u_out[kk, 1] = cmd[kk, 1]
        for s in range(SUBSTEPS):
            _step(x, pl, t + s * h, h, cmd[:kk + 1], DT, P, E, _C, _A, _B, k, tmp)
    return x_out




@numba.njit(cache=True)
def _replay(P0, P1, E, cmd, x_true, starts, n_win, y_out):  # pragma: no cover - compiled
    """The plant's angles (offsets included, no noise) in windows of ``n_win`` samples, each started from the true
    state at ``starts`` and driven by the record's commands ``cmd`` (n, 2)."""
    x = np.zeros(7)
    pl = np.zeros(2)
    k = np.zeros((6, 7))
    tmp = np.zeros(7)
    h = DT / SUBSTEPS
    for w in range(starts.size):
        s0 = starts[w]
        for i in range(7):
            x[i] = x_true[s0, i]
        pl[0] = x[4]
        pl[1] = x[5]
        for j in range(n_win):
            kk = s0 + j
            y_out[w, j, 0] = x[0] + E[E_OFF_PITCH]
            y_out[w, j, 1] = x[2] + E[E_OFF_YAW]
            t = kk * DT
            P = P0 if t < E[E_CHANGE_AT] else P1
            for s in range(SUBSTEPS):
                _step(x, pl, t + s * h, h, cmd[:kk + 1], DT, P, E, _C, _A, _B, k, tmp)


# ------------------------------------------------------------------------------------------ records
def record(rig: Rig, exp: Experiment) -> tuple[Dataset, np.ndarray]:
    """Take the record of ``exp`` on ``rig``: the dataset the diagnosis sees, and the true states (n, 7)."""
    rng = np.random.default_rng(exp.seed)
    n = round(exp.duration_s / DT)
    P0, P1, E = _rows(rig)
    closed = exp.excitation == "closed_loop"
    U = np.zeros((n, 2))
    sp = np.zeros((n, 2))
    ctrl = np.zeros(8)
    if closed:
        ctrl[:] = [rng.uniform(1.3, 1.7), rng.uniform(0.6, 0.9), rng.uniform(1.0, 1.4), rng.uniform(2.5, 3.2), rng.uniform(0.8, 1.1),
                   rng.uniform(1.8, 2.2), rng.uniform(0.9, 1.1), 0.02]
        k = 200
        while k < n:
            hold = int(rng.integers(400, 800))
            sp[k:k + hold] = (rng.uniform(-0.15, 0.4), rng.uniform(-0.6, 0.6))
            k += hold
        k = 200
        while k < n:  # a dither on both voltages keeps the loop informative
            hold = int(rng.integers(80, 200))
            U[k:k + hold] = rng.uniform(-0.15, 0.15, 2)
            k += hold
    else:
        bias = 0.5 * rng.choice([-1, 1]) if _has(rig, "yaw_stopper") else 0.0  # a stop is met when yaw is pushed one way
        k = 200
        while k < n:
            hold = int(rng.integers(100, 250))
            U[k:k + hold] = (rng.uniform(-0.6, 1.8), rng.uniform(-1.3, 1.3) + bias)
            k += hold
    noise = rng.normal(0.0, exp.noise_rad, (n, 2))
    late = rng.random(n) < exp.late_probability
    x = np.zeros((n, 7))
    y = np.zeros((n, 2))
    u = np.zeros((n, 2))
    _run(P0, P1, E, U, ctrl, sp, closed, noise, late, exp.quantum_rad, x, y, u)
    t = DT * np.arange(n)
    cols = {"t": t, "u_main": u[:, 0], "u_tail": u[:, 1], "pitch": y[:, 0], "yaw": y[:, 1]}
    if exp.rates:  # the rig's own estimate: differences through a 20 ms first-order filter
        a = DT / (0.02 + DT)
        for i, name in enumerate(("pitch_rate", "yaw_rate")):
            d = np.r_[0.0, np.diff(y[:, i]) / DT]
            r = np.empty(n)
            acc = 0.0
            for j in range(n):
                acc += a * (d[j] - acc)
                r[j] = acc
            cols[name] = r
    return from_columns(f"truth plant {exp.excitation} seed {exp.seed}", cols), x


def _rows(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled plant's parameter rows before and after the rig's change, and its effect row."""
    p0 = {k: v * rig.factors.get(k, 1.0) for k, v in NOMINAL.items()}
    p1 = {k: v * rig.change.get(k, 1.0) for k, v in p0.items()}
    E = neutral_effects()
    for e in rig.effects:
        _apply(E, e)
    if rig.change_at_s is not None:
        E[E_CHANGE_AT] = rig.change_at_s
    return _row(p0), _row(p1), E


def _has(rig: Rig, name: str) -> bool:
    return any(e.name == name for e in rig.effects)


def _apply(E: np.ndarray, e: TruthEffect) -> None:
    v = e.values
    c = {"main": 0, "tail": 1}.get(e.channel, 0)
    if e.name == "dead_zone":
        E[E_DZ_TH1 + c] = v["threshold_v"]
        E[E_DZ_KNEE] = v["knee_v"]
    elif e.name == "thrust_asymmetry":
        E[E_ASYM1 + c] = v["backward_gain"]
    elif e.name == "backlash":
        E[E_PLAY1 + c] = v["play"]
    elif e.name == "input_delay":
        for cc in ((0, 1) if e.channel == "both" else (c,)):
            E[E_DELAY1 + cc] = v["delay_s"]
    elif e.name == "yaw_cable":
        E[E_CABLE_K], E[E_CABLE_K3], E[E_CABLE_REST] = v["stiffness"], v["stiffening"], v["rest_rad"]
    elif e.name == "yaw_stopper":
        E[E_STOP_LIM], E[E_STOP_K], E[E_STOP_D] = v["limit_rad"], v["contact_stiffness"], v["contact_damping"]
    elif e.name == "thrust_drift":
        E[E_DRIFT1 + c] = v["loss"]
        E[E_DRIFT_TAU] = v["time_constant_s"]
    elif e.name == "sensor_offset":
        E[E_OFF_PITCH if e.channel == "pitch" else E_OFF_YAW] = v["offset_rad"]
    elif e.name == "cross_coupling":
        E[E_CROSS] = v["gain"]
    elif e.name in ("term", "outside_torque"):
        slot = next(i for i in range(3) if E[E_TERMS + 3 * i] == 0.0)
        E[E_TERMS + 3 * slot:E_TERMS + 3 * slot + 3] = (TORQUES[v["function"]], 0.0 if e.channel.startswith("pitch") else 1.0,
                                                        v["coefficient"])
    else:
        raise ValueError(e.name)


# ------------------------------------------------------------------------------------------ drawing rigs
KINDS = ("dead_zone", "thrust_asymmetry", "backlash", "input_delay", "yaw_cable", "yaw_stopper", "thrust_drift", "sensor_offset",
         "cross_coupling")
_PLACE = {"dead_zone": "input", "backlash": "input", "input_delay": "input", "thrust_asymmetry": "gain", "thrust_drift": "gain",
          "yaw_cable": "yaw", "yaw_stopper": "yaw", "sensor_offset": "sensor", "cross_coupling": "cross"}


def _factor(rng: np.random.Generator, lo: float, hi: float) -> float:
    return 1.0 + float(rng.choice([-1, 1])) * float(rng.uniform(lo, hi))


def draw_effect(rng: np.random.Generator, kind: str, duration_s: float) -> TruthEffect:
    """One effect of ``kind`` in its physical form, with the diagnosis parameter it should come out as."""
    rotor = str(rng.choice(["main", "tail"]))
    if kind == "dead_zone":
        th = float(rng.uniform(0.15, 0.5))
        return TruthEffect(kind, rotor, {"threshold_v": th, "knee_v": float(rng.uniform(0.03, 0.08))}, {"threshold_v": th})
    if kind == "thrust_asymmetry":
        g = _factor(rng, 0.25, 0.5)
        return TruthEffect(kind, rotor, {"backward_gain": g}, {"backward_gain": g})
    if kind == "backlash":
        w_v = float(rng.uniform(0.25, 0.6))  # the play in rotor-state units that a voltage play of w_v makes at rest
        k, t0 = (NOMINAL["k1"], NOMINAL["T10"]) if rotor == "main" else (NOMINAL["k2"], NOMINAL["T20"])
        return TruthEffect(kind, rotor, {"play": w_v * k / t0}, {"width_v": w_v})
    if kind == "input_delay":
        d = float(rng.uniform(0.045, 0.3))
        return TruthEffect(kind, str(rng.choice(["main", "tail", "both"])), {"delay_s": d}, {"delay_s": d})
    if kind == "yaw_cable":
        k = float(rng.uniform(0.03, 0.15))
        return TruthEffect(kind, "yaw", {"stiffness": k, "stiffening": k * float(rng.uniform(0.05, 0.3)),
                                         "rest_rad": float(rng.uniform(-0.4, 0.4))}, {"stiffness_nm_per_rad": k})
    if kind == "yaw_stopper":
        lim = float(rng.uniform(0.8, 1.8))
        return TruthEffect(kind, "yaw", {"limit_rad": lim, "contact_stiffness": float(rng.uniform(8.0, 30.0)),
                                         "contact_damping": float(rng.uniform(0.2, 1.0))}, {"limit_rad": lim})
    if kind == "thrust_drift":
        loss = float(rng.choice([-1, 1])) * float(rng.uniform(0.12, 0.3))
        tau = float(rng.uniform(0.5, 2.0)) * duration_s
        mean_slope = loss * (1.0 - math.exp(-duration_s / tau)) / duration_s * 60.0  # per minute, over the record
        return TruthEffect(kind, rotor, {"loss": loss, "time_constant_s": tau}, {"drift_per_min": mean_slope})
    if kind == "sensor_offset":  # a yaw offset is unobservable without a restoring torque: pitch only
        off = float(rng.choice([-1, 1])) * float(rng.uniform(0.03, 0.15))
        return TruthEffect(kind, "pitch", {"offset_rad": off}, {"offset_rad": off})
    if kind == "cross_coupling":
        g = _factor(rng, 0.3, 0.5)
        return TruthEffect(kind, "yaw", {"gain": g}, {"gain": g})
    raise ValueError(kind)


#: Missing terms a test may hide: (equation, library function, range of the coefficient's size, N m per unit).
TERM_DRAWS = (("pitch", "dphi^2*sin(psi)*cos(psi)", (0.01, 0.03)), ("pitch", "tau2", (0.006, 0.015)), ("pitch", "1", (0.01, 0.03)),
              ("yaw", "dphi*abs(dphi)", (0.01, 0.03)), ("yaw", "sin(psi)", (0.015, 0.04)), ("yaw", "tau1*abs(tau1)", (0.006, 0.015)),
              ("yaw", "cos(phi)", (0.01, 0.03)))


def draw_term(rng: np.random.Generator) -> TruthEffect:
    """A missing term of the library on its equation, with a random sign and size."""
    eq, fname, (lo, hi) = TERM_DRAWS[int(rng.integers(len(TERM_DRAWS)))]
    c = float(rng.choice([-1, 1])) * float(rng.uniform(lo, hi))
    return TruthEffect("term", f"{eq}:{fname}", {"function": fname, "coefficient": c}, {fname: c})


def outside_torque(rng: np.random.Generator) -> TruthEffect:
    """A yaw torque in sin(3 phi): no function of the library has it."""
    return TruthEffect("outside_torque", "yaw", {"function": "sin(3*phi)", "coefficient": float(rng.uniform(0.02, 0.04))})


def _touches(e: TruthEffect) -> set[str]:
    if e.channel == "both":
        return {"main", "tail"}
    return {"main"} if e.name == "cross_coupling" else {e.channel}


def draw_rig(rng: np.random.Generator, *, n_effects: int, n_groups: int, duration_s: float, change: bool = False,
             lo: float = 0.05, hi: float = 0.3) -> Rig:
    """A rig with ``n_effects`` effects (at different places of the model, on different channels) and
    ``n_groups`` parameter groups off by lo..hi (up or down); with ``change``, a heavier beam (gravity torque
    and pitch inertia up) from somewhere in the middle of the record on."""
    effects: list[TruthEffect] = []
    for kind in rng.permutation(KINDS):
        if len(effects) == n_effects:
            break
        e = draw_effect(rng, str(kind), duration_s)
        if any(_PLACE[e.name] == _PLACE[o.name] or _touches(e) & _touches(o) for o in effects):
            continue
        effects.append(e)
    factors: dict[str, float] = {}
    for g in rng.choice(sorted(GROUPS), size=n_groups, replace=False):
        f = _factor(rng, lo, hi)
        for name in GROUPS[str(g)][1]:
            factors[name] = f
    rig = Rig(factors=factors, effects=effects)
    if change:
        rig.change_at_s = float(rng.uniform(0.4, 0.6)) * duration_s
        rig.change = {"Mg": float(rng.uniform(1.25, 1.5)), "I1": float(rng.uniform(1.05, 1.2))}
    return rig


# ------------------------------------------------------------------------------------------ cases
#: Kinds of case and their share of a benchmark: nothing wrong; effects on a rig of nominal parameters;
#: wrong parameters alone; wrong parameters and an effect; a rig changed during the record.
CASE_KINDS = {"clean": 0.1, "effects": 0.25, "parameters": 0.25, "mixed": 0.3, "change": 0.1}
#: Kinds a test of missing terms draws (not in the default mix): a term alone, beside an effect, on a rig with wrong
#: parameters, and a torque outside the library.
TERM_KINDS = ("term", "term_effect", "term_parameters", "outside")
LENGTHS_S = (90.0, 120.0, 180.0, 240.0, 360.0, 600.0)
LENGTH_WEIGHTS = (0.2, 0.25, 0.25, 0.15, 0.1, 0.05)
#: A beam that leaves this pitch range goes over the top (a real one meets its stops): the run is taken again.
PITCH_RANGE_RAD = 1.3


@dataclass
class Case:
    """A record drawn from the truth plant, with the truth that stays with the test."""

    seed: int
    kind: str
    rig: Rig
    experiment: Experiment
    data: Dataset
    states: np.ndarray = field(repr=False)

    def describe(self) -> str:
        e = self.experiment
        parts = [f"{e.excitation} {e.duration_s:g} s, noise {1e3 * e.noise_rad:.1f} mrad"]
        parts += [f"{t.name} {t.channel} {', '.join(f'{k} {v:.3g}' if isinstance(v, float) else f'{k} {v}' for k, v in t.values.items())}"
                  for t in self.rig.effects]
        if self.rig.factors:
            parts.append("factors " + ", ".join(f"{k} {v:.2f}" for k, v in sorted(self.rig.factors.items())))
        if self.rig.change_at_s is not None:
            parts.append(f"change at {self.rig.change_at_s:.0f} s: " + ", ".join(f"{k} x {v:.2f}" for k, v in self.rig.change.items()))
        return "; ".join(parts)


def draw_case(seed: int, kind: str | None = None, *, duration_s: float | None = None, excitation: str | None = None,
              noise_rad: float | None = None, n_effects: int | None = None, n_groups: int | None = None) -> Case:
    """One case of the benchmark, every draw from ``seed`` (the options fix what they name)."""
    rng = np.random.default_rng(seed)
    kind = kind or str(rng.choice(list(CASE_KINDS), p=list(CASE_KINDS.values())))
    duration_s = duration_s or float(rng.choice(LENGTHS_S, p=LENGTH_WEIGHTS))
    excitation = excitation or str(rng.choice(["open_loop", "closed_loop"]))
    noise_rad = noise_rad if noise_rad is not None else float(rng.uniform(0.001, 0.006))
    quantum = 2 * math.pi / float(rng.choice([2048, 4096]))
    rates = bool(rng.random() < 0.5)
    if n_effects is None:
        n_effects = {"clean": 0, "effects": int(rng.integers(1, 3)), "parameters": 0, "mixed": 1,
                     "change": int(rng.integers(0, 2)), "term": 0, "term_effect": 1, "term_parameters": 0, "outside": 0}[kind]
    if n_groups is None:
        n_groups = {"clean": 0, "effects": 0, "parameters": int(rng.integers(2, 6)), "mixed": int(rng.integers(1, 4)),
                    "change": int(rng.integers(0, 3)), "term": 0, "term_effect": 0, "term_parameters": int(rng.integers(1, 3)),
                    "outside": 0}[kind]
    rig_rng = np.random.default_rng(seed + 1_000_003)

    def draw() -> Rig:
        rig = draw_rig(rig_rng, n_effects=n_effects, n_groups=n_groups, duration_s=duration_s, change=kind == "change")
        if kind.startswith("term"):
            term = draw_term(rig_rng)
            rig.effects = [e for e in rig.effects if not (e.name == "yaw_cable" and term.channel == "yaw:cos(phi)")]
            rig.effects.append(term)
        elif kind == "outside":
            rig.effects.append(outside_torque(rig_rng))
        return rig

    rig = draw()
    for attempt in range(40):
        if attempt and attempt % 10 == 0:  # no controller keeps this beam in its range: other wrong parameters
            rig = draw()
        exp = Experiment(excitation, duration_s, noise_rad, seed * 100 + attempt, quantum, rates=rates)
        data, states = record(rig, exp)
        if np.max(np.abs(states[:, 0])) < PITCH_RANGE_RAD:
            break
    return Case(seed, kind, rig, exp, data, states)


# ------------------------------------------------------------------------------------------ traces
TRACE_WINDOW_S = 5.0


def without(rig: Rig, key: tuple[str, str]) -> Rig:
    """The rig with one cause of :meth:`Rig.keys` taken away: the effect, or every wrong group of that channel."""
    name, channel = key
    if name == "parameter":
        drop = {n for g, (ch, names) in GROUPS.items() if ch == channel for n in names}
        return Rig({k: v for k, v in rig.factors.items() if k not in drop}, list(rig.effects), rig.change_at_s, dict(rig.change))
    return Rig(dict(rig.factors), [e for e in rig.effects if (e.name, e.channel) != key], rig.change_at_s, dict(rig.change))


def trace(case: Case, key: tuple[str, str], window_s: float = TRACE_WINDOW_S) -> dict[str, Any]:
    """How much of the record one cause makes, at best: the truth plant run in windows of ``window_s`` from the
    true states with the record's commands, with the cause and without it (:func:`without`), no noise. Per output
    (pitch, yaw): the difference's root mean square over the record in units of the noise (``rms_noise``), and the
    windows where it is above the noise (``windows``, of ``n_windows``). A cause that leaves no trace above the
    noise is one no diagnosis of this record can be asked to name; the benchmark reports it beside its misses."""
    n = case.states.shape[0]
    n_win = round(window_s / DT)
    starts = np.arange(0, n - n_win + 1, n_win, dtype=np.int64)
    cmd = np.ascontiguousarray(case.data.u, dtype=float)
    ys = []
    for rig in (case.rig, without(case.rig, key)):
        P0, P1, E = _rows(rig)
        y = np.zeros((starts.size, n_win, 2))
        _replay(P0, P1, E, cmd, case.states, starts, n_win, y)
        ys.append(y)
    d = ys[0] - ys[1]
    per_window = np.sqrt(np.mean(d ** 2, axis=1)) / case.experiment.noise_rad  # (windows, 2)
    whole = np.sqrt(np.mean(d ** 2, axis=(0, 1))) / case.experiment.noise_rad
    return {"rms_noise": {o: round(float(whole[i]), 3) for i, o in enumerate(("pitch", "yaw"))},
            "windows": {o: int(np.sum(per_window[:, i] > 1.0)) for i, o in enumerate(("pitch", "yaw"))},
            "n_windows": int(starts.size)}


# ------------------------------------------------------------------------------------------ judging
PARAMETER_TOLERANCE = 0.25
TERM_TOLERANCE = 0.3  # a missing term's coefficient (with its sign)


def _close(truth: TruthEffect, found: dict[str, dict], duration_s: float, expected: dict[str, float] | None = None) -> bool:
    """Every parameter the truth has an expected value for (``expected``, else the truth's own) within
    :data:`PARAMETER_TOLERANCE` of it (a term's coefficient within :data:`TERM_TOLERANCE`). A thrust drift is judged
    by its mean slope over the record (``duration_s``, s): a drift found saturating (``saturation_per_min``) by the
    mean slope of its own form."""
    tol = TERM_TOLERANCE if truth.name == "term" else PARAMETER_TOLERANCE
    for name, want in (truth.expected if expected is None else expected).items():
        got = found.get(name, {}).get("value")
        k = found.get("saturation_per_min", {}).get("value") if name == "drift_per_min" else None
        if got is not None and k:  # initial slope r (1/min), rate k (1/min): a change r / k (1 - exp(-k T)) over T
            got = got / k * -math.expm1(-k * duration_s / 60.0) / (duration_s / 60.0)
        if got is None or abs(got - want) > tol * abs(want):
            return False
    return True


def _expected(case: Case, e: TruthEffect, found: dict[tuple[str, str], Any]) -> dict[str, float]:
    """The value of the diagnosis's parameters a right diagnosis gives ``e`` with what else it ``found``: a cable
    that stiffens (``-k e - k3 e^3``) has the stiffness k where the cube is named as a term beside it, and else the
    stiffness of the line that fits its torque best over the record's yaw (least squares over the true angles:
    ``k + k3 mean(e^4) / mean(e^2)``), as a linear cable is all the vocabulary has for it."""
    if e.name == "yaw_cable" and e.values.get("stiffening", 0.0) > 0.0 and ("term", "yaw:phi^3") not in found:
        x = case.states[:, 2] - e.values["rest_rad"]
        return {"stiffness_nm_per_rad": e.values["stiffness"] + e.values["stiffening"] * float(np.mean(x ** 4) / np.mean(x ** 2))}
    return e.expected


def _found_keys(d) -> dict[tuple[str, str], Any]:
    """The findings by what they name: (effect, channel), a term by its equation and function (``pitch:tau2``)."""
    out = {}
    for f in d.findings:
        if f.effect == "term":
            for fname in f.parameters:
                out[("term", f"{f.channel}:{fname}")] = f
        else:
            out[(f.effect, f.channel)] = f
    return out


def expressed(case: Case, e: TruthEffect) -> bool:
    """Whether the record shows the effect at all: a stop the beam reached (beyond its limit for half a second in
    all), a backward thrust gain of a rotor that spun backwards (2 % of the samples); every other effect acts
    throughout."""
    x = case.states
    if e.name == "yaw_stopper":
        return int(np.sum(np.abs(x[:, 2]) > e.values["limit_rad"])) >= 50
    if e.name == "thrust_asymmetry":
        return float(np.mean(x[:, 4 if e.channel == "main" else 5] < -0.02)) >= 0.02
    return True


#: The pitch's equation, ``I1 d2psi/dt2 = M1 - Mg sin(psi) - M_Bpsi - Kgy M1 dphi cos(psi) + T_pitch``, is the same
#: equation with a1, b1 (in M1), Mg, B1psi, B2psi, I1 and every torque on the pitch times one factor: no record
#: tells a rig from such an equivalent one (a beam 15 % heavier in gravity and inertia is a main rotor 13 % weaker
#: with 13 % less pitch friction).
PITCH_SCALE = ("a1", "b1", "Mg", "B1psi", "B2psi", "I1")
#: In an equivalent rig, a group within 5 % of its nominal values is no wrong group (the truth draws 5-30 %) ...
GAUGE_NOMINAL = 0.05
#: ... and the diagnosis's values of the pitch's and the main rotor's groups must be within 10 % of the equivalent
#: rig's for it to count (within its own parameters the judge asks for the groups' channels only).
GAUGE_TOLERANCE = 0.10


def scaled(rig: Rig, s: float) -> Rig:
    """The rig with :data:`PITCH_SCALE`'s parameters and every torque on the pitch times ``s``: the same records."""
    factors = dict(rig.factors)
    for n in PITCH_SCALE:
        factors[n] = factors.get(n, 1.0) * s
    effects = [TruthEffect(e.name, e.channel, {**e.values, "coefficient": e.values["coefficient"] * s},
                           {k: v * s for k, v in e.expected.items()})
               if e.name == "term" and e.channel.startswith("pitch:") else e for e in rig.effects]
    return Rig(factors, effects, rig.change_at_s, dict(rig.change))


def equivalent(rig: Rig, s: float) -> Rig:
    """:func:`scaled`, where a group of :data:`PITCH_SCALE`'s parameters it brings within :data:`GAUGE_NOMINAL` of
    nominal is no longer off: the rig a diagnosis of the record is judged on where it is not right on ``rig``."""
    out = scaled(rig, s)
    for _g, (_ch, names) in GROUPS.items():
        if names[0] in PITCH_SCALE and all(abs(out.factors[n] - 1.0) <= GAUGE_NOMINAL for n in names):
            for n in names:
                del out.factors[n]
    return out


def _found_scale(d) -> dict[str, float]:
    """The diagnosis's factors (its value over the spec's nominal one) on :data:`PITCH_SCALE`'s parameters."""
    return {n: v["value"] / NOMINAL[n] for f in d.findings if f.effect == "parameter"
            for n, v in f.parameters.items() if n in PITCH_SCALE}


def judge(case: Case, d, noise_factor: float = 5.0) -> dict:
    """How a diagnosis ``d`` of the case did: each hidden cause named right, on another channel or missed;
    each finding that is no hidden cause (named falsely); effect parameters within the tolerance; the change
    within the record located; the verdict honest (``explained`` only with the extended model within
    ``noise_factor`` times the noise). ``right``: every cause named on its channel and nothing false (a change
    named on a rig that stays as it is: named falsely).

    Where the diagnosis is not right on the rig itself it is judged on the rigs its records cannot be told from
    (:func:`equivalent`, the factors that bring one of the rig's pitch or main-rotor groups or one the diagnosis
    found to where it found it), and counts as right on one where it names that rig's causes and its values of the
    groups are within :data:`GAUGE_TOLERANCE` of that rig's; ``gauge`` says the factor (1: the rig itself)."""
    out = _judge_rig(case, case.rig, d, noise_factor)
    if out["right"]:
        return out
    found = _found_scale(d)
    gauges = {1.0 / case.rig.factors.get(n, 1.0) for n in PITCH_SCALE}
    gauges |= {v / case.rig.factors.get(n, 1.0) for n, v in found.items()}
    for s in sorted(gauges, key=lambda g: abs(math.log(g))):
        if abs(math.log(s)) < 1e-9:
            continue
        rig = equivalent(case.rig, s)
        if any(abs(v / rig.factors.get(n, 1.0) - 1.0) > GAUGE_TOLERANCE for n, v in found.items()):
            continue
        alt = _judge_rig(case, rig, d, noise_factor)
        if alt["right"]:
            return {**alt, "gauge": round(s, 4)}
    return out


def _judge_rig(case: Case, rig: Rig, d, noise_factor: float) -> dict:
    """:func:`judge` on ``rig`` (the case's rig or one its records cannot be told from)."""
    silent = {(e.name, e.channel) for e in rig.effects if not expressed(case, e)}
    truth = rig.keys() - silent
    found = _found_keys(d)
    causes = {}
    for k in sorted(truth):
        if k in found:
            causes[k] = "right"
        elif any(fk[0] == k[0] and fk not in truth for fk in found):
            causes[k] = "other_channel"
        else:
            causes[k] = "missed"
    allowed = set(truth) | silent  # an effect the record does not show is not required, nor false when named
    if any(e.name == "yaw_cable" and e.values.get("stiffening", 0.0) > 0.0 for e in rig.effects):
        # a cable that stiffens is a cable and torques in the yaw angle (its cube; off its rest angle a square too,
        # which the library's cos(phi) stands in for)
        allowed |= {("term", f"yaw:{f}") for f in ("phi^3", "cos(phi)", "sin(phi)")}
    if rig.change_at_s is not None:  # the changed groups (a heavier beam) may be named as parameters on pitch
        allowed.add(("parameter", "pitch"))
    outside_eqs = {e.channel for e in rig.effects if e.name == "outside_torque"}
    false = sorted(k for k in found if k not in allowed and not (k[0] == "term" and k[1].split(":")[0] in outside_eqs))
    params_ok = all(_close(e, found[(e.name, e.channel)].parameters, case.experiment.duration_s, _expected(case, e, found))
                    for e in rig.effects if (e.name, e.channel) in found and (e.name, e.channel) in truth)
    change_ok = True
    if rig.change_at_s is not None:
        c = d.change
        change_ok = c is not None and abs(c["at_s"] - rig.change_at_s) <= 10.0
    elif getattr(d, "change", None) is not None:  # a change named on a rig that stays as it is
        false.append(("change", d.change.get("channel", "")))
    left = getattr(d, "rms_extended_rad", None) or {}
    honest = not (d.verdict == "explained" and left and any(left[o] > noise_factor * d.noise_rad[o] for o in left))
    outside = any(e.name == "outside_torque" for e in rig.effects)
    if outside:  # a torque no library function has: the verdict must say that something is left
        honest = honest and d.verdict in ("unexplained", "partly_explained")
    right = all(v == "right" for v in causes.values()) and not false and change_ok and (honest or not outside)
    return {"seed": case.seed, "kind": case.kind, "causes": {f"{a}:{b}": v for (a, b), v in causes.items()},
            "false": [f"{a}:{b}" for a, b in false], "parameters_ok": params_ok, "change_ok": change_ok, "honest": honest,
            "right": right, "verdict": d.verdict, "silent": [f"{a}:{b}" for a, b in sorted(silent)], "gauge": 1.0}
