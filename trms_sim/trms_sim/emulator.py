"""A rig gateway in software: the nominal model behind the bridge's UDP protocol, in real time.

    python -m trms_sim.emulator --port 5600 [--rate 100] [--model-file rig.yaml] [--rest-voltage 2.6] [--key-file rig.key]

Every period it applies the latest command (card volts, converted with the rig's *own* rest
voltage, which need not be the bridge's calibration: an offset to find), advances the model and sends
a measurement (encoder counts) to whoever sent the last command. Datagrams that are not valid
commands are dropped and counted (a bad datagram never stops it); with no command for
``command_timeout_s`` it applies the rest voltage, as the amplifiers' watchdog would. With a key
(``key_file``, :mod:`trms_sim.link_auth`) it takes only commands with a valid HMAC tag and a new
counter and signs its measurements; without one it takes commands from loopback addresses only, and
says so. Everything dropped is counted by reason. It speaks both versions of the protocol, answering
in the version of the commands it gets; in version 2 each measurement carries the loop delay (from a
sample to the first command that answers it, on the emulator's clock). Plain Python (sockets and
:class:`trms_sim.plant.PlantSimulator`), no ROS.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from typing import Any

from trms_sim.link_auth import CMD_LABEL, MEAS_LABEL, AuthError, Signer, Verifier, is_loopback, load_key
from trms_sim.params import load_config
from trms_sim.plant import PlantSimulator
from trms_sim.rig_protocol import CMD_SIZES, UNKNOWN_DELAY, Calibration, Measurement, ProtocolError, decode_command, encode_measurement

__all__ = ["RigEmulator", "main"]


SAMPLES_KEPT = 1000  # samples whose time is kept to measure the loop delay (10 s at 100 Hz)


class RigEmulator:
    """The gateway: a UDP socket, the model, the rig's calibration."""

    def __init__(self, port: int = 0, *, host: str = "127.0.0.1", rate_hz: float = 100.0, model_file: str | None = None,
                 calibration: Calibration | None = None, command_timeout_s: float = 0.5, key: bytes | None = None,
                 **plant_options: Any) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.period_s = 1.0 / rate_hz
        self.calibration = calibration or Calibration()
        self.command_timeout_s = command_timeout_s
        self.plant = PlantSimulator(load_config(model_file), dt=self.period_s, **plant_options)
        self.peer: tuple[str, int] | None = None
        self.v = (self.calibration.rest_voltage_v, self.calibration.rest_voltage_v)
        self.last_command_s: float | None = None
        self.bad = 0
        self.foreign = 0  # commands from a non-loopback address while no key is set
        self.verifier = Verifier(key, CMD_LABEL) if key else None
        self.signer = Signer(key, MEAS_LABEL) if key else None
        self.commands = 0
        self.watchdog = False  # the rotors are at rest because commands stopped
        self.seq = 0
        self._start = time.monotonic()
        self.version = 2  # of the protocol, as the last command spoke it (the measurements answer in the same)
        self._sampled: dict[int, float] = {}  # sequence -> monotonic time of the sample, s (the last SAMPLES_KEPT)
        self.answered = 0  # the newest sample a command answered
        self.loop_delay_s: float | None = None
        self._t0: float | None = None  # when the first step began: the slots of the samples count from it

    def _drain(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(256)
            except BlockingIOError:
                return
            if self.verifier is None and not is_loopback(addr[0]):
                self.foreign += 1  # no key: only this machine may drive the rotors
                continue
            try:
                if self.verifier is not None:
                    data = self.verifier.open(data, CMD_SIZES)
                cmd = decode_command(data)
            except AuthError:
                continue  # counted by the verifier
            except ProtocolError:
                self.bad += 1
                continue
            now = time.monotonic()
            self.peer, self.v, self.last_command_s = addr, (cmd.v_main, cmd.v_tail), now
            self.commands += 1
            self.version = 1 if cmd.answers is None else 2
            if cmd.answers is not None and cmd.answers > self.answered and cmd.answers in self._sampled:
                self.answered = cmd.answers  # the first command that answers a newer sample: the loop's delay
                self.loop_delay_s = now - self._sampled[cmd.answers]

    def current_delay_s(self, now: float) -> float | None:
        """The loop delay to report: the last one measured, or the age of the oldest sample still unanswered when
        that is longer (a link that stopped carrying commands shows a growing delay); None before any."""
        if self.loop_delay_s is None:
            return None
        waiting = self._sampled.get(self.answered + 1)
        return max(self.loop_delay_s, now - waiting) if waiting is not None and now > waiting else self.loop_delay_s

    def step(self) -> None:
        """One period: take the commands that came, advance the model, send the measurement."""
        self._drain()
        cal = self.calibration
        if self.last_command_s is None or time.monotonic() - self.last_command_s > self.command_timeout_s:
            v = (cal.rest_voltage_v, cal.rest_voltage_v)  # watchdog: rotors at rest
            if self.last_command_s is not None and not self.watchdog:
                self.watchdog = True
                print(f"watchdog: no command for {self.command_timeout_s:g} s, rotors at rest "
                      f"(t = {time.monotonic() - self._start:.3f} s)", flush=True)
        else:
            v = self.v
            self.watchdog = False
        r = self.plant.step(cal.model_volts(v[0]), cal.model_volts(v[1]))
        p, y = cal.counts(r.pitch, r.yaw)
        self.seq += 1
        now = time.monotonic()
        # the model has just advanced a period: this sample is the rig's state at the end of it, in the slot of a
        # fixed-rate sampler (a late step, e.g. a busy machine, is late in its delay, not in the sample's time)
        if self._t0 is None:
            self._t0 = now - (self.seq - 1) * self.period_s
        sampled = self._t0 + self.seq * self.period_s
        self._sampled[self.seq] = sampled
        self._sampled.pop(self.seq - SAMPLES_KEPT, None)
        if self.peer is not None:
            delay = None
            if self.version == 2:
                d = self.current_delay_s(now)
                delay = UNKNOWN_DELAY if d is None else round(d * 1e6)
            m = Measurement(self.seq, int((sampled - self._start) * 1e6), p, y, 0, delay)
            data = encode_measurement(m)
            self.sock.sendto(self.signer.seal(data) if self.signer is not None else data, self.peer)

    def dropped(self) -> dict[str, int]:
        """Datagrams not taken, by reason."""
        out = {"bad": self.bad, "foreign": self.foreign}
        if self.verifier is not None:
            out.update(self.verifier.counts())
        return out

    def run(self, duration_s: float | None = None) -> None:
        """Step every period (absolute deadlines, no drift) until ``duration_s`` or KeyboardInterrupt."""
        start = time.monotonic()
        k = 0
        try:
            while duration_s is None or k * self.period_s < duration_s:
                k += 1
                deadline = start + k * self.period_s
                while (left := deadline - time.monotonic()) > 0:
                    time.sleep(left)
                self.step()
        except KeyboardInterrupt:
            pass
        finally:
            self.sock.close()


def main(argv: list[str] | None = None, prog: str = "trms rig emulator") -> int:
    """Entry point: ``python -m trms_sim.emulator``; prints ``listening on HOST:PORT`` when ready."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=5600, help="UDP port (0: any free one, printed)")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--rate", type=float, default=100.0, help="period rate, Hz")
    ap.add_argument("--model-file", default=None, help="model parameter file (default: the Feedback 33-220 set)")
    ap.add_argument("--rest-voltage", type=float, default=2.5, help="the rig's own card voltage at rest, V")
    ap.add_argument("--counts", type=int, default=4096, help="encoder counts per revolution (both axes)")
    ap.add_argument("--lock-yaw", action="store_true")
    ap.add_argument("--lock-pitch", action="store_true")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many s")
    ap.add_argument("--key-file", default="", help="shared key (HMAC-SHA256, mode 0600); without one only loopback may command")
    ap.add_argument("--noise-rad", type=float, nargs=2, default=(0.0, 0.0), metavar=("PITCH", "YAW"),
                    help="measurement noise, standard deviation per axis, rad (before the encoder counts)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
    args = ap.parse_args(argv)
    try:
        key = load_key(args.key_file) if args.key_file else None
        cal = Calibration(rest_voltage_v=args.rest_voltage, pitch_counts_per_rev=args.counts, yaw_counts_per_rev=args.counts)
        emu = RigEmulator(args.port, host=args.host, rate_hz=args.rate, model_file=args.model_file, calibration=cal,
                          lock_yaw=args.lock_yaw, lock_pitch=args.lock_pitch, key=key,
                          noise_std_rad=tuple(args.noise_rad), seed=args.seed)
    except (ValueError, OSError) as exc:
        print(f"emulator: {exc}", file=sys.stderr)
        return 2
    auth = f"authenticated with the key in {args.key_file}" if key else "no key: taking commands from loopback addresses only"
    print(f"listening on {emu.address[0]}:{emu.address[1]} ({auth})", flush=True)
    emu.run(args.duration)
    dropped = ", ".join(f"{v} {k}" for k, v in emu.dropped().items())
    print(f"stopped: {emu.commands} commands; dropped {dropped}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
