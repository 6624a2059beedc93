"""The faulty-link proxy: drops, delays and reorders as told, seeded, over real UDP."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from trms_sim.udp_proxy import Faults, UdpProxy

pytestmark = pytest.mark.wallclock


def _through(faults: Faults, n: int = 300, gap_s: float = 0.002) -> tuple[list[int], list[float], UdpProxy]:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)  # all datagrams wait here until the sending is done
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.5)
    proxy = UdpProxy(sink.getsockname(), faults, seed=3)
    runner = threading.Thread(target=proxy.run, kwargs={"duration_s": 60.0}, daemon=True)
    runner.start()
    sent_at = {}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as src:
        for i in range(n):
            sent_at[i] = time.monotonic()
            src.sendto(i.to_bytes(4, "little"), proxy.address)
            time.sleep(gap_s)
        got, delays = [], []
        while True:
            try:
                data = sink.recv(64)
            except TimeoutError:
                break
            i = int.from_bytes(data, "little")
            got.append(i)
            delays.append((time.monotonic() - sent_at[i]) * 1e3)
    proxy.stop()
    runner.join(timeout=5.0)
    sink.close()
    return got, delays, proxy


def test_the_proxy_drops_about_the_fraction_it_is_told():
    got, _, proxy = _through(Faults(drop=0.2))
    assert 0.12 * 300 <= 300 - len(got) <= 0.28 * 300
    assert proxy.counts["to_gateway"].dropped == 300 - len(got)


def test_the_proxy_delays_and_reorders():
    got, delays, _ = _through(Faults(delay_ms=20.0))
    assert len(got) == 300 and got == sorted(got) and min(delays) >= 19.0
    got, _, proxy = _through(Faults(reorder=0.3, reorder_ms=15.0))
    assert len(got) == 300 and got != sorted(got) and proxy.counts["to_gateway"].reordered > 50


@pytest.mark.parametrize(("kw", "message"), [({"drop": 1.5}, "drop must be a probability"), ({"delay_ms": -1.0}, "must not be negative")])
def test_impossible_faults_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        Faults(**kw)
