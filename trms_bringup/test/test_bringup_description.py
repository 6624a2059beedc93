"""The graph description: configurations, overrides, checks, launch files and the generated node table."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from trms_bringup.graph import (
    LAUNCH_DIR,
    PARAMS_DIR,
    GraphError,
    check_value,
    launch_file_text,
    load_description,
    params_in_file,
    parse_set,
    resolve,
)
from trms_bringup.interfaces import load_interfaces

ROOT = Path(__file__).resolve().parents[2]
CONFIGURATIONS = ("sim", "sim_lockstep", "hil", "rig", "replay", "open_loop")
NODE_NAMES = {"simulator": "trms_simulator", "pitch_controller": "trms_pitch_controller", "yaw_controller": "trms_yaw_controller",
              "setpoint_generator": "trms_setpoint_generator", "recorder": "trms_recorder"}


def _console_scripts(package: str) -> set[str]:
    text = (ROOT / package / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+) = [\w.]+:\w+"', text))


def test_every_shipped_configuration_resolves_with_the_demo_node_names():
    desc = load_description()
    assert set(CONFIGURATIONS) <= set(desc.configurations)
    for key, name in NODE_NAMES.items():
        assert desc.nodes[key].name == name
    for name in CONFIGURATIONS:
        sets = ["trms_player.bag_path=some_bag"] if name == "replay" else []
        plan = resolve(desc, name, sets, load_interfaces())
        assert plan.nodes, name
        for n in plan.nodes:
            assert all(f.is_file() for f in n.params_files)


def test_real_time_and_lockstep_configurations_differ_where_they_must():
    desc = load_description()
    sim = {n.decl.key: n.parameters() for n in resolve(desc, "sim").nodes}
    lock = {n.decl.key: n.parameters() for n in resolve(desc, "sim_lockstep").nodes}
    assert sim["simulator"]["clock_mode"] == "real_time" and lock["simulator"]["clock_mode"] == "simulated"
    assert lock["pitch_controller"]["sync_setpoint"] is True and "sync_setpoint" not in sim["pitch_controller"]
    assert sim["setpoint_generator"]["relative_time"] is True  # wall-clock stamps: times from the first state
    assert resolve(desc, "sim_lockstep").composed and not resolve(desc, "sim_lockstep", processes=True).composed


def test_set_overrides_later_files_and_is_type_checked():
    desc, ifaces = load_description(), load_interfaces()
    plan = resolve(desc, "sim", ["trms_pitch_controller.kp=2", "/trms_simulator.lockstep_channels=[main]"], ifaces)
    params = {n.decl.name: n.parameters() for n in plan.nodes}
    assert params["trms_pitch_controller"]["kp"] == 2.0 and isinstance(params["trms_pitch_controller"]["kp"], float)
    assert params["trms_simulator"]["lockstep_channels"] == ["main"]
    assert params["trms_pitch_controller"]["ki"] == params_in_file(PARAMS_DIR / "pitch_controller.yaml", "trms_pitch_controller")["ki"]


@pytest.mark.parametrize(("config", "sets", "message"), [
    ("simx", [], "one of sim, sim_lockstep, hil, rig, replay, open_loop"),
    ("sim", ["trms_nobody.kp=1"], "its nodes are /trms_simulator"),
    ("sim", ["trms_pitch_controller.kq=1"], "its parameters are axis"),
    ("sim", ["trms_pitch_controller.kp=fast"], "parameter 'kp' is double"),
    ("sim", ["trms_pitch_controller.pitch_trim=1"], "parameter 'pitch_trim' is bool"),
    ("sim", ["kp=1"], "expected NODE.PARAM=VALUE"),
    ("replay", [], "needs trms_player.bag_path"),
    ("open_loop", ["trms_pitch_controller.kp=1"], "not in configuration 'open_loop'"),
])
def test_bad_input_is_refused_with_the_valid_choices(config, sets, message):
    with pytest.raises(GraphError, match=re.escape(message)):
        resolve(load_description(), config, sets, load_interfaces())


def test_parse_set_reads_values_as_yaml():
    assert parse_set("trms_simulator.lockstep_channels=[main, tail]") == ("trms_simulator", "lockstep_channels", ["main", "tail"])
    assert parse_set("/trms_pitch_controller.mode=fopid") == ("trms_pitch_controller", "mode", "fopid")
    assert check_value("trms_simulator", "rate_hz", 200, load_interfaces()) == 200.0


def test_hil_emulator_port_follows_the_bridge_parameter():
    plan = resolve(load_description(), "hil", ["trms_bridge.rig_port=5711"], load_interfaces())
    [(proc, args)] = plan.processes
    assert proc.key == "rig_emulator" and args[args.index("--port") + 1] == "5711"


def test_launch_files_are_generated_parse_and_name_only_what_exists():
    desc = load_description()
    scripts = {pkg: _console_scripts(pkg) for pkg in ("trms_sim", "trms_control", "trms_identification", "trms_bringup")}
    for name in desc.configurations:
        path = LAUNCH_DIR / f"{name}.launch.py"
        text = path.read_text()
        assert text == launch_file_text(desc, name), f"{path} is stale: python -m trms_bringup.graph --launch"
        tree = ast.parse(text)
        assert any(isinstance(f, ast.FunctionDef) and f.name == "generate_launch_description" for f in tree.body)
        calls = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") in ("Node", "ExecuteProcess")]
        nodes = [c for c in calls if c.func.id == "Node"]
        assert len(nodes) == len(desc.configurations[name].nodes)
        for c in nodes:
            kw = {k.arg: k.value for k in c.keywords}
            pkg, exe = ast.literal_eval(kw["package"]), ast.literal_eval(kw["executable"])
            assert exe in scripts[pkg], f"{path}: {pkg} has no executable {exe}"
            for p in kw["parameters"].elts:
                assert (PARAMS_DIR / ast.literal_eval(p.args[1])).is_file()
        for c in calls:
            if c.func.id == "ExecuteProcess":
                cmd = ast.literal_eval({k.arg: k.value for k in c.keywords}["cmd"])
                assert any(cmd[0] in s for s in scripts.values())


def test_launch_files_and_parameter_files_are_installed_by_setup():
    cfg = (ROOT / "trms_bringup" / "setup.py").read_text()
    assert '"launch/*.launch.py"' in cfg and '"/config/params"' in cfg and '"data/params/*.yaml"' in cfg
