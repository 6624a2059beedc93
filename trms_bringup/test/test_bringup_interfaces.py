"""The generated declarations file and the node table of docs/nodes.md match what the nodes declare now."""

from __future__ import annotations

from pathlib import Path

from trms_bringup.interfaces import TABLE_BEGIN, TABLE_END, introspect, load_interfaces, render_table

NODES_PAGE = Path(__file__).resolve().parents[2] / "docs" / "nodes.md"


def test_interfaces_file_matches_the_nodes_declarations():
    found = introspect()  # every node of the description, instantiated here
    assert found == load_interfaces(), "stale: python -m trms_bringup.interfaces --write --page docs/nodes.md"
    assert found["trms_pitch_controller"]["parameters"]["kp"]["type"] == "double"
    assert any(p["topic"] == "/trms/state" for p in found["trms_simulator"]["publishers"])


def test_the_node_table_is_the_generated_one():
    text = NODES_PAGE.read_text()
    assert TABLE_BEGIN in text and TABLE_END in text
    table = text[text.index(TABLE_BEGIN):text.index(TABLE_END) + len(TABLE_END)]
    assert table == render_table(load_interfaces()), "stale: python -m trms_bringup.interfaces --page docs/nodes.md"
    for name in ("/trms_simulator", "/trms_pitch_controller", "/trms_yaw_controller", "/trms_setpoint_generator", "/trms_recorder"):
        assert f"`{name}`" in table
