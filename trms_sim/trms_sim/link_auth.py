"""Authenticated datagrams between the bridge and the rig's gateway: HMAC-SHA256 and a replay window.

With a shared key, every datagram of :mod:`trms_sim.rig_protocol` is sent as

    datagram (CRC-sealed, as before) | counter (uint64, little-endian) | HMAC-SHA256(key, label | datagram | counter)

``label`` names the direction (``b"trms-cmd"`` bridge -> gateway, ``b"trms-meas"`` gateway -> bridge),
so a datagram cannot be reflected back the other way. The counter starts at the sender's wall clock
in microseconds and grows by one per datagram, so a restarted sender continues above everything it
sent before. The receiver (:class:`Verifier`) takes a datagram only if its tag is right and its
counter is new: above the highest seen, or within the last ``window`` counters and not seen yet
(UDP may reorder). It counts what it drops: ``unauthenticated`` (wrong tag, wrong length, no key on
one side), ``replayed`` (a counter seen before), ``stale`` (older than the window). Plain Python
(:mod:`hmac`, :mod:`hashlib`), no ROS.

A key file holds at least 32 bytes, raw or as hex text (``openssl rand -hex 32 > rig.key``), and must
not be readable by group or others (``chmod 600 rig.key``): :func:`load_key` refuses it otherwise.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import struct
import time
from pathlib import Path

__all__ = ["KeyFileError", "AuthError", "load_key", "Signer", "Verifier", "CMD_LABEL", "MEAS_LABEL", "TRAILER_SIZE", "MIN_KEY_BYTES"]

CMD_LABEL, MEAS_LABEL = b"trms-cmd", b"trms-meas"
_COUNTER = struct.Struct("<Q")
TAG_SIZE = hashlib.sha256().digest_size
TRAILER_SIZE = _COUNTER.size + TAG_SIZE
MIN_KEY_BYTES = 32


class KeyFileError(ValueError):
    """A key file that cannot be used; the message names the file and the reason."""


class AuthError(ValueError):
    """A datagram that is not taken; ``kind`` is unauthenticated, replayed or stale."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def load_key(path: str | Path) -> bytes:
    """The key in ``path`` (raw bytes, or hex text); KeyFileError if it is unreadable, readable by others, or short."""
    p = Path(path)
    try:
        st = p.stat()
        data = p.read_bytes()
    except OSError as exc:
        raise KeyFileError(f"key file {p}: cannot read it ({exc.strerror or exc})") from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyFileError(f"key file {p}: readable by group or others (mode {stat.S_IMODE(st.st_mode):04o}); "
                           f"chmod 600 {p}")
    text = data.strip()
    try:
        key = bytes.fromhex(text.decode("ascii")) if text and all(c in b"0123456789abcdefABCDEF" for c in text) else data
    except (UnicodeDecodeError, ValueError):
        key = data
    if len(key) < MIN_KEY_BYTES:
        raise KeyFileError(f"key file {p}: {len(key)} bytes of key, at least {MIN_KEY_BYTES} needed "
                           f"(e.g. openssl rand -hex 32 > {p.name})")
    return key


class Signer:
    """Seals outgoing datagrams of one direction with the counter and the tag."""

    def __init__(self, key: bytes, label: bytes, start: int | None = None) -> None:
        self._key, self._label = key, label
        self.counter = int(time.time() * 1e6) if start is None else int(start)

    def seal(self, datagram: bytes) -> bytes:
        """``datagram`` with its counter and tag."""
        self.counter += 1
        c = _COUNTER.pack(self.counter)
        return datagram + c + hmac.new(self._key, self._label + datagram + c, hashlib.sha256).digest()


class Verifier:
    """Checks incoming datagrams of one direction; counts what it drops."""

    def __init__(self, key: bytes, label: bytes, window: int = 256) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1, got {window}")
        self._key, self._label, self.window = key, label, int(window)
        self.highest = -1
        self._seen = 0  # bit i: counter highest - i was taken
        self.unauthenticated = self.replayed = self.stale = 0

    def open(self, data: bytes, size: int | tuple[int, ...]) -> bytes:
        """The datagram inside ``data`` (``size`` bytes without the trailer, or one of the sizes of a tuple: the
        protocol's versions); AuthError (counted) if it is not taken."""
        sizes = (size,) if isinstance(size, int) else tuple(size)
        if len(data) - TRAILER_SIZE not in sizes:
            self.unauthenticated += 1
            expected = " or ".join(str(s + TRAILER_SIZE) for s in sizes)
            raise AuthError("unauthenticated", f"{len(data)} bytes, expected {expected} with the authentication trailer")
        size = len(data) - TRAILER_SIZE
        body, c, tag = data[:size], data[size:size + _COUNTER.size], data[size + _COUNTER.size:]
        if not hmac.compare_digest(tag, hmac.new(self._key, self._label + body + c, hashlib.sha256).digest()):
            self.unauthenticated += 1
            raise AuthError("unauthenticated", "wrong HMAC tag (another key, or altered)")
        (counter,) = _COUNTER.unpack(c)
        if counter > self.highest:
            shift = counter - self.highest
            if self.highest < 0 or shift >= self.window:  # the first, or a jump past the whole window
                self._seen = 1
            else:
                self._seen = ((self._seen << shift) | 1) & ((1 << self.window) - 1)
            self.highest = counter
            return body
        age = self.highest - counter
        if age >= self.window:
            self.stale += 1
            raise AuthError("stale", f"counter {counter} is {age} behind the newest, outside the window of {self.window}")
        if self._seen >> age & 1:
            self.replayed += 1
            raise AuthError("replayed", f"counter {counter} was taken before")
        self._seen |= 1 << age
        return body

    def counts(self) -> dict[str, int]:
        """What was dropped, by reason."""
        return {"unauthenticated": self.unauthenticated, "replayed": self.replayed, "stale": self.stale}


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8 and ::1."""
    return host.startswith("127.") or host == "::1" or host == "localhost"


def private_key_file(path: str | Path, key: bytes | None = None) -> Path:
    """Write a new random key (or ``key``) as hex to ``path`` with mode 0600; for set-up and tests."""
    p = Path(path)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write((key or os.urandom(MIN_KEY_BYTES)).hex() + "\n")
    return p
