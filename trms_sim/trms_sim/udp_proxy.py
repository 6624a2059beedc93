"""A faulty network between the bridge and the rig's gateway: a UDP proxy that drops, delays and reorders.

    python -m trms_sim.udp_proxy --listen 5700 --to 127.0.0.1:5600 --drop 0.05 --delay-ms 20 --jitter-ms 10 --reorder 0.05

The bridge talks to the proxy as to the gateway (``rig_port`` = the proxy's port); the proxy forwards
every datagram to the gateway and the gateway's answers back to the last client, each direction
independently: dropped with probability ``drop``, held for ``delay_ms`` plus a uniform
``0..jitter_ms``, and with probability ``reorder`` held one extra ``reorder_ms`` so that later
datagrams overtake it. Seeded, so a run's faults can be repeated. Counts what it did per direction.
Plain Python (sockets, one thread), no ROS.
"""

from __future__ import annotations

import argparse
import heapq
import random
import select
import socket
import sys
import time
from dataclasses import dataclass, field

__all__ = ["Faults", "UdpProxy", "main"]


@dataclass(frozen=True)
class Faults:
    """What the link does to each datagram (both directions)."""

    drop: float = 0.0  # probability
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    reorder: float = 0.0  # probability of being held back by reorder_ms
    reorder_ms: float = 15.0

    def __post_init__(self) -> None:
        for name in ("drop", "reorder"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        for name in ("delay_ms", "jitter_ms", "reorder_ms"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must not be negative, got {getattr(self, name)!r}")


@dataclass
class _Counts:
    forwarded: int = 0
    dropped: int = 0
    reordered: int = 0
    delays_ms: list[float] = field(default_factory=list)


class UdpProxy:
    """The proxy: ``listen`` for the client (the bridge), ``target`` the gateway."""

    def __init__(self, target: tuple[str, int], faults: Faults, *, listen_port: int = 0, host: str = "127.0.0.1", seed: int = 0) -> None:
        self.target, self.faults = target, faults
        self.rng = random.Random(seed)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind((host, listen_port))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind((host, 0))
        self.address = self.front.getsockname()
        self.client: tuple[str, int] | None = None
        self.counts = {"to_gateway": _Counts(), "to_client": _Counts()}
        self._queue: list[tuple[float, int, str, bytes]] = []  # (due, order, direction, data)
        self._n = 0
        self._stop = False

    def stop(self) -> None:
        """End :meth:`run` (from another thread) once what is queued has gone out."""
        self._stop = True

    def _schedule(self, direction: str, data: bytes) -> None:
        c, f = self.counts[direction], self.faults
        if self.rng.random() < f.drop:
            c.dropped += 1
            return
        delay = f.delay_ms + self.rng.uniform(0.0, f.jitter_ms)
        if self.rng.random() < f.reorder:
            delay += f.reorder_ms
            c.reordered += 1
        c.delays_ms.append(delay)
        self._n += 1
        heapq.heappush(self._queue, (time.monotonic() + delay * 1e-3, self._n, direction, data))

    def _flush(self) -> None:
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            if direction == "to_gateway":
                self.back.sendto(data, self.target)
            elif self.client is not None:
                self.front.sendto(data, self.client)
            self.counts[direction].forwarded += 1

    def run(self, duration_s: float | None = None) -> None:
        """Forward until ``duration_s`` (or KeyboardInterrupt); then close the sockets."""
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while (end is None or time.monotonic() < end) and not (self._stop and not self._queue):
                wait = 0.05 if not self._queue else max(0.0, self._queue[0][0] - time.monotonic())
                ready, _, _ = select.select([self.front, self.back], [], [], min(wait, 0.05))
                for s in ready:
                    data, addr = s.recvfrom(2048)
                    if s is self.front:
                        self.client = addr
                        self._schedule("to_gateway", data)
                    else:
                        self._schedule("to_client", data)
                self._flush()
        except KeyboardInterrupt:
            pass
        finally:
            self.front.close()
            self.back.close()

    def summary(self) -> str:
        """One line per direction."""
        parts = []
        for d, c in self.counts.items():
            mean = sum(c.delays_ms) / len(c.delays_ms) if c.delays_ms else 0.0
            parts.append(f"{d}: {c.forwarded} forwarded, {c.dropped} dropped, {c.reordered} reordered, mean delay {mean:.1f} ms")
        return "; ".join(parts)


def main(argv: list[str] | None = None, prog: str = "trms rig proxy") -> int:
    """Entry point: ``python -m trms_sim.udp_proxy``; prints ``proxy on HOST:PORT`` when ready."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--listen", type=int, default=0, help="port the bridge sends to (0: any free one, printed)")
    ap.add_argument("--to", required=True, help="the gateway, HOST:PORT")
    ap.add_argument("--drop", type=float, default=0.0)
    ap.add_argument("--delay-ms", type=float, default=0.0)
    ap.add_argument("--jitter-ms", type=float, default=0.0)
    ap.add_argument("--reorder", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None)
    args = ap.parse_args(argv)
    host, _, port = args.to.rpartition(":")
    try:
        proxy = UdpProxy((host, int(port)), Faults(args.drop, args.delay_ms, args.jitter_ms, args.reorder), listen_port=args.listen,
                         seed=args.seed)
    except (ValueError, OSError) as exc:
        print(f"udp_proxy: {exc}", file=sys.stderr)
        return 2
    print(f"proxy on {proxy.address[0]}:{proxy.address[1]} -> {args.to}", flush=True)
    proxy.run(args.duration)
    print(f"stopped: {proxy.summary()}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
