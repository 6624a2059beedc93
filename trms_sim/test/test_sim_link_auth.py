"""The authenticated rig link: HMAC tags, the replay window, key files, and the emulated gateway over real UDP."""

from __future__ import annotations

import os
import socket
import threading
import time

import pytest

from trms_sim.emulator import RigEmulator
from trms_sim.link_auth import CMD_LABEL, MEAS_LABEL, AuthError, KeyFileError, Signer, Verifier, load_key, private_key_file
from trms_sim.rig_protocol import CMD_SIZE, MEAS_SIZE, Command, decode_measurement, encode_command

pytestmark = pytest.mark.wallclock

KEY = bytes(range(32))


def test_a_sealed_datagram_opens_and_a_forged_or_altered_one_does_not():
    data = encode_command(Command(1, 3.0, 2.5))
    sealed = Signer(KEY, CMD_LABEL, start=100).seal(data)
    assert Verifier(KEY, CMD_LABEL).open(sealed, CMD_SIZE) == data
    v = Verifier(KEY, CMD_LABEL)
    forged = Signer(bytes(32), CMD_LABEL, start=100).seal(encode_command(Command(1, 5.0, 5.0)))  # another key
    altered = bytearray(sealed)
    altered[8] ^= 0x01  # one bit of the voltage
    for bad in (forged, bytes(altered), data):  # the last: no trailer at all (a sender without the key)
        with pytest.raises(AuthError) as exc:
            v.open(bad, CMD_SIZE)
        assert exc.value.kind == "unauthenticated"
    assert v.counts() == {"unauthenticated": 3, "replayed": 0, "stale": 0}
    reflected = Signer(KEY, MEAS_LABEL, start=100).seal(data)  # signed for the other direction
    with pytest.raises(AuthError, match="wrong HMAC tag"):
        Verifier(KEY, CMD_LABEL).open(reflected, CMD_SIZE)


def test_the_window_takes_reordered_datagrams_once_and_drops_replayed_and_stale_ones():
    s, v = Signer(KEY, CMD_LABEL, start=0), Verifier(KEY, CMD_LABEL, window=8)
    d = [s.seal(encode_command(Command(i, 2.5, 2.5))) for i in range(20)]
    v.open(d[5], CMD_SIZE)
    v.open(d[3], CMD_SIZE)  # older, inside the window, not seen: taken (UDP reorders)
    with pytest.raises(AuthError, match="taken before"):
        v.open(d[3], CMD_SIZE)
    v.open(d[19], CMD_SIZE)
    with pytest.raises(AuthError, match="outside the window"):
        v.open(d[6], CMD_SIZE)
    v.open(d[15], CMD_SIZE)
    assert v.counts() == {"unauthenticated": 0, "replayed": 1, "stale": 1}
    restarted = Signer(KEY, CMD_LABEL)  # a restarted sender counts from its wall clock: above all it sent before
    assert restarted.counter > 10**15
    v.open(restarted.seal(encode_command(Command(1, 2.5, 2.5))), CMD_SIZE)


def test_key_files_are_refused_when_others_can_read_them_or_the_key_is_short(tmp_path):
    good = private_key_file(tmp_path / "rig.key")
    assert len(load_key(good)) == 32
    open_file = tmp_path / "open.key"
    open_file.write_text(os.urandom(32).hex())
    open_file.chmod(0o644)
    with pytest.raises(KeyFileError, match=r"readable by group or others \(mode 0644\); chmod 600"):
        load_key(open_file)
    short = private_key_file(tmp_path / "short.key", key=b"0123456789")
    with pytest.raises(KeyFileError, match="10 bytes of key, at least 32"):
        load_key(short)
    with pytest.raises(KeyFileError, match="cannot read"):
        load_key(tmp_path / "missing.key")


def _run(emu: RigEmulator, seconds: float) -> threading.Thread:
    t = threading.Thread(target=emu.run, kwargs={"duration_s": seconds}, daemon=True)
    t.start()
    return t


def test_a_forged_command_does_not_move_the_emulated_rotors_and_a_replayed_one_is_dropped():
    emu = RigEmulator(0, rate_hz=100.0, lock_yaw=True, key=KEY)
    runner = _run(emu, 2.0)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(1.0)
    try:
        attacker = Signer(os.urandom(32), CMD_LABEL)
        for i in range(30):  # an attacker without the key: full main rotor
            client.sendto(attacker.seal(encode_command(Command(i, 5.0, 2.5))), emu.address)
            time.sleep(0.01)
        assert emu.commands == 0 and emu.v == (2.5, 2.5)  # nothing applied: the rotors stay at rest
        bridge = Signer(KEY, CMD_LABEL)
        sealed = bridge.seal(encode_command(Command(1, 4.0, 2.5)))
        client.sendto(sealed, emu.address)
        reply = client.recv(256)
        meas = decode_measurement(Verifier(KEY, MEAS_LABEL).open(reply, MEAS_SIZE))  # the gateway signs its measurements
        assert meas.seq > 0
        for _ in range(5):
            client.sendto(sealed, emu.address)  # the captured datagram again
        time.sleep(0.1)
        runner.join(timeout=5.0)
    finally:
        client.close()
    assert emu.commands == 1 and emu.v == (4.0, 2.5)
    assert emu.dropped() == {"bad": 0, "foreign": 0, "unauthenticated": 30, "replayed": 5, "stale": 0}


def _outward_address() -> str | None:
    """This machine's own non-loopback IPv4 address, if it has one (a connected UDP socket sends nothing)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.123", 9))
        except OSError:
            return None
        addr = s.getsockname()[0]
    return None if addr.startswith("127.") else addr


def test_without_a_key_the_gateway_takes_commands_from_loopback_only():
    outward = _outward_address()
    if outward is None:
        pytest.skip("this machine has no non-loopback address to send from")
    emu = RigEmulator(0, host="0.0.0.0", rate_hz=100.0, lock_yaw=True)
    runner = _run(emu, 1.0)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as local:
            local.sendto(encode_command(Command(1, 3.0, 2.5)), ("127.0.0.1", emu.address[1]))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as outside:  # from this machine's network address: not loopback
            outside.bind((outward, 0))
            outside.sendto(encode_command(Command(2, 5.0, 5.0)), (outward, emu.address[1]))
        time.sleep(0.2)
    finally:
        runner.join(timeout=5.0)
    assert emu.commands == 1 and emu.v == (3.0, 2.5) and emu.foreign == 1
