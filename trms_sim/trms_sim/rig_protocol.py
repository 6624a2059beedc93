"""The wire protocol between the hardware bridge node and the rig's I/O gateway (UDP datagrams).

The Feedback 33-220 is wired to a data-acquisition card: two analogue outputs drive the rotor
amplifiers in card volts (0-5 V, about 2.5 V = rotor at rest) and two incremental encoders measure
pitch and yaw. A gateway beside the rig (a microcontroller or the lab PC's card driver) exchanges two
fixed-size, little-endian datagrams with the bridge, each ending in a CRC-32 of what precedes it:

- command, bridge -> gateway, 24 bytes: ``b"TRC2"``, sequence (uint32), the sequence of the measurement it
  answers (uint32; 0: none yet), main and tail card voltage (float32, V);
- measurement, gateway -> bridge, 36 bytes: ``b"TRM2"``, sequence (uint32), gateway time of the sample
  (uint64, us), pitch and yaw encoder counts (int32), status bits (uint32), loop delay (uint32, us;
  ``0xFFFFFFFF``: not known yet).

The loop delay is the gateway's own measure of the link: the time from taking a sample to taking the
first command that answers it, both on the gateway's clock, so no clock is shared. It is what the loop
loses to the link and the bridge (both directions, the graph's processing), and what the controllers
compare with the delay margin of the loop they run (:mod:`trms_control.margins`).

Version 1 (``TRC1``, 20 bytes, without the answered sequence; ``TRM1``, 32 bytes, without the loop delay)
is still read and written: a gateway answers in the version of the commands it gets, so a gateway built
for version 1 keeps working with a bridge set to ``protocol_version: 1`` (no loop delay then).

Only the bridge converts to the model convention (``../shared/spec/trms-model.md``): model volts
``u = v_card - rest_voltage_v`` and radians ``angle = (counts - zero_counts) * 2 pi / counts_per_rev``.
:class:`trms_sim.emulator.RigEmulator` is a gateway in software, around the nominal model.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

__all__ = ["Command", "Measurement", "ProtocolError", "Calibration", "encode_command", "decode_command",
           "encode_measurement", "decode_measurement", "CARD_MIN_V", "CARD_MAX_V", "CMD_SIZES", "MEAS_SIZES",
           "UNKNOWN_DELAY"]

_CMD = struct.Struct("<4sIff")
_MEAS = struct.Struct("<4sIQiiI")
_CMD2 = struct.Struct("<4sIIff")
_MEAS2 = struct.Struct("<4sIQiiII")
_CRC = struct.Struct("<I")
CMD_MAGIC, MEAS_MAGIC = b"TRC1", b"TRM1"
CMD2_MAGIC, MEAS2_MAGIC = b"TRC2", b"TRM2"
CMD_SIZE, MEAS_SIZE = _CMD.size + _CRC.size, _MEAS.size + _CRC.size  # version 1
CMD2_SIZE, MEAS2_SIZE = _CMD2.size + _CRC.size, _MEAS2.size + _CRC.size
CMD_SIZES, MEAS_SIZES = (CMD2_SIZE, CMD_SIZE), (MEAS2_SIZE, MEAS_SIZE)
UNKNOWN_DELAY = 0xFFFFFFFF  # a version 2 measurement's loop delay before any command answered a sample
CARD_MIN_V, CARD_MAX_V = 0.0, 5.0
STATUS_AMPLIFIER_OFF = 1  # the gateway's amplifiers are disabled (emergency stop): commands are not applied


class ProtocolError(ValueError):
    """A datagram that is not a valid command or measurement; the message says what is wrong."""


@dataclass(frozen=True)
class Command:
    """``answers``: the sequence of the measurement this command was computed from (version 2; None: version 1)."""

    seq: int
    v_main: float  # card V
    v_tail: float
    answers: int | None = None


@dataclass(frozen=True)
class Measurement:
    """``loop_delay_us``: version 2 (None: version 1); :data:`UNKNOWN_DELAY` until a command answered a sample."""

    seq: int
    time_us: int
    pitch_counts: int
    yaw_counts: int
    status: int = 0
    loop_delay_us: int | None = None


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _open(data: bytes, size: int, magic: bytes, what: str) -> bytes:
    if len(data) != size:
        raise ProtocolError(f"{what}: {len(data)} bytes, expected {size}")
    body, (crc,) = data[:-_CRC.size], _CRC.unpack(data[-_CRC.size:])
    if body[:4] != magic:
        raise ProtocolError(f"{what}: magic {body[:4]!r}, expected {magic!r}")
    if zlib.crc32(body) != crc:
        raise ProtocolError(f"{what}: CRC mismatch (corrupted datagram)")
    return body


def encode_command(c: Command) -> bytes:
    """Version 2 when the command says what it answers, else version 1."""
    if c.answers is None:
        return _seal(_CMD.pack(CMD_MAGIC, c.seq & 0xFFFFFFFF, c.v_main, c.v_tail))
    return _seal(_CMD2.pack(CMD2_MAGIC, c.seq & 0xFFFFFFFF, c.answers & 0xFFFFFFFF, c.v_main, c.v_tail))


def decode_command(data: bytes) -> Command:
    """A command of either version (told apart by length and magic)."""
    if len(data) == CMD2_SIZE:
        _, seq, answers, v1, v2 = _CMD2.unpack(_open(data, CMD2_SIZE, CMD2_MAGIC, "command"))
    else:
        _, seq, v1, v2 = _CMD.unpack(_open(data, CMD_SIZE, CMD_MAGIC, "command"))
        answers = None
    if not (math.isfinite(v1) and math.isfinite(v2)):
        raise ProtocolError(f"command: non-finite voltage ({v1}, {v2})")
    return Command(seq, v1, v2, answers)


def encode_measurement(m: Measurement) -> bytes:
    """Version 2 when the measurement carries a loop delay (or :data:`UNKNOWN_DELAY`), else version 1."""
    if m.loop_delay_us is None:
        return _seal(_MEAS.pack(MEAS_MAGIC, m.seq & 0xFFFFFFFF, m.time_us, m.pitch_counts, m.yaw_counts, m.status))
    delay = min(max(int(m.loop_delay_us), 0), UNKNOWN_DELAY)
    return _seal(_MEAS2.pack(MEAS2_MAGIC, m.seq & 0xFFFFFFFF, m.time_us, m.pitch_counts, m.yaw_counts, m.status, delay))


def decode_measurement(data: bytes) -> Measurement:
    """A measurement of either version (told apart by length and magic)."""
    if len(data) == MEAS2_SIZE:
        _, seq, time_us, p, y, status, delay = _MEAS2.unpack(_open(data, MEAS2_SIZE, MEAS2_MAGIC, "measurement"))
        return Measurement(seq, time_us, p, y, status, delay)
    _, seq, time_us, p, y, status = _MEAS.unpack(_open(data, MEAS_SIZE, MEAS_MAGIC, "measurement"))
    return Measurement(seq, time_us, p, y, status)


@dataclass(frozen=True)
class Calibration:
    """Card volts and encoder counts <-> model volts and radians (the rig's calibration)."""

    rest_voltage_v: float = 2.5  # card V with the rotor at rest (the thesis measured 2.6 V)
    pitch_counts_per_rev: int = 4096
    yaw_counts_per_rev: int = 4096
    pitch_zero_counts: int = 0  # counts where pitch = 0 (gravity torque zero)
    yaw_zero_counts: int = 0

    def __post_init__(self) -> None:
        if not CARD_MIN_V < self.rest_voltage_v < CARD_MAX_V:
            raise ValueError(f"rest_voltage_v must lie inside the card's range (0, 5) V, got {self.rest_voltage_v!r}")
        for name in ("pitch_counts_per_rev", "yaw_counts_per_rev"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a positive number of counts, got {getattr(self, name)!r}")

    def card_volts(self, u_model: float) -> float:
        """Card V for a model voltage, inside the card's 0-5 V."""
        return min(max(u_model + self.rest_voltage_v, CARD_MIN_V), CARD_MAX_V)

    def model_volts(self, v_card: float) -> float:
        return v_card - self.rest_voltage_v

    def angles(self, pitch_counts: int, yaw_counts: int) -> tuple[float, float]:
        """(pitch, yaw) in rad."""
        return ((pitch_counts - self.pitch_zero_counts) * 2 * math.pi / self.pitch_counts_per_rev,
                (yaw_counts - self.yaw_zero_counts) * 2 * math.pi / self.yaw_counts_per_rev)

    def counts(self, pitch_rad: float, yaw_rad: float) -> tuple[int, int]:
        """Encoder counts for angles in rad (what an ideal encoder reads)."""
        return (math.floor(pitch_rad * self.pitch_counts_per_rev / (2 * math.pi) + 0.5) + self.pitch_zero_counts,
                math.floor(yaw_rad * self.yaw_counts_per_rev / (2 * math.pi) + 0.5) + self.yaw_zero_counts)
