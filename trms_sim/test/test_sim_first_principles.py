"""Parameters from masses and lengths (thesis Table 1.1) beside the manual's (Table 1.2)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from trms_sim import simulate
from trms_sim.errors import ParameterFileError
from trms_sim.first_principles import first_principles_params, load_geometry, main, params_from_geometry
from trms_sim.params import default_params, load_params


def test_table_1_1_gives_inertias_and_gravity_torque_of_the_manuals_order():
    p = params_from_geometry(load_geometry())
    manual = default_params()
    # hand check of eq. 1.3: A = (m_t/2 + m_tr + m_ts) l_t, B = (m_m/2 + m_mr + m_ms) l_m, C = m_b/2 l_b + m_cb l_cb
    a, b, c = (0.0155 / 2 + 0.206 + 0.162) * 0.25, (0.0145 / 2 + 0.228 + 0.225) * 0.24, 0.011 * 0.13 + 0.068 * 0.13
    assert p["Mg"] == pytest.approx(9.81 * np.hypot(a - b, c), rel=1e-12)
    assert 0.5 < p["I1"] / manual.I1 < 1.0 and 0.5 < p["Mg"] / manual.Mg < 1.0  # same order, lighter than the manual says
    assert p["B1phi"] == 0.1099


def test_a_heavier_counterweight_raises_pitch_inertia_and_changes_the_gravity_torque():
    geo = load_geometry()
    heavier = {**geo, "m_cb": geo["m_cb"] * 2}
    p, q = params_from_geometry(geo), params_from_geometry(heavier)
    assert q["I1"] - p["I1"] == pytest.approx(geo["m_cb"] * geo["l_cb"] ** 2, rel=1e-12)
    assert q["Mg"] != p["Mg"]


def test_the_shipped_parameter_file_is_what_the_function_gives_and_responds_differently():
    shipped = load_params(str(resources.files("trms_sim") / "data" / "feedback_33_220_first_principles.yaml"))
    made = first_principles_params()
    for k, v in made.as_dict().items():
        assert getattr(shipped, k) == pytest.approx(v, rel=1e-12), k
    u = np.zeros((3000, 2))
    u[100:, 0] = 1.0
    manual = simulate(u, 0.01, lock_yaw=True).pitch
    measured = simulate(u, 0.01, params=shipped, lock_yaw=True).pitch
    # the lighter gravity torque lets the same thrust lift the beam higher
    assert measured[-1] > manual[-1] + 0.1


def test_a_bad_geometry_file_is_refused_with_the_file_and_field(tmp_path, capsys):
    bad = tmp_path / "geo.yaml"
    bad.write_text("geometry: {m_m: 0.0145}\n")
    with pytest.raises(ParameterFileError, match=r"geo\.yaml: missing field"):
        load_geometry(bad)
    text = (resources.files("trms_sim") / "data" / "feedback_33_220_geometry.yaml").read_text()
    bad.write_text(text.replace("m_cb: 0.068", "m_cb: -1"))
    with pytest.raises(ParameterFileError, match=r"m_cb \(mass of the counterweight, kg\) must be a positive number"):
        load_geometry(bad)
    assert main([str(bad), "--out", str(tmp_path / "p.yaml")]) == 2 and "m_cb" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "p.yaml"), "--figure", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG" and load_params(tmp_path / "p.yaml") == first_principles_params()
