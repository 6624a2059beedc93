"""The wire protocol between the hardware bridge node and the rig's I/O gateway (UDP datagrams).

The Feedback 33-220 is wired to a data-acquisition card: two analogue outputs drive the rotor
amplifiers in card volts (0-5 V, about 2.5 V = rotor at rest) and two incremental encoders measure
pitch and yaw. A gateway beside the rig (a microcontroller or the lab PC's card driver) exchanges two
fixed-size, little-endian datagrams with the bridge, each ending in a CRC-32 of what precedes it:

- command, bridge -> gateway, 20 bytes: ``b"TRC1"``, sequence (uint32), main and tail card voltage (float32, V);
- measurement, gateway -> bridge, 32 bytes: ``b"TRM1"``, sequence (uint32), gateway time (uint64, us),
  pitch and yaw encoder counts (int32), status bits (uint32).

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
           "encode_measurement", "decode_measurement", "CARD_MIN_V", "CARD_MAX_V"]

_CMD = struct.Struct("<4sIff")
_MEAS = struct.Struct("<4sIQiiI")
_CRC = struct.Struct("<I")
CMD_MAGIC, MEAS_MAGIC = b"TRC1", b"TRM1"
CMD_SIZE, MEAS_SIZE = _CMD.size + _CRC.size, _MEAS.size + _CRC.size
CARD_MIN_V, CARD_MAX_V = 0.0, 5.0
STATUS_AMPLIFIER_OFF = 1  # the gateway's amplifiers are disabled (emergency stop): commands are not applied


class ProtocolError(ValueError):
    """A datagram that is not a valid command or measurement; the message says what is wrong."""


@dataclass(frozen=True)
class Command:
    seq: int
    v_main: float  # card V
    v_tail: float


@dataclass(frozen=True)
class Measurement:
    seq: int
    time_us: int
    pitch_counts: int
    yaw_counts: int
    status: int = 0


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
    return _seal(_CMD.pack(CMD_MAGIC, c.seq & 0xFFFFFFFF, c.v_main, c.v_tail))


def decode_command(data: bytes) -> Command:
    _, seq, v1, v2 = _CMD.unpack(_open(data, CMD_SIZE, CMD_MAGIC, "command"))
    if not (math.isfinite(v1) and math.isfinite(v2)):
        raise ProtocolError(f"command: non-finite voltage ({v1}, {v2})")
    return Command(seq, v1, v2)


def encode_measurement(m: Measurement) -> bytes:
    return _seal(_MEAS.pack(MEAS_MAGIC, m.seq & 0xFFFFFFFF, m.time_us, m.pitch_counts, m.yaw_counts, m.status))


def decode_measurement(data: bytes) -> Measurement:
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
