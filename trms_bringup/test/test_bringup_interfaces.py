"""The generated declarations file and the README's node table match what the nodes declare now."""

from __future__ import annotations

from pathlib import Path

from trms_bringup.interfaces import TABLE_BEGIN, TABLE_END, introspect, load_interfaces, render_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_interfaces_file_matches_the_nodes_declarations():
    found = introspect()  # every node of the description, instantiated here
    assert found == load_interfaces(), "stale: python -m trms_bringup.interfaces --write --readme README.md"
    assert found["trms_pitch_controller"]["parameters"]["kp"]["type"] == "double"
    assert any(p["topic"] == "/trms/state" for p in found["trms_simulator"]["publishers"])


def test_readme_node_table_is_the_generated_one():
    text = README.read_text()
    assert TABLE_BEGIN in text and TABLE_END in text
    table = text[text.index(TABLE_BEGIN):text.index(TABLE_END) + len(TABLE_END)]
    assert table == render_table(load_interfaces()), "stale: python -m trms_bringup.interfaces --readme README.md"
    for name in ("/trms_simulator", "/trms_pitch_controller", "/trms_yaw_controller", "/trms_setpoint_generator", "/trms_recorder"):
        assert f"`{name}`" in table
