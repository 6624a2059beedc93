"""Missing torque terms: the library's functions the same on every path, a term adding exactly its torque,
and parameter files that carry terms or are refused naming the library."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trms_sim import ParameterFileError, simulate, simulate_batch
from trms_sim.effects import YawCable
from trms_sim.model import equilibrium_pitch_locked_yaw
from trms_sim.params import ModelConfig, default_params, dump_config, load_config
from trms_sim.plant import PlantSimulator
from trms_sim.terms import TERM_LIBRARY, TERM_NAMES, TermTorques, allowed, evaluate, terms_spec


def _inputs(seed: int = 0, n: int = 800) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([np.repeat(rng.uniform(-0.5, 1.6, n // 100), 100), np.repeat(rng.uniform(-1.2, 1.2, n // 100), 100)])


def test_every_function_of_the_library_is_the_same_on_floats_arrays_and_in_the_compiled_kernel():
    """Each function alone on each equation it may act in: the float path, the NumPy batch and the compiled
    kernel give the same trajectory (the kernel writes the library again in machine code)."""
    u = _inputs()
    for eq in ("pitch", "yaw"):
        for name in allowed(eq):
            fx = [TermTorques(eq, {name: 0.003 if eq == "pitch" else -0.002}), YawCable(0.05, 0.1)]
            a = simulate(u, 0.01, effects=fx).x
            b = simulate_batch(u, 0.01, effects=fx, backend="numpy").x[0]
            c = simulate_batch(u, 0.01, effects=fx, backend="numba").x[0]
            nominal = simulate(u, 0.01, effects=[YawCable(0.05, 0.1)]).x
            assert np.max(np.abs(a - nominal)) > 1e-4, (eq, name)  # the term does something
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, err_msg=f"{eq} {name}")
            np.testing.assert_allclose(c, a, rtol=0, atol=1e-9, err_msg=f"{eq} {name}")


def test_the_functions_are_what_their_names_say():
    psi, dpsi, phi, dphi, t1, t2 = 0.3, -0.7, 1.2, 2.1, 0.8, -0.4
    want = {"1": 1.0, "sin(psi)": math.sin(psi), "cos(psi)": math.cos(psi), "dpsi*abs(dpsi)": -0.49, "phi^3": 1.728,
            "sin(phi)": math.sin(phi), "cos(phi)": math.cos(phi), "dphi*abs(dphi)": 4.41,
            "dphi^2*sin(psi)*cos(psi)": 4.41 * math.sin(psi) * math.cos(psi), "dpsi*dphi": -1.47, "tau1": 0.8,
            "tau1*abs(tau1)": 0.64, "tau2": -0.4, "tau2*abs(tau2)": -0.16}
    assert set(want) == set(TERM_NAMES)
    got = dict(zip(TERM_NAMES, evaluate(psi, dpsi, phi, dphi, t1, t2, xp=math)))
    for name, v in want.items():
        assert got[name] == pytest.approx(v, rel=1e-12), name
    assert "sin(psi)" not in allowed("pitch") and "cos(psi)" not in allowed("pitch") and len(allowed("yaw")) == 14


def test_a_constant_pitch_torque_moves_the_pitch_equilibrium_by_exactly_its_torque():
    """Yaw locked, u1 = 1 V: M1 - Mg sin(psi) + c = 0, so psi = asin((M1 + c) / Mg)."""
    p = default_params()
    c = 0.02
    tr = simulate(np.tile([1.0, 0.0], (30000, 1)), 0.01, lock_yaw=True, effects=[TermTorques("pitch", {"1": c})])  # 300 s: settled
    m1 = p.Mg * math.sin(equilibrium_pitch_locked_yaw(1.0))
    assert tr.pitch[-1] == pytest.approx(math.asin((m1 + c) / p.Mg), abs=1e-4)


def test_a_parameter_file_carries_terms_and_the_plant_runs_them(tmp_path):
    spec = {"pitch": {"dphi^2*sin(psi)*cos(psi)": 0.004, "tau2": -0.01}, "yaw": {"dphi*abs(dphi)": -0.003}}
    cfg = ModelConfig(params=default_params(), terms=spec, name="with terms")
    dump_config(cfg, tmp_path / "m.yaml")
    back = load_config(tmp_path / "m.yaml")
    assert back.terms == spec
    plant = PlantSimulator(back, dt=0.01)
    u = _inputs(3, 1500)
    ys = [plant.step(*u[k]).pitch for k in range(len(u))]
    ref = simulate(u, 0.01, effects=[TermTorques(eq, c) for eq, c in spec.items()])
    np.testing.assert_allclose(ys, ref.pitch[1:], atol=1e-12)
    assert terms_spec([TermTorques(eq, c) for eq, c in spec.items()]) == spec


@pytest.mark.parametrize(("terms", "message"), [
    ({"pitch": {"cos(phi^2)": 0.1}}, "is not a function of the term library; its functions are 1, sin(psi)"),
    ({"pitch": {"sin(psi)": 0.1}}, "gravity torque's shape (the parameter Mg)"),
    ({"pitch": {"cos(psi)": 0.1}}, "sensor_offset on pitch"),
    ({"roll": {"1": 0.1}}, "pitch or the yaw equation"),
    ({"yaw": {"1": "strong"}}, "must be a finite number"),
    ({"yaw": [0.1]}, "a mapping of library function"),
])
def test_a_term_not_in_the_library_is_refused_naming_the_library(tmp_path, terms, message):
    import yaml

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"base": "feedback_33_220", "parameters": {}, "terms": terms}))
    with pytest.raises(ParameterFileError, match=r"bad\.yaml") as exc:
        load_config(path)
    assert message in str(exc.value)


def test_every_library_function_has_a_meaning():
    assert all(t.meaning for t in TERM_LIBRARY.values())
