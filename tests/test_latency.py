"""The TIMESYNC latency probe (offboard.latency) and the --latency-ms option."""

from __future__ import annotations

import pytest

from offboard.cli import main as offboard_main
from offboard.latency import MAX_PLAUSIBLE_S, LatencyProbe


def test_probe_takes_the_median_of_plausible_replies():
    probe = LatencyProbe(wanted=5)
    stamp_us = 1_234_567
    ts1 = LatencyProbe.ts1_for(stamp_us)
    assert ts1 == stamp_us * 1000
    for delay_ms in (40, 41, 150, 39, 42):  # one late reply: the median ignores it
        probe.on_reply(ts1 + delay_ms * 1_000_000, ts1)
    assert probe.finished and probe.latency_s() == pytest.approx(0.041)
    probe.on_reply(ts1 + 10**6, ts1)  # after it finished: not taken
    assert probe.ignored == 1 and len(probe.delays_s) == 5


def test_probe_ignores_what_cannot_answer_its_requests():
    probe = LatencyProbe(wanted=3)
    probe.on_reply(1_000, 2_000)  # negative: someone else's clock
    probe.on_reply(int((MAX_PLAUSIBLE_S + 0.1) * 1e9), 0)
    assert probe.ignored == 2 and not probe.finished and probe.latency_s() is None
    probe.on_reply(5_000_000, 0)
    assert probe.latency_s() is None  # fewer than three replies: not trusted
    assert probe.latency_s(least=1) == pytest.approx(0.005)
    with pytest.raises(ValueError, match="wanted"):
        LatencyProbe(wanted=0)


@pytest.mark.parametrize("value", ["fast", "-5", "nan", "600"])
def test_bad_latency_option_is_refused(value, capsys):
    with pytest.raises(SystemExit) as exc:
        offboard_main(["--latency-ms", value])
    assert exc.value.code == 2
    assert "--latency-ms" in capsys.readouterr().err


def test_runner_flies_uncompensated_when_the_vehicle_never_answers_timesync():
    """A vehicle without TIMESYNC: the offboard waits at most latency_probe_s after the pre-arm
    stream, says so, and turns compensation off; with replies it uses their median."""
    from offboard.link import VehicleLink
    from offboard.missions import get_mission
    from offboard.nominal_vehicle import load_vehicle
    from offboard.runner import OffboardConfig, OffboardRunner
    from tools.netutil import free_udp_ports

    said: list[str] = []
    link = VehicleLink(f"udpin:127.0.0.1:{free_udp_ports(1)[0]}")
    try:
        config = OffboardConfig(prearm_stream_s=0.5, latency_probe_s=2.0)
        runner = OffboardRunner(link, get_mission("hover"), load_vehicle(), config,
                                say=said.append)  # fmt: skip
        runner._stream_since_us = 10_000_000
        assert not runner._latency_known(11_000_000)
        assert runner._latency_known(12_500_000) and runner.latency_compensated_s == 0.0
        assert "no TIMESYNC answers" in said[-1] and "--latency-ms" in said[-1]

        answered = OffboardRunner(link, get_mission("hover"), load_vehicle(), config,
                                  say=said.append)  # fmt: skip
        answered._stream_since_us = 10_000_000
        for _ in range(20):
            answered._probe.on_reply(31_000_000, 0)
        assert answered._latency_known(10_600_000) and answered.latency_compensated_s == 0.03
        assert "delay 31.0 ms" in said[-1] and "predicting 30 ms ahead" in said[-1]
    finally:
        link.close()
