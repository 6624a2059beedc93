"""Controller node, one per axis: IOPID or FOPID from the plant state and the axis set-point.

Subscribes to ``trms/state`` and ``trms/setpoint/<axis>``; publishes its channel of
``trms/rotor_voltage`` (pitch -> main, yaw -> tail), stamped like the state it answers (so it
follows the simulator's lock-step), and ``trms/controller/<axis>/status``. With ``sync_setpoint``
(lock-step runs) it waits for the set-point stamped like the state, so runs are deterministic.

Every setting is a ROS parameter, changeable while running (``ros2 param set``); a change is
validated as a whole (:class:`trms_control.controller.ControllerConfig`), refused with the reason
when invalid, and applied bumplessly when valid, so the parameter server and the running
controller never disagree. A state with NaN, a late or out-of-order state is skipped and counted
(the last command is repeated for its stamp); with no state for ``data_timeout_s`` the node
outputs 0 V and says why in its status, and starts afresh when good data returns.

The link (on the rig): the node knows the delay margin of the loop it runs (the linearised loop's
phase margin over its crossover, :mod:`trms_control.margins`, computed again in the background when
the gains change) and compares it with the loop delay the hardware bridge reports on ``trms/link``.
Past the margin its status carries a ``warning`` (and the log says it once); past ``delay_limit_s`` it
rests its rotor (0 V, status inactive with the reason) until the delay has been within the margin for
2 s, and then starts afresh. Without a bridge (the simulator) there is no link and nothing to check.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from trms_control.controller import ControllerConfig, ControllerConfigError, PIDController
from trms_control.margins import DelayGuard, loop_margins
from trms_interfaces.msg import AxisSetpoint, ControllerStatus, LinkStatus, PlantState, RotorVoltage
from trms_sim.errors import TrmsSimError
from trms_sim.nodes.runtime import declare, publisher_qos, run_node, seconds_from_stamp, stamp_key
from trms_sim.params import load_params

QOS_DEPTH = 50

#: ROS parameter -> ControllerConfig field, with the default and a description.
TUNABLE: dict[str, tuple[str, Any, str]] = {
    "mode": ("mode", "iopid", "iopid (lambda = mu = 1 exactly) or fopid"),
    "kp": ("kp", 0.0, "Proportional gain, V/rad"),
    "ki": ("ki", 0.0, "Integral gain, V/(rad s^lambda)"),
    "kd": ("kd", 0.0, "Derivative gain, V s^mu/rad"),
    "lambda": ("lam", 1.0, "Integral order, in (0, 2]"),
    "mu": ("mu", 1.0, "Derivative order, in (0, 2]"),
    "band_low_rad_s": ("wb", 1e-3, "Lower edge of the Oustaloup band, rad/s"),
    "band_high_rad_s": ("wh", 1e3, "Upper edge of the Oustaloup band, rad/s"),
    "approximation_order": ("order", 5, "Oustaloup order N (2N+1 zero/pole pairs)"),
    "approximation_method": ("method", "oustaloup", "oustaloup or refined"),
    "sample_time_s": ("dt", 0.01, "Controller sample time, s"),
    "u_min": ("u_min", -2.5, "Lower output limit, V"),
    "u_max": ("u_max", 2.5, "Upper output limit, V"),
    "antiwindup_strategy": ("antiwindup", "back_calculation", "back_calculation, conditional_integration or none"),
    "tracking_time_constant_s": ("tracking_tf", 0.0, "Back-calculation time constant, s (0 = sqrt(Ti Td))"),
    "derivative_filter_tf_s": ("d_filter_tf", 0.01, "Derivative filter time constant, s"),
    "derivative_on_measurement": ("derivative_on_measurement", True, "Derivative acts on -measurement instead of the error"),
    "pitch_trim": ("pitch_trim", False, "Feed-forward of the static voltage that holds the pitch set-point"),
    "yaw_decoupling": ("yaw_decoupling", 0.0, "Feed-forward -k * u_main on the tail channel, V/V"),
}


def config_from_params(values: dict[str, Any], trim_params: tuple | None) -> ControllerConfig:
    """The one conversion from ROS parameter values to a validated controller configuration."""
    kwargs = {TUNABLE[name][0]: value for name, value in values.items() if name in TUNABLE}
    return ControllerConfig(trim_params=trim_params, **kwargs)


class ControllerNode(Node):
    """ROS shell around :class:`trms_control.controller.PIDController`."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_controller", **node_options)  # options: e.g. cli_args in a container
        self.axis = declare(self, "axis", "pitch", "pitch (drives the main rotor) or yaw (drives the tail rotor)", read_only=True)
        if self.axis not in ("pitch", "yaw"):
            raise ValueError(f"parameter axis: {self.axis!r} is not 'pitch' or 'yaw'")
        model_file = declare(self, "model_file", "", "Model parameter file for the pitch trim (empty: Feedback 33-220)", read_only=True)
        self.sync = declare(self, "sync_setpoint", False, "Wait for the set-point stamped like each state (lock-step runs)", read_only=True)
        self.data_timeout_s = declare(self, "data_timeout_s", 0.5, "No state for this long (s): output 0 V", float_range=(0.001, 3600.0))
        self.setpoint = declare(self, "initial_setpoint", 0.0, "Set-point before the first AxisSetpoint arrives, rad", read_only=True)
        self.values = {name: declare(self, name, default, desc) for name, (_, default, desc) in TUNABLE.items()}
        try:
            p = load_params(model_file or None)
        except TrmsSimError as exc:
            raise ValueError(f"parameter model_file: {exc}") from None
        self.trim_params = (p.a1, p.b1, p.Mg, p.k1, p.T10)
        self.model = p
        self.controller = PIDController(config_from_params(self.values, self.trim_params))  # ControllerConfigError names the field
        self.delay_limit_s = declare(self, "delay_limit_s", 0.25, "A link whose loop delay is past this (s) rests the rotor",
                                     float_range=(0.001, 60.0))
        self.delay_margin_s = math.nan
        self.guard = DelayGuard(math.inf, self.delay_limit_s)
        self._margin_for: ControllerConfig | None = None
        self._update_margin(self.controller.config, wait=True)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.channel = RotorVoltage.CHANNEL_MAIN if self.axis == "pitch" else RotorVoltage.CHANNEL_TAIL
        self.cmd_pub = self.create_publisher(RotorVoltage, "trms/rotor_voltage", publisher_qos())
        self._cmd = RotorVoltage(channels=self.channel)
        self._status = ControllerStatus(axis=0 if self.axis == "pitch" else 1)
        self.status_pub = self.create_publisher(ControllerStatus, f"trms/controller/{self.axis}/status", publisher_qos())
        self.create_subscription(PlantState, "trms/state", self._on_state, qos)
        self.create_subscription(AxisSetpoint, f"trms/setpoint/{self.axis}", self._on_setpoint, qos)
        self.create_subscription(LinkStatus, "trms/link", self._on_link, qos)
        self.create_timer(0.05, self._on_watchdog)
        c = self.controller.config
        orders = f" lambda={c.lam:g} mu={c.mu:g}" if c.mode == "fopid" else ""
        self.get_logger().info(f"{c.mode.upper()} on {self.axis} ({'main' if self.axis == 'pitch' else 'tail'} rotor): "
                               f"kp={c.kp:g} ki={c.ki:g} kd={c.kd:g}{orders}")
        self.skipped = 0
        self._last_key = -1
        self._last_status: ControllerStatus | None = None
        self._last_u = 0.0
        self._last_wall = None
        self._timed_out = False
        self._pending: dict[int, PlantState] = {}
        self._setpoints: dict[int, float] = {}

    # --- parameters ---------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        proposed = dict(self.values)
        for p in params:
            if p.name in ("data_timeout_s", "delay_limit_s"):
                if not isinstance(p.value, float) or not p.value > 0:
                    return SetParametersResult(successful=False, reason=f"{p.name} must be a positive float, got {p.value!r}")
            elif p.name in TUNABLE:
                proposed[p.name] = p.value
        try:
            config = config_from_params(proposed, self.trim_params)
        except (ControllerConfigError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for p in params:
            if p.name == "data_timeout_s":
                self.data_timeout_s = p.value
            elif p.name == "delay_limit_s":
                self.delay_limit_s = self.guard.limit_s = p.value
        if proposed != self.values:
            changed = ", ".join(f"{k} {self.values[k]!r} -> {v!r}" for k, v in proposed.items() if self.values[k] != v)
            self.values = proposed
            self.controller.configure(config)
            self.get_logger().info(f"changed (bumpless): {changed}")
            self._update_margin(config)
        return SetParametersResult(successful=True)

    def _update_margin(self, config: ControllerConfig, wait: bool = False) -> None:
        """The loop's delay margin for ``config``, in a thread (tens of ms: not in the loop's way)."""
        self._margin_for = config
        op = self.setpoint if self.axis == "pitch" else 0.0

        def work() -> None:
            try:
                dm = loop_margins(config, self.axis, self.model, op).delay_margin_s
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                self.get_logger().warning(f"no delay margin for these gains ({exc}): the link's delay is not checked")
                dm = math.nan
            if self._margin_for is config:  # not superseded by a newer change meanwhile
                self.delay_margin_s = dm
                self.guard.margin_s = dm if math.isfinite(dm) else math.inf
                self.get_logger().info(f"delay margin of the {self.axis} loop: {dm * 1e3:.0f} ms")

        if wait:
            work()
        else:
            threading.Thread(target=work, name="trms_delay_margin", daemon=True).start()

    def _on_link(self, msg: LinkStatus) -> None:
        before = self.guard.state.level
        state = self.guard.update(msg.loop_delay_s, time.monotonic())
        if state.level != before:
            log = self.get_logger()
            if state.level == "ok":
                log.info(f"the link's loop delay is {self.guard.delay_s * 1e3:.0f} ms, within the delay margin again"
                         + ("; starting afresh" if before == "rest" else ""))
                if before == "rest":
                    self.controller.reset()
            elif state.level == "rest":
                log.error(state.reason)
            else:
                log.warning(state.reason)

    # --- data -----------------------------------------------------------------------------------
    def _on_setpoint(self, msg: AxisSetpoint) -> None:
        if not math.isfinite(msg.value):
            self.skipped += 1
            return
        if not self.sync:
            self.setpoint = msg.value
            return
        key = stamp_key(msg.header.stamp)
        self._setpoints[key] = msg.value
        if key in self._pending:
            self._process(self._pending.pop(key), msg.value)

    def _on_state(self, msg: PlantState) -> None:
        key = stamp_key(msg.header.stamp)
        if key == self._last_key:  # re-published sample (a held or paused plant): repeat the answer, do not advance
            self._last_wall = time.monotonic()  # the plant is there: no data timeout
            self._publish_command(msg, self._last_u)
            if self._last_status is not None:
                self.status_pub.publish(self._last_status)
            return
        y = msg.pitch if self.axis == "pitch" else msg.yaw
        if key < self._last_key or not (math.isfinite(y) and math.isfinite(msg.u_main)):
            self.skipped += 1
            self._publish_command(msg, self._last_u)  # hold, so a lock-step loop goes on
            return
        if not self.sync:
            self._process(msg, self.setpoint)
        elif key in self._setpoints:
            self._process(msg, self._setpoints.pop(key))
        else:
            self._pending[key] = msg

    def _process(self, msg: PlantState, setpoint: float) -> None:
        key = stamp_key(msg.header.stamp)
        t = seconds_from_stamp(msg.header.stamp)
        if self._last_key >= 0 and t - self._last_key * 1e-9 > self.data_timeout_s + 1e-9:
            self._timed_out = True  # a gap in plant time: start afresh
        if self._timed_out:
            self.controller.reset()
            self._timed_out = False
        self._last_key = key
        self._last_wall = time.monotonic()
        for store in (self._pending, self._setpoints):
            for k in [k for k in store if k <= key]:
                del store[k]
        y = msg.pitch if self.axis == "pitch" else msg.yaw
        if self.guard.state.level == "rest":  # the link is too slow for this loop: the rotor rests, the law waits
            self.controller.reset()
            self._last_u = 0.0
            self._publish_command(msg, 0.0)
            self._publish_status(msg, setpoint, y, None, active=False, reason=self.guard.state.reason)
            return
        out = self.controller.update(setpoint, y, u_main=msg.u_main)
        self._last_u = out.u
        self._publish_command(msg, out.u)
        self._publish_status(msg, setpoint, y, out, active=True, reason="")

    def _on_watchdog(self) -> None:
        if self._last_wall is None or self._timed_out:
            return
        if time.monotonic() - self._last_wall > self.data_timeout_s:
            self._timed_out = True
            self._last_u = 0.0
            cmd = RotorVoltage(channels=self.channel)
            cmd.header.stamp = self.get_clock().now().to_msg()
            self.cmd_pub.publish(cmd)
            status = ControllerStatus(axis=0 if self.axis == "pitch" else 1, mode=str(self.controller.config.mode),
                                      active=False, skipped_samples=self.skipped,
                                      reason=f"no plant state for {self.data_timeout_s:g} s: holding 0 V",
                                      loop_delay_s=self.guard.delay_s, delay_margin_s=self.delay_margin_s)
            status.header.stamp = cmd.header.stamp
            self.status_pub.publish(status)
            self.get_logger().warning(status.reason)

    # --- output ---------------------------------------------------------------------------------
    def _publish_command(self, state: PlantState, u: float) -> None:
        cmd = self._cmd  # one message object, filled anew (publish serialises it at once)
        cmd.header.stamp = state.header.stamp
        if self.axis == "pitch":
            cmd.u_main = float(u)
        else:
            cmd.u_tail = float(u)
        self.cmd_pub.publish(cmd)

    def _publish_status(self, state: PlantState, setpoint: float, y: float, out, *, active: bool, reason: str) -> None:
        s = self._status  # one message object, filled anew; also what a re-published sample is answered with
        s.mode, s.setpoint, s.measurement = str(self.controller.config.mode), float(setpoint), float(y)
        if out is None:  # at rest: nothing computed
            s.error, s.output, s.output_unsaturated = float(setpoint - y), 0.0, 0.0
            s.p_term = s.i_term = s.d_term = s.ff_term = 0.0
            s.saturated = False
        else:
            s.error, s.output, s.output_unsaturated = float(out.error), float(out.u), float(out.u_unsaturated)
            s.p_term, s.i_term, s.d_term, s.ff_term = float(out.p), float(out.i), float(out.d), float(out.ff)
            s.saturated = bool(out.saturated)
        s.active, s.reason, s.skipped_samples = active, reason, self.skipped
        s.loop_delay_s, s.delay_margin_s = self.guard.delay_s, self.delay_margin_s
        s.warning = self.guard.state.reason if self.guard.state.level == "warning" else ""
        s.header.stamp = state.header.stamp
        self.status_pub.publish(s)
        self._last_status = s


NODE_CLASS = ControllerNode  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``controller --ros-args --params-file pitch.yaml``."""
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
