"""The lossy-link proxy on real loopback sockets: seeded faults, counts, order, outages."""

from __future__ import annotations

import socket

import pytest

from tools.linkproxy import LinkFaults, LinkProxy, loopback_address, main
from tools.netutil import free_udp_ports


def _udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.settimeout(0.5)
    return s


def _drain(sock: socket.socket, quiet_s: float = 0.3, got: list | None = None) -> list[bytes]:
    """Everything that arrives until the socket stays quiet for ``quiet_s``."""
    got = [] if got is None else got
    sock.settimeout(quiet_s)
    while True:
        try:
            got.append(sock.recvfrom(2048)[0])
        except TimeoutError:
            return got


def _through(faults: LinkFaults, seed: int, n: int = 400) -> tuple[list[int], LinkProxy]:
    """Send n numbered datagrams vehicle -> offboard through a proxy; the numbers received."""
    vehicle_port, offboard_port = free_udp_ports(2)
    with _udp() as vehicle, _udp(offboard_port) as offboard:
        proxy = LinkProxy(("127.0.0.1", vehicle_port), ("127.0.0.1", offboard_port), faults,
                          seed=seed)  # fmt: skip
        with proxy:
            raw: list[bytes] = []
            for i in range(n):
                vehicle.sendto(i.to_bytes(4, "big"), proxy.vehicle_side)
                if i % 20 == 19:  # read as we go: the socket buffer must not overflow
                    _drain(offboard, 0.005, raw)
            got = [int.from_bytes(d, "big") for d in _drain(offboard, got=raw)]
    return got, proxy


def test_clean_proxy_forwards_both_ways_in_order():
    vehicle_port, offboard_port = free_udp_ports(2)
    proxy = LinkProxy(("127.0.0.1", vehicle_port), ("127.0.0.1", offboard_port))
    with _udp() as vehicle, _udp(offboard_port) as offboard, proxy:
        for i in range(50):
            vehicle.sendto(bytes([i]), proxy.vehicle_side)
        up = _drain(offboard)
        offboard.settimeout(0.5)
        vehicle.sendto(b"hello", proxy.vehicle_side)
        _, proxy_addr = offboard.recvfrom(2048)  # the offboard answers whoever sent
        for i in range(20):
            offboard.sendto(bytes([100 + i]), proxy_addr)
        down = _drain(vehicle)
    assert up == [bytes([i]) for i in range(50)]
    assert down == [bytes([100 + i]) for i in range(20)]
    assert proxy.up.stats.forwarded == 51 and proxy.down.stats.forwarded == 20


def test_loss_duplication_and_reordering_are_seeded_and_counted():
    faults = LinkFaults(loss=0.1, duplicate=0.05, reorder=0.05, reorder_hold_s=0.02)
    got, proxy = _through(faults, seed=7)
    again, _ = _through(faults, seed=7)
    other, _ = _through(faults, seed=8)
    st = proxy.up.stats
    assert sorted(got) == sorted(again)  # same seed, same losses and duplicates
    assert sorted(got) != sorted(other)
    assert 20 <= st.dropped <= 65 and st.duplicated >= 5 and st.reordered >= 5
    assert len(got) == 400 - st.dropped + st.duplicated
    assert len(set(got)) == 400 - st.dropped
    assert got != sorted(got)  # some datagrams were overtaken


def test_delay_keeps_order_without_jitter():
    got, proxy = _through(LinkFaults(delay_s=0.02), seed=1, n=100)
    assert got == list(range(100))
    assert proxy.up.stats.forwarded == 100


def test_outage_drops_everything_until_restored():
    vehicle_port, offboard_port = free_udp_ports(2)
    proxy = LinkProxy(("127.0.0.1", vehicle_port), ("127.0.0.1", offboard_port))
    with _udp() as vehicle, _udp(offboard_port) as offboard, proxy:
        proxy.set_outage(True)
        for i in range(30):
            vehicle.sendto(bytes([i]), proxy.vehicle_side)
        assert _drain(offboard, 0.2) == []
        proxy.set_outage(False)
        for i in range(30):
            vehicle.sendto(bytes([i]), proxy.vehicle_side)
        assert len(_drain(offboard)) == 30
    assert proxy.up.stats.outage_dropped == 30


def test_bad_options_are_explained(capsys):
    with pytest.raises(ValueError, match="not on loopback"):
        loopback_address("10.0.0.1:5000")
    with pytest.raises(ValueError, match="probability"):
        LinkFaults(loss=1.5)
    with pytest.raises(ValueError, match="jitter"):
        LinkFaults(delay_s=0.001, jitter_s=0.005)
    assert main(["--listen", "8.8.8.8:14540"]) == 2
    assert "not on loopback" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--outage", "nonsense"])
