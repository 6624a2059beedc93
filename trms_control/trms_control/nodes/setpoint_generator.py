"""Set-point generator node: profiles per axis, published in step with the plant.

On every ``trms/state`` message it publishes, stamped like that state, the set-point of each
configured axis on ``trms/setpoint/<axis>`` (``trms_interfaces/AxisSetpoint``), or, in
``open_loop`` mode, the rotor voltages of the ``main``/``tail`` profiles on ``trms/rotor_voltage``.
Profiles come from ``profile_file`` or ``profiles_yaml`` (see :mod:`trms_control.profiles`).
"""

from __future__ import annotations

from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from trms_control.profiles import profiles_from_mapping
from trms_interfaces.msg import AxisSetpoint, PlantState, RotorVoltage
from trms_sim.nodes.runtime import declare, run_node, seconds_from_stamp

QOS_DEPTH = 50
AXES = {"pitch": AxisSetpoint.AXIS_PITCH, "yaw": AxisSetpoint.AXIS_YAW}


class SetpointGenerator(Node):
    """Publishes profile values for each plant sample."""

    def __init__(self) -> None:
        super().__init__("trms_setpoint_generator")
        profile_file = declare(self, "profile_file", "", "YAML file of profiles per axis (or main/tail in open_loop mode)", read_only=True)
        profiles_yaml = declare(self, "profiles_yaml", "", "The profiles as inline YAML (when profile_file is empty)", read_only=True)
        self.mode = declare(self, "mode", "setpoint", "setpoint (AxisSetpoint per axis) or open_loop (RotorVoltage)", read_only=True)
        state_topic = declare(self, "state_topic", "trms/state", "Topic of the plant state", read_only=True)
        if self.mode not in ("setpoint", "open_loop"):
            raise ValueError(f"parameter mode: {self.mode!r} is not 'setpoint' or 'open_loop'")
        source = profile_file or "parameter profiles_yaml"
        text = Path(profile_file).read_text() if profile_file else profiles_yaml
        self.profiles = profiles_from_mapping(yaml.safe_load(text) or {}, source=source)
        wanted = {"main", "tail"} if self.mode == "open_loop" else set(AXES)
        stray = set(self.profiles) - wanted
        if stray:
            raise ValueError(f"{source}: {sorted(stray)} do not belong in {self.mode} mode (expected {sorted(wanted)})")
        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        if self.mode == "open_loop":
            self.cmd_pub = self.create_publisher(RotorVoltage, "trms/rotor_voltage", qos)
        else:
            self.sp_pubs = {a: self.create_publisher(AxisSetpoint, f"trms/setpoint/{a}", qos) for a in self.profiles}
        self.create_subscription(PlantState, state_topic, self._on_state, qos)

    def _on_state(self, msg: PlantState) -> None:
        t = seconds_from_stamp(msg.header.stamp)
        if self.mode == "open_loop":
            cmd = RotorVoltage()
            cmd.header.stamp = msg.header.stamp
            for name, bit in (("main", RotorVoltage.CHANNEL_MAIN), ("tail", RotorVoltage.CHANNEL_TAIL)):
                if name in self.profiles:
                    cmd.channels |= bit
                    setattr(cmd, f"u_{name}", float(self.profiles[name].value(t)))
            self.cmd_pub.publish(cmd)
            return
        for axis, pub in self.sp_pubs.items():
            sp = AxisSetpoint(axis=AXES[axis], value=float(self.profiles[axis].value(t)))
            sp.header.stamp = msg.header.stamp
            pub.publish(sp)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``setpoint_generator --ros-args -p profile_file:=profiles.yaml``."""
    return run_node(SetpointGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
