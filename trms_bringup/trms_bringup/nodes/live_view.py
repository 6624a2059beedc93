"""Live view node: the running graph in Foxglove over its WebSocket protocol (``foxglove-sdk``).

    trms launch sim --live-view            # then open Foxglove on ws://localhost:8765
    python -m trms_bringup.nodes.live_view --ros-args -p port:=8765

Serves the TRMS topics (``/trms/state``, ``/trms/rotor_voltage``, ``/trms/setpoint/pitch|yaw``,
``/trms/controller/pitch|yaw/status``, the link's ``/trms/link``) as JSON channels with their JSON schemas
(NaN as null), stamped with the
messages' header stamps, and the controllers' tunable parameters through the server's parameter
capability, as ``/trms_pitch_controller.kp`` and so on: a read asks the node's parameter service, a
write goes to the node's ``set_parameters`` and a refusal comes back as the unchanged value and an
error status naming the node's reason. ``/tf`` carries the beam's yaw and pitch joints
(``foxglove.FrameTransforms``) and the server hands out the beam's URDF at
``package://trms_bringup/urdf/trms.urdf``, so the 3D panel shows the beam move. Binds to 127.0.0.1
unless ``host`` says otherwise; a port in use stops the node at start with the reason.
A controller's warning (the link's loop delay past its loop's delay margin) or rest (past its limit)
becomes a server status (warning or error) every client shows until it clears.
``trms_bringup/data/foxglove_layout.json`` is a layout with the plots of pitch, yaw, set-points and voltages.
"""

from __future__ import annotations

import json
import math
import threading
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from trms_sim.nodes.runtime import declare, run_node, seconds_from_stamp

__all__ = ["LiveView", "TOPICS", "PARAMETER_NODES", "main"]

#: topic -> (message type, the fields served)
TOPICS = {
    "/trms/state": ("trms_interfaces/msg/PlantState", ("pitch", "pitch_rate", "yaw", "yaw_rate", "u_main", "u_tail", "tau_main",
                                                       "tau_tail", "flags")),
    "/trms/rotor_voltage": ("trms_interfaces/msg/RotorVoltage", ("channels", "u_main", "u_tail")),
    "/trms/setpoint/pitch": ("trms_interfaces/msg/AxisSetpoint", ("axis", "value")),
    "/trms/setpoint/yaw": ("trms_interfaces/msg/AxisSetpoint", ("axis", "value")),
    "/trms/controller/pitch/status": ("trms_interfaces/msg/ControllerStatus", ("mode", "setpoint", "measurement", "error", "output",
                                                                               "p_term", "i_term", "d_term", "ff_term", "saturated",
                                                                               "active", "reason", "loop_delay_s", "delay_margin_s",
                                                                               "warning")),
    "/trms/controller/yaw/status": ("trms_interfaces/msg/ControllerStatus", ("mode", "setpoint", "measurement", "error", "output",
                                                                             "p_term", "i_term", "d_term", "ff_term", "saturated",
                                                                             "active", "reason", "loop_delay_s", "delay_margin_s",
                                                                             "warning")),
    "/trms/link": ("trms_interfaces/msg/LinkStatus", ("measurement_age_s", "loop_delay_s", "protocol_version", "measurements",
                                                      "lost_measurements", "late_measurements", "bad_datagrams", "unauthenticated")),
}
#: nodes whose parameters the live view offers (Foxglove's Parameters panel)
PARAMETER_NODES = ("/trms_pitch_controller", "/trms_yaw_controller")
TUNABLE = ("kp", "ki", "kd", "lambda", "mu", "mode", "yaw_decoupling", "u_min", "u_max")


def _finite(v: Any) -> Any:
    """JSON has no NaN: a float that is not finite (a delay not known) is served as null."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _schema(msgtype: str, fields: tuple[str, ...], sample: Any) -> dict[str, Any]:
    props: dict[str, Any] = {"t": {"type": "number", "description": "header stamp, s"}}
    for f in fields:
        v = getattr(sample, f)
        kind = "boolean" if isinstance(v, bool) else "integer" if isinstance(v, int) else ["number", "null"] if isinstance(v, float) \
            else "string"
        props[f] = {"type": kind}
    return {"type": "object", "title": msgtype, "properties": props}


class LiveView(Node):
    """A Foxglove WebSocket server fed by the graph's topics; see the module docstring."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_live_view", **node_options)
        import foxglove

        from trms_identification.nodes.recorder import _ros_type

        host = declare(self, "host", "127.0.0.1", "Address the WebSocket server binds to (127.0.0.1: this machine only)", read_only=True)
        port = declare(self, "port", 8765, "WebSocket port (0: any free one, logged)", read_only=True, int_range=(0, 65535))
        self._lock = threading.Lock()
        self.channels: dict[str, Any] = {}
        self._alerts: dict[str, str] = {}  # status topic -> the alert shown for it (empty: none)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)  # matches reliable and best-effort publishers
        for topic, (msgtype, fields) in TOPICS.items():
            cls = _ros_type(msgtype)
            schema = foxglove.Schema(name=msgtype, encoding="jsonschema",
                                     data=json.dumps(_schema(msgtype, fields, cls())).encode())
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="json")
            self.create_subscription(cls, topic, self._forward(topic, fields), qos)
        from foxglove.channels import FrameTransformsChannel

        self.tf = FrameTransformsChannel("/tf")  # the beam's joints, for the 3D panel with the shipped URDF
        self._params = _ParameterBridge(self)
        from trms_bringup.foxglove_front import SubprotocolFront

        try:  # the SDK's server on loopback, behind a front that answers both names of the protocol (foxglove_front)
            self.server = foxglove.start_server(name="trms", host="127.0.0.1", port=0, server_listener=self._params,
                                                capabilities=[foxglove.Capability.Parameters], asset_handler=_asset)
        except Exception as exc:  # the SDK raises its own error
            raise ValueError(f"live view: cannot start the WebSocket server ({exc})") from None
        try:
            self.front = SubprotocolFront(host, port, self.server.port)
        except OSError as exc:
            self.server.stop()
            raise ValueError(f"live view: cannot serve on {host}:{port} ({exc})") from None
        self._params.server = self.server
        self.get_logger().info(f"live view on ws://{host}:{self.front.port} (open it in Foxglove or Lichtblick, subprotocol "
                               f"foxglove.sdk.v1 or foxglove.websocket.v1; parameters of {', '.join(PARAMETER_NODES)} in the "
                               "Parameters panel)")

    def _forward(self, topic: str, fields: tuple[str, ...]):
        channel = self.channels[topic]
        joints = topic == "/trms/state"

        status = topic.startswith("/trms/controller/")

        def cb(msg: Any) -> None:
            t = seconds_from_stamp(msg.header.stamp)
            data = {"t": t, **{f: _finite(getattr(msg, f)) for f in fields}}
            channel.log(data, log_time=int(t * 1e9))
            if status:
                self._alert(topic, msg)
            if joints:
                self.tf.log(frame_transforms(msg.pitch, msg.yaw, msg.header.stamp.sec, msg.header.stamp.nanosec), log_time=int(t * 1e9))
        return cb

    def _alert(self, topic: str, msg: Any) -> None:
        """A controller's warning (the link's delay past its loop's margin) or its rest on the link, as the server's status:
        Foxglove shows it to every client until it clears."""
        rest = not msg.active and "loop delay" in msg.reason
        text = msg.reason if rest else msg.warning
        if text == self._alerts.get(topic, ""):
            return
        axis = topic.split("/")[3]
        if text:
            import foxglove

            level = foxglove.StatusLevel.Error if rest else foxglove.StatusLevel.Warning
            self.server.publish_status(f"{axis} controller: {text}", level, f"link-{axis}")
        else:
            self.server.remove_status([f"link-{axis}"])
        self._alerts[topic] = text

    def destroy_node(self) -> None:
        self.front.stop()
        self.server.stop()
        self._params.close()
        super().destroy_node()


URDF_URI = "package://trms_bringup/urdf/trms.urdf"


def _asset(uri: str) -> bytes | None:
    """The server's assets: the beam's URDF (Foxglove's 3D panel: add a URDF layer with URDF_URI)."""
    if uri == URDF_URI:
        from importlib import resources

        return (resources.files("trms_bringup") / "data" / "trms.urdf").read_bytes()
    return None


def joint_rotations(pitch_rad: float, yaw_rad: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Quaternions (x, y, z, w) of the URDF's joints: yaw about z, pitch about -y (positive pitch lifts the main rotor at +x)."""
    import math

    return ((0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)), (0.0, -math.sin(pitch_rad / 2), 0.0, math.cos(pitch_rad / 2)))


def frame_transforms(pitch_rad: float, yaw_rad: float, sec: int, nanosec: int) -> Any:
    """world -> yaw_link (0.5 m up the tower) -> beam, as the URDF's joints (a ``foxglove.FrameTransforms``)."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    ts = Timestamp(sec=sec, nsec=nanosec)
    (yx, yy, yz, yw), (px, py, pz, pw) = joint_rotations(pitch_rad, yaw_rad)
    yaw = FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="yaw_link", translation=Vector3(x=0.0, y=0.0, z=0.5),
                         rotation=Quaternion(x=yx, y=yy, z=yz, w=yw))
    beam = FrameTransform(timestamp=ts, parent_frame_id="yaw_link", child_frame_id="beam", translation=Vector3(x=0.0, y=0.0, z=0.0),
                          rotation=Quaternion(x=px, y=py, z=pz, w=pw))
    return FrameTransforms(transforms=[yaw, beam])


class _ParameterBridge:
    """The server's parameter requests as calls to the nodes' parameter services (in its own rclpy node)."""

    def __init__(self, owner: LiveView) -> None:
        import rclpy

        self.owner = owner
        self.server: Any = None
        self.lock = threading.Lock()
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, args=[], domain_id=_domain(owner))  # not the process's --ros-args (they rename the live view)
        self.node = rclpy.create_node("trms_live_view_parameters", context=self.ctx, use_global_arguments=False)

    def close(self) -> None:
        self.node.destroy_node()
        self.ctx.try_shutdown()

    @staticmethod
    def _split(name: str) -> tuple[str, str]:
        node, _, param = name.rpartition(".")
        return node, param

    def on_get_parameters(self, client: Any, param_names: list[str], request_id: str | None = None) -> list[Any]:
        import foxglove

        from trms_bringup.scripting import get_parameters

        wanted = param_names or [f"{n}.{p}" for n in PARAMETER_NODES for p in TUNABLE]
        out = []
        with self.lock:
            by_node: dict[str, list[str]] = {}
            for name in wanted:
                node, param = self._split(name)
                if node in PARAMETER_NODES:
                    by_node.setdefault(node, []).append(param)
            for node, params in by_node.items():
                try:
                    values = get_parameters(self.node, node, params, timeout_s=2.0)
                except TimeoutError:
                    continue  # that controller is not running
                for p, v in values.items():
                    if v is not None:
                        out.append(foxglove.Parameter(f"{node}.{p}", value=v))
        return out

    def on_set_parameters(self, client: Any, parameters: list[Any], request_id: str | None = None) -> list[Any]:
        import foxglove

        from trms_bringup.scripting import get_parameters, set_parameters

        out = []
        with self.lock:
            for p in parameters:
                node, param = self._split(p.name)
                if node not in PARAMETER_NODES:
                    self._status(f"{p.name}: not a parameter of {', '.join(PARAMETER_NODES)}", request_id)
                    continue
                value = p.get_value() if hasattr(p, "get_value") else p.value
                try:
                    current = get_parameters(self.node, node, [param], timeout_s=2.0)[param]
                    if isinstance(current, float) and isinstance(value, int | float) and not isinstance(value, bool):
                        value = float(value)  # Foxglove sends 2 for 2.0
                    [result] = set_parameters(self.node, node, {param: value}, timeout_s=2.0)
                    now = get_parameters(self.node, node, [param], timeout_s=2.0)[param]
                except TimeoutError:
                    self._status(f"{node} is not running", request_id)
                    continue
                except (TypeError, ValueError) as exc:
                    self._status(f"{p.name}: {exc}", request_id)
                    continue
                if not result.successful:
                    self._status(f"{p.name} = {value!r} refused by {node}: {result.reason}", request_id)
                out.append(foxglove.Parameter(p.name, value=now))
        return out

    def _status(self, message: str, request_id: str | None) -> None:
        import foxglove

        self.owner.get_logger().warning(f"live view: {message}")
        if self.server is not None:
            self.server.publish_status(message, foxglove.StatusLevel.Error, request_id)


def _domain(node: Node) -> int:
    return node.context.get_domain_id()


NODE_CLASS = LiveView


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m trms_bringup.nodes.live_view --ros-args -p port:=8765``."""
    return run_node(LiveView, args)


if __name__ == "__main__":
    raise SystemExit(main())
