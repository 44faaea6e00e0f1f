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
    for delay_ms in (40, 41, 300, 39, 42):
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
