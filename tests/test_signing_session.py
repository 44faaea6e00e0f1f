"""One signing session per process: the replay table shared by every link, and timestamps that
never go back, across links, clock steps and restarts (the stored timestamp beside the key)."""

from __future__ import annotations

import os
import stat

import pytest
from mavframes import Endpoint

from quadlink.signing import (
    NEW_STREAM_WINDOW_TICKS,
    SAVE_INTERVAL_S,
    TICKS_PER_S,
    SignatureGuard,
    SigningSession,
    TimestampStore,
    frame_timestamp,
    ticks_from_unix_s,
)

KEY = bytes(range(32))
NOW_S = 1_765_000_000.0  # a Unix time in December 2025


class _Clock:
    """A settable wall clock (Unix seconds)."""

    def __init__(self, t_s: float = NOW_S) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def _signer(session: SigningSession, link_id: int = 0, system: int = 255) -> Endpoint:
    sender = Endpoint(system, 190)
    SignatureGuard(sender, session, link_id)
    return sender


def test_ticks_count_10_us_since_2015():
    assert ticks_from_unix_s(1_420_070_400.0) == 0
    assert ticks_from_unix_s(1_420_070_401.5) == 150_000
    assert ticks_from_unix_s(0.0) == 0  # a clock before 2015 is not negative


def test_a_frame_heard_on_one_link_is_a_replay_on_every_other_link():
    vehicle = SigningSession(KEY)
    api, gcs = Endpoint(1, 1), Endpoint(1, 1)
    api_guard, gcs_guard = SignatureGuard(api, vehicle, 0), SignatureGuard(gcs, vehicle, 1)
    arm = _signer(SigningSession(KEY)).heartbeat()
    assert api.receive(arm) == "HEARTBEAT"
    assert gcs.receive(arm) == "BAD_DATA"
    assert (gcs_guard.replayed, gcs_guard.forged, api_guard.replayed) == (1, 0, 0)
    assert vehicle.streams == {(255, 190, 0): frame_timestamp(arm)[1]}


def test_separate_tables_per_link_accept_the_same_replay():
    """What the shared table prevents: pymavlink's own per-connection tables accept it."""
    api, gcs = Endpoint(1, 1), Endpoint(1, 1)
    api.setup_signing(KEY, link_id=0)
    gcs.setup_signing(KEY, link_id=1)
    arm = _signer(SigningSession(KEY)).heartbeat()
    assert api.receive(arm) == "HEARTBEAT" and gcs.receive(arm) == "HEARTBEAT"


def test_newer_frames_of_a_stream_pass_on_any_link_and_streams_are_kept_apart():
    vehicle = SigningSession(KEY)
    links = [Endpoint(1, 1) for _ in range(2)]
    for i, link in enumerate(links):
        SignatureGuard(link, vehicle, i)
    sender = _signer(SigningSession(KEY), link_id=4)
    other = _signer(SigningSession(KEY), link_id=4, system=254)
    assert [links[i % 2].receive(sender.heartbeat()) for i in range(6)] == ["HEARTBEAT"] * 6
    assert links[1].receive(other.heartbeat()) == "HEARTBEAT"
    assert set(vehicle.streams) == {(255, 190, 4), (254, 190, 4)}


def test_a_new_stream_more_than_a_minute_behind_is_refused():
    clock = _Clock()
    vehicle = SigningSession(KEY, clock=clock)
    link = Endpoint(1, 1)
    guard = SignatureGuard(link, vehicle)
    old = _signer(SigningSession(KEY, clock=_Clock(NOW_S - 61.0))).heartbeat()
    recent = _signer(SigningSession(KEY, clock=_Clock(NOW_S - 59.0)), link_id=1).heartbeat()
    assert link.receive(old) == "BAD_DATA" and guard.replayed == 1
    assert link.receive(recent) == "HEARTBEAT"
    assert NEW_STREAM_WINDOW_TICKS == 60 * TICKS_PER_S


def test_timestamps_rise_by_one_per_frame_across_links_and_follow_the_clock():
    clock = _Clock()
    session = SigningSession(KEY, clock=clock)
    a, b = _signer(session, 0), _signer(session, 1)
    stamps = [frame_timestamp(x.heartbeat())[1] for x in (a, b, a, b)]
    start = ticks_from_unix_s(NOW_S)
    assert stamps == [start, start + 1, start + 2, start + 3]
    clock.t_s += 1.0
    assert frame_timestamp(a.heartbeat())[1] == ticks_from_unix_s(NOW_S + 1.0)


def test_a_clock_stepped_back_never_takes_the_timestamps_back():
    clock = _Clock()
    session = SigningSession(KEY, clock=clock)
    sender = _signer(session)
    before = frame_timestamp(sender.heartbeat())[1]
    clock.t_s -= 3600.0
    after = [frame_timestamp(sender.heartbeat())[1] for _ in range(3)]
    assert after == [before + 1, before + 2, before + 3]


def test_an_accepted_frame_from_ahead_moves_our_timestamp_up():
    """pymavlink's rule: a process never signs behind what it accepted."""
    session = SigningSession(KEY, clock=_Clock())
    link = Endpoint(1, 1)
    SignatureGuard(link, session)
    ahead = _signer(SigningSession(KEY, clock=_Clock(NOW_S + 100.0))).heartbeat()
    assert link.receive(ahead) == "HEARTBEAT"
    assert frame_timestamp(link.heartbeat())[1] >= frame_timestamp(ahead)[1]


def test_a_restart_in_the_same_tick_starts_past_everything_stored(tmp_path):
    store = TimestampStore(tmp_path / "key.timestamp")
    clock = _Clock()
    first = SigningSession(KEY, store, clock=clock)
    sender = _signer(first)
    used = [frame_timestamp(sender.heartbeat())[1] for _ in range(50)]
    assert first.close() is None
    restarted = SigningSession(KEY, store, clock=clock)  # same clock reading: same tick
    assert frame_timestamp(_signer(restarted).heartbeat())[1] > max(used)
    assert stat.S_IMODE(os.stat(store.path).st_mode) == 0o600


def test_a_restart_with_the_clock_set_back_starts_past_everything_stored(tmp_path):
    store = TimestampStore(tmp_path / "key.timestamp")
    first = SigningSession(KEY, store, clock=_Clock())
    last = frame_timestamp(_signer(first).heartbeat())[1]
    first.close()
    restarted = SigningSession(KEY, store, clock=_Clock(NOW_S - 86400.0))
    assert frame_timestamp(_signer(restarted).heartbeat())[1] > last


def test_the_timestamp_is_stored_while_signing_at_least_every_save_interval(tmp_path):
    store = TimestampStore(tmp_path / "key.timestamp")
    clock = _Clock()
    sender = _signer(SigningSession(KEY, store, clock=clock))
    stored_at_start = store.load()
    clock.t_s += SAVE_INTERVAL_S - 0.5
    sender.heartbeat()
    assert store.load() == stored_at_start  # not yet due
    clock.t_s += 1.0
    sent = frame_timestamp(sender.heartbeat())[1]
    assert store.load() >= sent  # stored while signing, without close()
    assert SAVE_INTERVAL_S <= 60.0  # the specification: at least once a minute


def test_processes_sharing_a_key_never_lower_its_stored_timestamp(tmp_path):
    store = TimestampStore(tmp_path / "key.timestamp")
    ahead = SigningSession(KEY, store, clock=_Clock(NOW_S + 500.0))
    ahead.close()
    high = store.load()
    behind = SigningSession(KEY, store, clock=_Clock(NOW_S))  # starts past `high` anyway
    behind.close()
    assert store.load() >= high
    assert store.raise_to(5) == store.load()  # a lower value is not written


def test_from_key_file_keeps_the_timestamp_beside_the_key(tmp_path):
    key_path = tmp_path / "key.bin"
    key_path.write_bytes(KEY)
    key_path.chmod(0o600)
    session = SigningSession.from_key_file(key_path)
    assert (tmp_path / "key.bin.timestamp").exists()
    assert TimestampStore.beside_key(key_path).load() >= ticks_from_unix_s(NOW_S)
    assert session.close() is None


def test_a_malformed_timestamp_file_is_explained(tmp_path):
    path = tmp_path / "key.timestamp"
    path.write_text("yesterday\n")
    with pytest.raises(ValueError, match=r"not a timestamp.*delete it to start from the clock"):
        SigningSession(KEY, TimestampStore(path))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_key_folder_is_explained(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    key_path = folder / "key.bin"
    key_path.write_bytes(KEY)
    key_path.chmod(0o600)
    folder.chmod(0o500)
    try:
        with pytest.raises(OSError, match="must be writable"):
            SigningSession.from_key_file(key_path)
    finally:
        folder.chmod(0o700)


def test_an_unwritable_timestamp_file_is_explained(tmp_path):
    """As root too: a folder in place of the file cannot be opened for writing."""
    (tmp_path / "key.timestamp").mkdir()
    with pytest.raises(OSError, match="cannot keep the signing timestamp"):
        SigningSession(KEY, TimestampStore(tmp_path / "key.timestamp"))
