"""Set-point generator node: profiles per axis, published in step with the plant.

On every ``trms/state`` message it publishes, stamped like that state, the set-point of each
configured axis on ``trms/setpoint/<axis>`` (``trms_interfaces/AxisSetpoint``), or, in
``open_loop`` mode, the rotor voltages of the ``main``/``tail`` profiles on ``trms/rotor_voltage``.
Profiles come from ``profile_file`` or ``profiles_yaml`` (see :mod:`trms_control.profiles`); both
can be changed while running. A bad definition never stops the node: at start-up it logs the
field and publishes nothing until a valid one is set; at run time it is refused with the reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from trms_control.profiles import profiles_from_mapping
from trms_interfaces.msg import AxisSetpoint, PlantState, RotorVoltage
from trms_sim.nodes.runtime import declare, publisher_qos, run_node, seconds_from_stamp

QOS_DEPTH = 50
AXES = {"pitch": AxisSetpoint.AXIS_PITCH, "yaw": AxisSetpoint.AXIS_YAW}


class SetpointGenerator(Node):
    """Publishes profile values for each plant sample."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_setpoint_generator", **node_options)  # options: e.g. cli_args in a container
        profile_file = declare(self, "profile_file", "", "YAML file of profiles per axis (or main/tail in open_loop mode)")
        profiles_yaml = declare(self, "profiles_yaml", "", "The profiles as inline YAML (when profile_file is empty)")
        self.mode = declare(self, "mode", "setpoint", "setpoint (AxisSetpoint per axis) or open_loop (RotorVoltage)", read_only=True)
        state_topic = declare(self, "state_topic", "trms/state", "Topic of the plant state", read_only=True)
        self.relative_time = declare(self, "relative_time", False,
                                     "Profile times count from the first state heard (real time: states carry wall-clock stamps); "
                                     "false: from stamp 0 (plant time)", read_only=True)
        self._origin_s: float | None = None
        if self.mode not in ("setpoint", "open_loop"):
            raise ValueError(f"parameter mode: {self.mode!r} is not 'setpoint' or 'open_loop'")
        self._sources = {"profile_file": profile_file, "profiles_yaml": profiles_yaml}
        self.profiles: dict = {}
        try:
            self.profiles = self._load(profile_file, profiles_yaml)
        except ValueError as exc:
            self.get_logger().error(f"no profiles loaded: {exc}; set a valid profile_file or profiles_yaml")
        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.cmd_pub = self.create_publisher(RotorVoltage, "trms/rotor_voltage", publisher_qos()) if self.mode == "open_loop" else None
        self.sp_pubs = {a: self.create_publisher(AxisSetpoint, f"trms/setpoint/{a}", publisher_qos()) for a in AXES}
        self._sp_msgs = {a: AxisSetpoint(axis=code) for a, code in AXES.items()}
        self.create_subscription(PlantState, state_topic, self._on_state, qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _load(self, profile_file: str, profiles_yaml: str) -> dict:
        """Profiles from the file (if given) or the inline YAML; ValueError names the source and field."""
        source = profile_file or "parameter profiles_yaml"
        try:
            text = Path(profile_file).read_text() if profile_file else profiles_yaml
            spec = yaml.safe_load(text) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{source}: cannot read profiles ({exc})") from None
        if not isinstance(spec, dict):
            raise ValueError(f"{source}: expected a mapping of axis: profile")
        profiles = profiles_from_mapping(spec, source=source)
        wanted = {"main", "tail"} if self.mode == "open_loop" else set(AXES)
        stray = set(profiles) - wanted
        if stray:
            raise ValueError(f"{source}: {sorted(stray)} do not belong in {self.mode} mode (expected {sorted(wanted)})")
        return profiles

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        sources = dict(self._sources)
        for p in params:
            if p.name in sources:
                sources[p.name] = str(p.value)
        if sources == self._sources:
            return SetParametersResult(successful=True)
        try:
            profiles = self._load(sources["profile_file"], sources["profiles_yaml"])
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._sources, self.profiles = sources, profiles
        return SetParametersResult(successful=True)

    def _on_state(self, msg: PlantState) -> None:
        if not self.profiles:
            return
        t = seconds_from_stamp(msg.header.stamp)
        if self.relative_time:
            if self._origin_s is None or t < self._origin_s:  # the first state, or the plant was reset
                self._origin_s = t
            t -= self._origin_s
        if self.mode == "open_loop":
            cmd = RotorVoltage()
            cmd.header.stamp = msg.header.stamp
            for name, bit in (("main", RotorVoltage.CHANNEL_MAIN), ("tail", RotorVoltage.CHANNEL_TAIL)):
                if name in self.profiles:
                    cmd.channels |= bit
                    setattr(cmd, f"u_{name}", float(self.profiles[name].value(t)))
            self.cmd_pub.publish(cmd)
            return
        for axis, profile in self.profiles.items():
            sp = self._sp_msgs[axis]  # one message object per axis, filled anew (publish serialises it at once)
            sp.value = float(profile.value(t))
            sp.header.stamp = msg.header.stamp
            self.sp_pubs[axis].publish(sp)


NODE_CLASS = SetpointGenerator  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``setpoint_generator --ros-args -p profile_file:=profiles.yaml``."""
    return run_node(SetpointGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
