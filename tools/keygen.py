"""``quad-keygen FILE``: write a new 32-byte MAVLink 2 signing secret, readable by its owner only.

The file holds the raw 32 bytes (no text); give the same file to ``plant-sitl``, ``offboard``
and ``mavtail`` with ``--signing-key FILE``. ``--passphrase`` derives the key from a passphrase
read from the terminal or stdin instead, as MAVProxy's ``signing setup``/``signing key``
commands do (SHA-256 of the ASCII passphrase), so that a ground station given the same
passphrase signs with the same key.
"""

from __future__ import annotations

import argparse
import getpass
import hashlib
import os
import secrets
import sys
from collections.abc import Sequence

KEY_BYTES = 32


def key_from_passphrase(passphrase: str) -> bytes:
    """The key MAVProxy derives from ``signing key PASSPHRASE``: SHA-256 of the ASCII text."""
    if not passphrase or not passphrase.isascii() or any(c.isspace() for c in passphrase):
        raise ValueError(
            "the passphrase must be one word of ASCII characters (MAVProxy's signing command "
            "takes a single ASCII word)"
        )
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def write_key(path: str | os.PathLike, force: bool = False, key: bytes | None = None) -> bytes:
    """Create ``path`` with mode 0600 holding ``key`` (default: a fresh random one); returns
    the key. Refuses to replace an existing file unless ``force``."""
    key = secrets.token_bytes(KEY_BYTES) if key is None else key
    if len(key) != KEY_BYTES:
        raise ValueError(f"a signing key has {KEY_BYTES} bytes, not {len(key)}")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL
    if force and os.path.lexists(path):
        os.unlink(path)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise FileExistsError(
            f"{os.fspath(path)!r} exists: not overwriting a key (pass --force to replace it)"
        ) from None
    try:
        os.fchmod(fd, 0o600)  # whatever the umask
        os.write(fd, key)
        os.fsync(fd)
    finally:
        os.close(fd)
    return key


def main(argv: Sequence[str] | None = None) -> int:
    """0 when the key was written, 2 otherwise (with the reason on stderr)."""
    p = argparse.ArgumentParser(
        prog="quad-keygen", description="Write a new 32-byte MAVLink 2 signing key (mode 0600)."
    )
    p.add_argument("file", help="where to write the key")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.add_argument(
        "--passphrase",
        action="store_true",
        help="derive the key from a passphrase (asked on the terminal, or one line of stdin) "
        "as MAVProxy's 'signing key PASSPHRASE' does, instead of drawing a random one",
    )
    args = p.parse_args(argv)
    try:
        key = None
        if args.passphrase:
            if sys.stdin.isatty():
                text = getpass.getpass("passphrase: ")
            else:
                text = sys.stdin.readline().rstrip("\r\n")
            key = key_from_passphrase(text)
        write_key(args.file, force=args.force, key=key)
    except (OSError, ValueError) as exc:
        print(f"quad-keygen: {exc}", file=sys.stderr)
        return 2
    print(f"quad-keygen: wrote a {KEY_BYTES}-byte signing key to {args.file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
