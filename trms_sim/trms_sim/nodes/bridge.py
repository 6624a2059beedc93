"""Hardware bridge node: the real rig behind the simulator's topics, over the gateway's UDP protocol.

Publishes ``trms/state`` (PlantState; ``has_rotor_states`` false) for every measurement datagram of the
rig's gateway (:mod:`trms_sim.rig_protocol`), stamped with the time the gateway took the sample, on the
node's clock: the gateway's own time plus the least offset between the two clocks seen over the last
10 s (the fastest datagram's), so a record's samples are as evenly spaced as the rig took them and not
as unevenly as the link delivered them; and sends
a command datagram for every ``trms/rotor_voltage`` message, so controllers run unchanged against the
rig or the simulator. Only this node converts: model volts <-> card volts (``rest_voltage_v``),
encoder counts -> rad (``*_counts_per_rev``, ``*_zero_counts``); rates are differences of successive
angles over the gateway's clock.

Safety: a non-finite command is rejected (the last good one holds), one outside [-2.5, 2.5] V is
clipped, and a channel without a command for ``command_timeout_s`` gets 0 V (rotor at rest); the
command is re-sent every ``keepalive_s`` so the gateway's own watchdog stays quiet while the loop
runs. A datagram that is not a valid measurement is dropped and counted; a silent gateway is logged.

The link: every command says which measurement it answers (the older of the two channels' last
answers), and the gateway measures on its own clock how long after a sample the first command
answering it came (:mod:`trms_sim.rig_protocol`, version 2); the bridge publishes that loop delay with
the age of each measurement on arrival (arrival minus its stamp: how much later than the fastest
datagram it came) and the counts of lost, late and bad datagrams on ``trms/link`` (LinkStatus) with every measurement, for
the controllers to compare with their loop's delay margin. ``protocol_version: 1`` talks to a gateway
built for version 1 (no loop delay then: NaN).
With ``key_file`` (:mod:`trms_sim.link_auth`) every command carries an HMAC-SHA256 tag and a counter
and only measurements with a valid tag and a new counter are taken (unauthenticated, replayed and
stale ones are counted); a key file readable by others, a short key or a gateway address that cannot
be resolved stop the node at start with the reason.
"""

from __future__ import annotations

import collections
import math
import socket
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from trms_interfaces.msg import LinkStatus, PlantState, RotorVoltage
from trms_sim.link_auth import CMD_LABEL, MEAS_LABEL, AuthError, Signer, Verifier, is_loopback, load_key
from trms_sim.nodes.runtime import declare, publisher_qos, run_node, stamp_key
from trms_sim.plant import CHANNELS, CommandGate
from trms_sim.rig_protocol import MEAS_SIZES, UNKNOWN_DELAY, Calibration, Command, ProtocolError, decode_measurement, encode_command

QOS_DEPTH = 50
STAMPS_KEPT = 500  # published states whose measurement sequence is kept, to say which one a command answers
OFFSET_WINDOW = 1000  # measurements over which the least clock offset is taken (10 s at 100 Hz)
CLOCK_JUMP_NS = 1_000_000_000  # an offset this far from the least one: the gateway's clock jumped (a restart); start again


class HardwareBridge(Node):
    """ROS shell around the gateway's datagrams."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__("trms_bridge", **node_options)  # options: e.g. cli_args in a container
        host = declare(self, "rig_host", "127.0.0.1", "Address of the rig's gateway", read_only=True)
        port = declare(self, "rig_port", 5600, "UDP port of the rig's gateway", read_only=True, int_range=(1, 65535))
        local_port = declare(self, "local_port", 0, "Local UDP port (0: any)", read_only=True, int_range=(0, 65535))
        self.calibration = Calibration(
            rest_voltage_v=declare(self, "rest_voltage_v", 2.5, "Card voltage with a rotor at rest, V", read_only=True),
            pitch_counts_per_rev=declare(self, "pitch_counts_per_rev", 4096, "Pitch encoder counts per revolution", read_only=True),
            yaw_counts_per_rev=declare(self, "yaw_counts_per_rev", 4096, "Yaw encoder counts per revolution", read_only=True),
            pitch_zero_counts=declare(self, "pitch_zero_counts", 0, "Pitch counts where the gravity torque is zero", read_only=True),
            yaw_zero_counts=declare(self, "yaw_zero_counts", 0, "Yaw counts taken as yaw = 0", read_only=True),
        )  # ValueError names the parameter
        timeout = declare(self, "command_timeout_s", 0.5, "A channel without a command this long gets 0 V, s",
                          read_only=True, float_range=(0.001, 60.0))
        self.keepalive_s = declare(self, "keepalive_s", 0.05, "Re-send the command this often, s", read_only=True,
                                   float_range=(0.001, 10.0))
        self.measurement_timeout_s = declare(self, "measurement_timeout_s", 0.5, "Log a silent gateway after this long, s",
                                             read_only=True, float_range=(0.001, 60.0))
        key_file = declare(self, "key_file", "", "Shared key of the link (HMAC-SHA256; mode 0600); empty: not authenticated",
                           read_only=True)
        self.protocol_version = declare(self, "protocol_version", 2, "Version of the gateway's protocol: 2 (the loop delay "
                                        "measured) or 1 (a gateway built for version 1)", read_only=True, int_range=(1, 2))
        key = load_key(key_file) if key_file else None  # KeyFileError (a ValueError) names the file and the reason
        try:
            socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise ValueError(f"parameter rig_host: {host!r} cannot be resolved ({exc.strerror})") from None
        self.signer = Signer(key, CMD_LABEL) if key else None
        self.verifier = Verifier(key, MEAS_LABEL) if key else None
        self.gate = CommandGate(timeout)
        self.rig = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("0.0.0.0", local_port))
        self.sock.settimeout(0.1)
        self.state_pub = self.create_publisher(PlantState, "trms/state", publisher_qos())
        self.link_pub = self.create_publisher(LinkStatus, "trms/link", publisher_qos())
        self._link = LinkStatus()
        self._link.header.frame_id = "trms"
        self._seq_of: dict[int, int] = {}  # stamp key of a published state -> its measurement's sequence
        self._offsets: collections.deque[int] = collections.deque(maxlen=OFFSET_WINDOW)  # arrival - gateway time, ns
        self._last_stamp_ns = 0
        self._answers = [0, 0]  # per channel: the sequence of the measurement its last command answered (0: none)
        self._answered_at = [-math.inf, -math.inf]  # per channel: when that command came (monotonic s)
        self.create_subscription(RotorVoltage, "trms/rotor_voltage", self._on_command,
                                 QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE))
        self._inbox: collections.deque = collections.deque(maxlen=1000)
        self._wake = self.create_guard_condition(self._on_measurements)
        self.create_timer(self.keepalive_s, self._on_keepalive)
        self.bad_datagrams = 0
        self.lost_measurements = 0
        self.late_measurements = 0  # arrived after a newer one (a reordering link): not published
        self.measurements = 0
        self._seq = 0  # of the last measurement
        self._cmd_seq = 0
        self._flags = 0  # gate flags since the last published state
        self._sent_u = (0.0, 0.0)
        self._last: tuple[int, float, float] | None = None  # gateway time (us), pitch, yaw of the previous sample
        self._last_arrival = time.monotonic()
        self._silent = False
        self._msg = PlantState(has_rotor_states=False)
        self._msg.header.frame_id = "trms"
        self._running = True
        self._thread = threading.Thread(target=self._receive, name="trms_bridge_udp", daemon=True)
        self._thread.start()
        self._send()  # the gateway learns where to send measurements
        auth = f"authenticated with the key in {key_file}" if key else (
            "not authenticated (no key_file)" + ("" if is_loopback(host) else ": anyone on the network can feed or command this link"))
        self.get_logger().info(f"bridging to the rig's gateway at {host}:{port} (local port {self.sock.getsockname()[1]}), {auth}")

    # --- gateway -> topics ----------------------------------------------------------------------
    def _receive(self) -> None:
        while self._running:
            try:
                data = self.sock.recv(256)
            except TimeoutError:
                continue
            except OSError:
                return  # socket closed
            self._inbox.append((self.get_clock().now().nanoseconds, data))  # the arrival, before any wait for the executor
            self._wake.trigger()

    def _on_measurements(self) -> None:
        while self._inbox:
            arrival_ns, data = self._inbox.popleft()
            try:
                if self.verifier is not None:
                    data = self.verifier.open(data, MEAS_SIZES)
                m = decode_measurement(data)
            except AuthError as exc:
                dropped = sum(self.verifier.counts().values())
                if dropped == 1 or dropped % 100 == 0:
                    self.get_logger().warning(f"dropped a datagram that claims to be the gateway's: {exc.kind}: {exc} "
                                              f"({self.verifier.counts()})")
                continue
            except ProtocolError as exc:
                self.bad_datagrams += 1
                if self.bad_datagrams == 1 or self.bad_datagrams % 100 == 0:
                    self.get_logger().warning(f"dropped a datagram from the gateway: {exc} ({self.bad_datagrams} so far)")
                continue
            if self.measurements:
                ahead = (m.seq - self._seq) & 0xFFFFFFFF
                if ahead == 0 or ahead > 0x7FFFFFFF:  # a late (reordered) or repeated one: older than what was published
                    self.late_measurements += 1
                    if ahead:
                        self.lost_measurements -= 1  # it was counted missing when a newer one came first
                    continue
                self.lost_measurements += ahead - 1
            self._seq = m.seq
            self.measurements += 1
            self._last_arrival = time.monotonic()
            if self._silent:
                self._silent = False
                self.get_logger().info("the gateway answers again")
            self._publish(m, arrival_ns, *self.calibration.angles(m.pitch_counts, m.yaw_counts))

    def _stamp_ns(self, time_us: int, arrival: int) -> tuple[int, int]:
        """The sample's time on this node's clock and the measurement's age on arrival, ns (module docstring)."""
        offset = arrival - time_us * 1000
        if self._offsets and abs(offset - min(self._offsets)) > CLOCK_JUMP_NS:
            self._offsets.clear()
        self._offsets.append(offset)
        stamp = time_us * 1000 + min(self._offsets)
        stamp = max(stamp, self._last_stamp_ns + 1)  # never backwards (the least offset can only fall within the window)
        self._last_stamp_ns = stamp
        return stamp, arrival - stamp

    def _publish(self, m: Any, arrival_ns: int, pitch: float, yaw: float) -> None:
        time_us = m.time_us
        msg = self._msg
        stamp_ns, age_ns = self._stamp_ns(time_us, arrival_ns)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        key = stamp_key(msg.header.stamp)
        self._seq_of[key] = m.seq
        if len(self._seq_of) > STAMPS_KEPT:
            del self._seq_of[next(iter(self._seq_of))]
        if self._last is not None and time_us > self._last[0]:
            dt = (time_us - self._last[0]) * 1e-6
            msg.pitch_rate, msg.yaw_rate = (pitch - self._last[1]) / dt, (yaw - self._last[2]) / dt
        msg.pitch, msg.yaw = pitch, yaw
        self._last = (time_us, pitch, yaw)
        msg.u_main, msg.u_tail = self._sent_u
        msg.flags = self._flags
        self._flags = 0
        msg.rejected_commands, msg.clipped_commands = self.gate.rejected, self.gate.clipped
        self.state_pub.publish(msg)
        link = self._link
        link.header.stamp = msg.header.stamp
        delay = m.loop_delay_us
        link.loop_delay_s = math.nan if delay is None or delay == UNKNOWN_DELAY else delay * 1e-6
        link.measurement_age_s = age_ns * 1e-9
        link.protocol_version = 1 if delay is None else 2
        link.measurements, link.lost_measurements = self.measurements, max(self.lost_measurements, 0)
        link.late_measurements, link.bad_datagrams = self.late_measurements, self.bad_datagrams
        link.unauthenticated = sum(self.verifier.counts().values()) if self.verifier is not None else 0
        self.link_pub.publish(link)

    # --- topics -> gateway ----------------------------------------------------------------------
    def _on_command(self, msg: RotorVoltage) -> None:
        now = time.monotonic()
        answers = self._seq_of.get(stamp_key(msg.header.stamp), 0)
        for ch, bit, value in ((0, RotorVoltage.CHANNEL_MAIN, msg.u_main), (1, RotorVoltage.CHANNEL_TAIL, msg.u_tail)):
            if msg.channels & bit:
                if answers:
                    self._answers[ch] = max(self._answers[ch], answers)
                    self._answered_at[ch] = now
                status = self.gate.submit(ch, value, now)
                if status.warn:
                    self.get_logger().warning(f"rejected non-finite {CHANNELS[ch]} voltage {value!r}; holding the last good one")
        self._send()

    def _send(self) -> None:
        u1, u2, flags = self.gate.output(time.monotonic())
        self._flags |= flags
        self._sent_u = (u1, u2)
        cal = self.calibration
        self._cmd_seq += 1
        try:
            answers = None
            if self.protocol_version == 2:  # the older of the two channels' answers; a channel without commands
                now = time.monotonic()      # within the gate's timeout is not waited for (it is at rest)
                given = [a for a, at in zip(self._answers, self._answered_at) if a and now - at <= self.gate.timeout_s]
                answers = min(given) if given else 0
            data = encode_command(Command(self._cmd_seq, cal.card_volts(u1), cal.card_volts(u2), answers))
            self.sock.sendto(self.signer.seal(data) if self.signer is not None else data, self.rig)
        except OSError as exc:  # e.g. no route: keep running, say so
            self.get_logger().warning(f"cannot send to the gateway {self.rig[0]}:{self.rig[1]}: {exc}", throttle_duration_sec=5.0)

    def _on_keepalive(self) -> None:
        self._send()
        if not self._silent and time.monotonic() - self._last_arrival > self.measurement_timeout_s:
            self._silent = True
            self.get_logger().warning(f"no measurement from the gateway for {self.measurement_timeout_s:g} s")

    def destroy_node(self) -> None:
        """Send 0 V (rotors at rest), stop the receiver, close the socket."""
        self.gate.reset()
        self._send()
        self._running = False
        self._thread.join(timeout=1.0)
        self.sock.close()
        auth = f", dropped {self.verifier.counts()}" if self.verifier is not None else ""
        self.get_logger().info(f"bridge stopped: {self.measurements} measurements, {self.lost_measurements} lost, "
                               f"{self.bad_datagrams} bad datagrams, {self.late_measurements} late{auth}")
        super().destroy_node()


NODE_CLASS = HardwareBridge  # what a container (trms_bringup.container) instantiates


def main(args: list[str] | None = None) -> int:
    """Entry point: ``bridge --ros-args -p rig_host:=192.168.1.20 -p rig_port:=5600``."""
    return run_node(HardwareBridge, args)


if __name__ == "__main__":
    raise SystemExit(main())
