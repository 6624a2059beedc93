"""Simulator node: the TRMS model behind the same topics as the real plant.

Subscribes to ``trms/rotor_voltage`` (trms_interfaces/RotorVoltage), publishes ``trms/state``
(trms_interfaces/PlantState) every sample period, offers ``~/reset`` (trms_interfaces/ResetSim).

Clock modes (parameter ``clock_mode``):

- ``real_time``: a wall-clock timer advances the plant every period; stamps are the node's clock.
  The node times its loop (:class:`trms_sim.timing.LoopTiming`): from publishing a state to the
  arrival of the commands stamped like it on every channel of ``lockstep_channels``, and the
  periods its timer missed; logged every ``timing_report_s`` and at the end.
- ``simulated``: the node publishes ``/clock`` and runs in lock-step: the state at plant time t_k
  is published stamped t_k, and the plant advances to t_{k+1} only when a command stamped t_k
  has arrived on every channel of ``lockstep_channels`` (or after ``lockstep_timeout_s`` of wall
  time, which is counted and flagged). The same commands give the same run, bit for bit.
  Until the first command arrives the node re-publishes the initial state, so late joiners
  get it.
"""

from __future__ import annotations

import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from trms_interfaces.msg import PlantState, RotorVoltage
from trms_interfaces.srv import ResetSim
from trms_sim.errors import TrmsSimError
from trms_sim.nodes.runtime import declare, publisher_qos, run_node, seconds_from_stamp, stamp_from_seconds, stamp_key
from trms_sim.params import load_config
from trms_sim.plant import CHANNELS, CommandGate, PlantSimulator, Reading
from trms_sim.timing import LoopTiming

QOS_DEPTH = 50
CLOCK_MODES = ("real_time", "simulated")
STARTUP_REPUBLISH_S = 0.2  # wall-clock period of re-publishing the initial state before the first command


class SimulatorNode(Node):
    """ROS shell around :class:`trms_sim.plant.PlantSimulator`."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_simulator", **node_options)  # options: e.g. cli_args in a container
        model_file = declare(
            self, "model_file", "",
            "Model parameter file (YAML); empty = Feedback 33-220 defaults. A change reloads the model and resets the run",
        )
        rate_hz = declare(
            self, "rate_hz", 100.0,
            "Sample (publish) rate, Hz",
            read_only=True, float_range=(1.0, 10000.0),
        )
        substeps = declare(
            self, "substeps", 1,
            "RK4 steps per sample period",
            read_only=True, int_range=(1, 1000),
        )
        self.clock_mode = declare(
            self, "clock_mode", "real_time",
            "real_time (wall-clock timer) or simulated (/clock, lock-step)",
            read_only=True,
        )
        channels = declare(
            self, "lockstep_channels", ["main", "tail"],
            "Channels whose command must arrive before a lock-step period advances (empty: free run); "
            "in real time, the channels the state->command latency waits for",
            read_only=True,
        )
        self.lockstep_timeout_s = declare(
            self, "lockstep_timeout_s", 2.0,
            "Wall-clock time a lock-step period waits for commands, s",
            float_range=(0.001, 3600.0),
        )
        command_timeout_s = declare(
            self, "command_timeout_s", 0.5,
            "A channel without a command for this long gets 0 V, s (plant time)",
            float_range=(0.001, 3600.0),
        )
        x0 = declare(
            self, "initial_state", [0.0, 0.0, 0.0, 0.0],
            "Initial [pitch rad, pitch_rate rad/s, yaw rad, yaw_rate rad/s] or the full 7-value state",
            read_only=True,
        )
        lock_pitch = declare(
            self, "lock_pitch", False,
            "Hold pitch at its initial angle (1-DOF yaw set-up)",
            read_only=True,
        )
        lock_yaw = declare(
            self, "lock_yaw", False,
            "Hold yaw at its initial angle (1-DOF pitch set-up)",
            read_only=True,
        )
        noise_pitch = declare(
            self, "pitch_noise_std_rad", 0.0,
            "Std of white noise on the pitch reading, rad",
            read_only=True, float_range=(0.0, 1.0),
        )
        noise_yaw = declare(
            self, "yaw_noise_std_rad", 0.0,
            "Std of white noise on the yaw reading, rad",
            read_only=True, float_range=(0.0, 1.0),
        )
        quantum = declare(
            self, "encoder_quantum_rad", 0.0,
            "Encoder resolution, rad (0 = exact readings)",
            read_only=True, float_range=(0.0, 1.0),
        )
        seed = declare(
            self, "noise_seed", 0,
            "Seed of the sensor noise",
            read_only=True,
        )
        state_topic = declare(
            self, "state_topic", "trms/state",
            "Topic of the plant state",
            read_only=True,
        )
        command_topic = declare(
            self, "command_topic", "trms/rotor_voltage",
            "Topic of the rotor voltage commands",
            read_only=True,
        )
        self.paused = declare(
            self, "paused", False,
            "Hold the plant at its current time (simulated time: the state is published again every 0.2 s) until "
            "set false; lets a script connect every node, e.g. a recorder, before the run starts",
        )
        timing_report_s = declare(
            self, "timing_report_s", 10.0,
            "Real time: log the state->command latency and missed periods every this many s of wall time (0: only at the end)",
            read_only=True, float_range=(0.0, 3600.0),
        )
        if self.clock_mode not in CLOCK_MODES:
            raise ValueError(f"parameter clock_mode: {self.clock_mode!r} is not one of {CLOCK_MODES}")
        unknown = [c for c in channels if c not in CHANNELS]
        if unknown:
            raise ValueError(f"parameter lockstep_channels: unknown channel(s) {unknown}; use {CHANNELS}")
        self.lockstep_channels = {CHANNELS.index(c) for c in channels}
        self._plant_options = dict(
            dt=1.0 / rate_hz, substeps=substeps, x0=list(x0), lock_pitch=lock_pitch, lock_yaw=lock_yaw,
            noise_std_rad=(noise_pitch, noise_yaw), quantum_rad=quantum, seed=seed,
        )
        self.plant: PlantSimulator | None = None
        self.model_error = ""
        self.halted = ""
        try:
            self.plant = self._build_plant(model_file)
        except TrmsSimError as exc:  # keep running without a model until a valid model_file is set
            self.model_error = str(exc)
            self.get_logger().error(f"no model loaded: {exc}; set a valid model_file to start")
        self.gate = CommandGate(command_timeout_s)
        self.lockstep_timeouts = 0
        self.timing = LoopTiming(1.0 / rate_hz, self.lockstep_channels)  # real time: state -> command latency
        self._flags = 0
        self._started = False
        self.add_on_set_parameters_callback(self._on_set_parameters)

        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.state_pub = self.create_publisher(PlantState, state_topic, publisher_qos())
        self._state_msg = PlantState()
        self._state_msg.header.frame_id = "trms"
        self._clock_msg = Clock()
        self.create_subscription(RotorVoltage, command_topic, self._on_command, qos)
        self.create_service(ResetSim, "~/reset", self._on_reset)
        if self.clock_mode == "simulated":
            self.clock_pub = self.create_publisher(Clock, "/clock", publisher_qos())
            self.create_timer(min(STARTUP_REPUBLISH_S, self.lockstep_timeout_s / 4), self._on_lockstep_watchdog)
        else:
            self.create_timer(1.0 / rate_hz, self._on_tick)
            if timing_report_s > 0:
                self.create_timer(timing_report_s, lambda: self.get_logger().info(f"real time: {self.timing.summary().line()}"))
        self._restart()

    def _build_plant(self, model_file: str) -> PlantSimulator:
        config = load_config(model_file or None)  # ParameterFileError names the file and the field
        plant = PlantSimulator(config, **self._plant_options)
        self.get_logger().info(
            f"simulating {config.name or config.source} at {1.0 / plant.dt:g} Hz, {plant.substeps} RK4 step(s) "
            f"per period, clock {self.clock_mode}"
        )
        return plant

    def _restart(self) -> None:
        """Start the run again from time 0 (after start-up, a reset or a new model)."""
        self.gate.reset()
        self._flags = 0
        self.halted = ""
        if self.plant is None:
            return
        if self.clock_mode == "simulated":
            self._started = False
            self._reset_lockstep()
        self._publish(self.plant.reading())

    # --- parameters ---------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        new_plant = None
        for p in params:
            if p.name in ("lockstep_timeout_s", "command_timeout_s"):
                value = p.value
                if not isinstance(value, float) or not value > 0:
                    return SetParametersResult(successful=False, reason=f"{p.name} must be a positive float, got {value!r}")
            elif p.name == "model_file":
                try:
                    new_plant = self._build_plant(str(p.value))
                except TrmsSimError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        for p in params:
            if p.name == "paused" and not isinstance(p.value, bool):
                return SetParametersResult(successful=False, reason=f"paused must be true or false, got {p.value!r}")
        for p in params:
            if p.name == "paused":
                self.paused = p.value
                if self.paused:
                    self.timing.hold()
                else:
                    self._waiting_since = time.monotonic()  # a paused wait is no lock-step timeout
            if p.name == "lockstep_timeout_s":
                self.lockstep_timeout_s = p.value
            elif p.name == "command_timeout_s":
                self.gate.timeout_s = p.value
        if new_plant is not None:
            self.plant, self.model_error = new_plant, ""
            self._restart()
        return SetParametersResult(successful=True)

    # --- commands -------------------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_command(self, msg: RotorVoltage) -> None:
        if not self._active():
            return
        simulated = self.clock_mode == "simulated"
        if not simulated:
            key, now = stamp_key(msg.header.stamp), time.perf_counter()
            for ch, bit in ((0, RotorVoltage.CHANNEL_MAIN), (1, RotorVoltage.CHANNEL_TAIL)):
                if msg.channels & bit:
                    self.timing.answered(key, ch, now)
        t = seconds_from_stamp(msg.header.stamp) if simulated else self._now_s()
        current = simulated and stamp_key(msg.header.stamp) == self._stamp_key
        for ch, bit, value in ((0, RotorVoltage.CHANNEL_MAIN, msg.u_main), (1, RotorVoltage.CHANNEL_TAIL, msg.u_tail)):
            if not msg.channels & bit:
                continue
            if simulated and not current:
                continue  # a command for another period: neither completes nor changes this one
            status = self.gate.submit(ch, value, t)
            if status.warn:
                self.get_logger().warning(
                    f"rejected non-finite {CHANNELS[ch]} voltage {value!r}; holding the last good command "
                    f"({self.gate.rejected} rejected so far; logged once per burst)"
                )
            if current:
                self._received.add(ch)
        if simulated and current and not self.paused:
            self._started = True
            if self.lockstep_channels <= self._received:
                self._advance()

    # --- stepping -------------------------------------------------------------------------------
    def _advance(self) -> None:
        # command times are plant time in lock-step (the stamps), the node's clock in real time
        u1, u2, flags = self.gate.output(self.plant.t if self.clock_mode == "simulated" else self._now_s())
        try:
            reading = self.plant.step(u1, u2)
        except TrmsSimError as exc:  # diverged: stop advancing, stay up, a reset starts again
            self.halted = str(exc)
            self.get_logger().error(f"{exc}; call ~/reset to start again")
            return
        self._flags |= flags
        if self.clock_mode == "simulated":
            self._reset_lockstep()
        self._publish(reading)

    def _active(self) -> bool:
        return self.plant is not None and not self.halted

    def _on_tick(self) -> None:
        if self._active() and not self.paused:
            self.timing.tick(time.perf_counter())
            self._advance()

    def _reset_lockstep(self) -> None:
        self._received: set[int] = set()
        self._stamp_key = stamp_key(stamp_from_seconds(self.plant.t))
        self._waiting_since = time.monotonic()
        if not self.lockstep_channels:  # free run: advance as fast as the executor allows
            self._started = True

    def _on_lockstep_watchdog(self) -> None:
        if not self._active():
            return
        waited = time.monotonic() - self._waiting_since
        complete = bool(self._received) and self.lockstep_channels <= self._received
        if not self.paused and complete:  # commands that came while paused
            self._started = True
            self._advance()
            return
        if self.paused or not self._started:  # before the first command, or paused: publish the held state again
            if waited >= STARTUP_REPUBLISH_S:
                self._waiting_since = time.monotonic()
                self._publish(self.plant.reading(), fresh=False)
            return
        if not self.lockstep_channels:
            for _ in range(100):
                self._advance()
            return
        if waited >= self.lockstep_timeout_s:
            self.lockstep_timeouts += 1
            self._flags |= PlantState.FLAG_LOCKSTEP_TIMEOUT
            missing = [CHANNELS[c] for c in sorted(self.lockstep_channels - self._received)]
            self.get_logger().warning(
                f"lock-step: no {'/'.join(missing)} command for t = {self.plant.t:.3f} s within "
                f"{self.lockstep_timeout_s:g} s; advancing with the held command ({self.lockstep_timeouts} so far)"
            )
            self._advance()

    def _publish(self, r: Reading, *, fresh: bool = True) -> None:
        msg = self._state_msg  # one message object, filled anew (publish serialises it at once)
        if self.clock_mode == "simulated":
            msg.header.stamp = stamp_from_seconds(r.t)
            self._clock_msg.clock = msg.header.stamp
            self.clock_pub.publish(self._clock_msg)
        else:
            msg.header.stamp = self.get_clock().now().to_msg()
        msg.pitch, msg.pitch_rate, msg.yaw, msg.yaw_rate = r.pitch, r.pitch_rate, r.yaw, r.yaw_rate
        msg.has_rotor_states = True
        msg.tau_main, msg.tau_tail, msg.x_cross = r.state[4], r.state[5], r.state[6]
        msg.u_main, msg.u_tail = r.u_main, r.u_tail
        msg.flags = self._flags if fresh else 0
        msg.rejected_commands = self.gate.rejected
        msg.clipped_commands = self.gate.clipped
        if fresh:
            self._flags = 0
            if self.clock_mode == "real_time":
                self.timing.sent(stamp_key(msg.header.stamp), time.perf_counter())
        self.state_pub.publish(msg)

    def destroy_node(self) -> None:
        """Log the real-time loop's timing over the whole run, then destroy the node."""
        if self.clock_mode == "real_time" and self.timing.periods:
            self.get_logger().info(f"real time over the run: {self.timing.summary().line()}")
        super().destroy_node()

    # --- reset ----------------------------------------------------------------------------------
    def _on_reset(self, request: ResetSim.Request, response: ResetSim.Response) -> ResetSim.Response:
        if self.plant is None:
            response.success, response.message = False, f"no model loaded: {self.model_error}"
            return response
        x0 = list(request.initial_state) or None
        try:
            self.plant.reset(x0)
        except TrmsSimError as exc:
            response.success, response.message = False, str(exc)
            return response
        self._restart()
        response.success, response.message = True, f"reset to t = 0 s, state {list(self.plant.state)}"
        return response


NODE_CLASS = SimulatorNode  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``simulator --ros-args -p clock_mode:=simulated ...``."""
    return run_node(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
