"""MAVLink 2 signing: key files, the guard's verdicts, and the far-future forgery that locks out
a genuine sender under pymavlink's own check but not under the guard."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess

import pytest
from mavframes import Endpoint

from quadlink.signing import SignatureGuard, SigningSession, load_key, signature_valid
from tools.keygen import main as keygen_main
from tools.keygen import write_key
from tools.netutil import python_module_command

FAR_FUTURE = 2**47  # 10 µs units: centuries ahead of any sender's clock


def _pair(key: bytes):
    sender = Endpoint(1, 191)
    sender.setup_signing(key, sign_outgoing=True, link_id=3)
    receiver = Endpoint(1, 1)
    guard = SignatureGuard(receiver, SigningSession(key), link_id=0)
    return sender, receiver, guard


def _forged_far_future(system: int, component: int, link_id: int) -> bytes:
    attacker = Endpoint(system, component)
    attacker.setup_signing(os.urandom(32), sign_outgoing=True, link_id=link_id)
    attacker.mav.signing.timestamp = FAR_FUTURE
    return attacker.heartbeat()


def test_guard_accepts_genuine_and_rejects_forged_replayed_unsigned():
    key = os.urandom(32)
    sender, receiver, guard = _pair(key)
    first = sender.heartbeat()
    assert receiver.receive(first) == "HEARTBEAT"
    assert receiver.receive(first) == "BAD_DATA"  # the same frame again: a replay
    unsigned = Endpoint(1, 191).heartbeat()
    assert receiver.receive(unsigned) == "BAD_DATA"
    wrong_key = Endpoint(1, 191)
    wrong_key.setup_signing(os.urandom(32), link_id=3)
    assert receiver.receive(wrong_key.heartbeat()) == "BAD_DATA"
    tampered = bytearray(sender.heartbeat())
    tampered[-7] ^= 0x01  # a timestamp byte: signature no longer matches
    assert receiver.receive(bytes(tampered)) == "BAD_DATA"
    assert receiver.receive(sender.heartbeat()) == "HEARTBEAT"
    assert (guard.forged, guard.replayed, guard.unsigned) == (2, 1, 1)
    assert guard.rejected == 4


def test_far_future_forgery_does_not_lock_out_the_sender():
    key = os.urandom(32)
    sender, receiver, guard = _pair(key)
    assert receiver.receive(sender.heartbeat()) == "HEARTBEAT"
    assert receiver.receive(_forged_far_future(1, 191, 3)) == "BAD_DATA"
    accepted = [receiver.receive(sender.heartbeat()) for _ in range(20)]
    assert accepted == ["HEARTBEAT"] * 20
    assert guard.forged == 1 and guard.replayed == 0


def test_plain_pymavlink_is_locked_out_by_the_same_forgery():
    """The weakness the guard exists for (if pymavlink fixes it, this test says so)."""
    key = os.urandom(32)
    sender = Endpoint(1, 191)
    sender.setup_signing(key, link_id=3)
    receiver = Endpoint(1, 1)
    receiver.setup_signing(key, link_id=0)
    assert receiver.receive(sender.heartbeat()) == "HEARTBEAT"
    assert receiver.receive(_forged_far_future(1, 191, 3)) == "BAD_DATA"
    assert receiver.receive(sender.heartbeat()) == "BAD_DATA"


def test_signed_frames_sent_through_the_guard_verify():
    key = os.urandom(32)
    a = Endpoint(1, 1)
    SignatureGuard(a, SigningSession(key), link_id=1)
    b = Endpoint(1, 191)
    SignatureGuard(b, SigningSession(key), link_id=2)
    frame = a.heartbeat()
    assert signature_valid(key, frame)
    assert not signature_valid(os.urandom(32), frame)
    assert b.receive(frame) == "HEARTBEAT"


def test_keygen_writes_a_private_key_and_refuses_to_overwrite(tmp_path, capsys):
    path = tmp_path / "key"
    assert keygen_main([str(path)]) == 0
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    key = path.read_bytes()
    assert len(key) == 32
    assert load_key(path) == key
    assert keygen_main([str(path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert path.read_bytes() == key
    assert write_key(path, force=True) != key
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600


def test_keygen_derives_the_key_a_passphrase_gives_mavproxy(tmp_path):
    """``quad-keygen --passphrase`` reads one line of stdin and writes SHA-256 of it, the key
    MAVProxy's ``signing key PASSPHRASE`` signs with; a passphrase MAVProxy could not take is
    refused and no file is written."""
    path = tmp_path / "key"
    cmd = python_module_command("tools.keygen", [str(path), "--passphrase"])
    done = subprocess.run(cmd, input="correct-horse\n", capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert load_key(path) == hashlib.sha256(b"correct-horse").digest()
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    for bad in ("two words\n", "\n", "naïve\n"):
        other = tmp_path / f"bad{len(bad)}"
        cmd = python_module_command("tools.keygen", [str(other), "--passphrase"])
        done = subprocess.run(cmd, input=bad, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and "one word of ASCII" in done.stderr, done.stderr
        assert not other.exists()


def test_load_key_explains_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="quad-keygen"):
        load_key(tmp_path / "missing")
    short = tmp_path / "short"
    short.write_bytes(b"x" * 31)
    short.chmod(0o600)
    with pytest.raises(ValueError, match="exactly 32 bytes, got 31"):
        load_key(short)
    open_key = tmp_path / "open"
    open_key.write_bytes(b"x" * 32)
    open_key.chmod(0o644)
    with pytest.raises(ValueError, match="chmod 600"):
        load_key(open_key)
    with pytest.raises(ValueError, match="32 bytes"):
        SigningSession(b"short")
    with pytest.raises(TypeError, match="SigningSession"):
        SignatureGuard(Endpoint(1, 1), b"x" * 32)
