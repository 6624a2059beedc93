"""The bridge <-> gateway datagrams, the calibration, and the emulated gateway over a real UDP socket."""

from __future__ import annotations

import math
import socket
import threading
import time

import pytest

from trms_sim.emulator import RigEmulator
from trms_sim.rig_protocol import (
    CMD_SIZE,
    MEAS_SIZE,
    Calibration,
    Command,
    Measurement,
    ProtocolError,
    decode_command,
    decode_measurement,
    encode_command,
    encode_measurement,
)

pytestmark = pytest.mark.wallclock


def test_datagrams_round_trip_and_a_damaged_one_is_refused_saying_why():
    c = Command(7, 3.25, 1.5)
    data = encode_command(c)
    assert len(data) == CMD_SIZE == 20 and decode_command(data) == c
    m = Measurement(2**32 - 1, 123456789, -2048, 100000, 1)
    assert len(encode_measurement(m)) == MEAS_SIZE == 32 and decode_measurement(encode_measurement(m)) == m
    flipped = bytearray(data)
    flipped[9] ^= 0x10
    with pytest.raises(ProtocolError, match="CRC mismatch"):
        decode_command(bytes(flipped))
    with pytest.raises(ProtocolError, match="19 bytes, expected 20"):
        decode_command(data[:-1])
    with pytest.raises(ProtocolError, match="magic b'TRC1', expected b'TRM1'"):
        decode_measurement(data + bytes(12))
    with pytest.raises(ProtocolError, match="non-finite"):
        decode_command(encode_command(Command(1, math.nan, 2.5)))


def test_calibration_converts_both_ways_and_keeps_the_card_range():
    cal = Calibration(rest_voltage_v=2.6, pitch_counts_per_rev=4096, yaw_counts_per_rev=2000, pitch_zero_counts=10)
    assert cal.card_volts(0.0) == 2.6 and cal.model_volts(2.6) == 0.0
    assert cal.card_volts(2.5) == 5.0 and cal.card_volts(-2.5) == pytest.approx(0.1) and cal.card_volts(-9) == 0.0
    assert cal.counts(0.0, 0.0) == (10, 0)
    p, y = cal.angles(*cal.counts(0.3, -1.0))
    assert abs(p - 0.3) <= math.pi / 4096 and abs(y + 1.0) <= math.pi / 2000  # within half a count
    with pytest.raises(ValueError, match="rest_voltage_v"):
        Calibration(rest_voltage_v=5.0)
    with pytest.raises(ValueError, match="yaw_counts_per_rev"):
        Calibration(yaw_counts_per_rev=0)


def test_the_emulated_gateway_answers_commands_and_drops_bad_datagrams():
    emu = RigEmulator(0, rate_hz=100.0, lock_yaw=True)
    runner = threading.Thread(target=emu.run, kwargs={"duration_s": 1.5}, daemon=True)
    runner.start()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(1.0)
    try:
        client.sendto(b"not a command", emu.address)
        got = []
        end = time.monotonic() + 1.2
        seq = 0
        while time.monotonic() < end:
            seq += 1
            client.sendto(encode_command(Command(seq, 2.5 + 1.5, 2.5)), emu.address)  # main rotor +1.5 V
            try:
                got.append(decode_measurement(client.recv(64)))
            except TimeoutError:
                break
        runner.join(timeout=5.0)
    finally:
        client.close()
    assert emu.bad == 1 and len(got) > 50
    seqs = [m.seq for m in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert got[-1].pitch_counts > got[0].pitch_counts + 20  # the beam lifts under the main rotor
    assert all(m.yaw_counts == 0 for m in got)  # yaw locked
