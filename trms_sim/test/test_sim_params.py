"""Parameter files: the default set, partial files over a base, and refusals that name file and field."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from trms_sim import PARAMETER_UNITS, ModelConfig, ParameterFileError, default_params, dump_config, load_config, load_params


def write(tmp_path: Path, doc) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    return path


def test_default_file_holds_the_thesis_table():
    p = default_params()
    assert (p.I1, p.I2, p.a1, p.b1, p.a2, p.b2) == (0.068, 0.02, 0.0135, 0.0924, 0.02, 0.09)
    assert (p.Mg, p.Kgy, p.B1psi, p.B2psi, p.B1phi, p.B2phi) == (0.32, 0.05, 0.006, 0.001, 0.1, 0.01)
    assert (p.k1, p.k2, p.T11, p.T10, p.T21, p.T20, p.Tp, p.T0, p.kc) == (1.1, 0.8, 1.1, 1.0, 1.0, 1.0, 2.0, 3.5, -0.2)
    assert set(p.as_dict()) == set(PARAMETER_UNITS)


def test_a_file_with_base_replaces_only_what_it_names(tmp_path):
    path = write(tmp_path, {"base": "feedback_33_220", "parameters": {"I1": 0.07, "kc": -0.25}})
    p = load_params(path)
    assert (p.I1, p.kc) == (0.07, -0.25)
    assert p.I2 == default_params().I2


def test_a_file_without_base_must_be_complete(tmp_path):
    values = default_params().as_dict()
    del values["T0"]
    with pytest.raises(ParameterFileError, match=r"params\.yaml: missing parameter\(s\) T0"):
        load_params(write(tmp_path, {"parameters": values}))


@pytest.mark.parametrize(
    ("parameters", "pattern"),
    [
        ({"Kgyy": 0.05}, r"unknown parameter 'Kgyy' \(did you mean 'Kgy'\?\)"),
        ({"I1": 0.0}, r"parameter 'I1': must be > 0 \(kg m\^2\), got 0"),
        ({"Tp": -2.0}, r"parameter 'Tp': must be > 0"),
        ({"B2phi": -0.01}, r"parameter 'B2phi': must be >= 0"),
        ({"k1": "fast"}, r"parameter 'k1': must be a number"),
        ({"b1": float("nan")}, r"parameter 'b1': must be finite"),
    ],
)
def test_misspelt_or_non_physical_parameters_are_refused_naming_file_and_field(tmp_path, parameters, pattern):
    path = write(tmp_path, {"base": "feedback_33_220", "parameters": parameters})
    with pytest.raises(ParameterFileError, match=pattern) as info:
        load_params(path)
    assert str(path) in str(info.value)


def test_kc_may_have_either_sign_and_zero_terms_may_be_switched_off(tmp_path):
    p = load_params(write(tmp_path, {"base": "feedback_33_220", "parameters": {"kc": 0.3, "B2psi": 0.0, "T0": 0.0}}))
    assert (p.kc, p.B2psi, p.T0) == (0.3, 0.0, 0.0)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("parameters: [1, 2", "not valid YAML"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("parameter: {}\n", r"unknown key 'parameter' \(did you mean 'parameters'\?\)"),
        ("base: quanser\nparameters: {}\n", "unknown base 'quanser'"),
        ("base: feedback_33_220\nparameters: {}\neffects: {warp_drive: {}}\n", "unknown effect 'warp_drive'"),
    ],
)
def test_malformed_files_are_refused_with_the_reason(tmp_path, text, pattern):
    with pytest.raises(ParameterFileError, match=pattern):
        load_config(write(tmp_path, text))


def test_an_unreadable_file_is_named(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ParameterFileError, match=r"nope\.yaml: cannot read"):
        load_params(missing)


def test_dump_and_load_round_trip(tmp_path):
    cfg = ModelConfig(params=default_params().replace(I1=0.0712), name="mine")
    dump_config(cfg, tmp_path / "mine.yaml")
    back = load_config(tmp_path / "mine.yaml")
    assert back.params == cfg.params and back.name == "mine"
