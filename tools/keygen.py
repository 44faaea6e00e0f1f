"""``quad-keygen FILE``: write a new 32-byte MAVLink 2 signing secret, readable by its owner only.

The file holds the raw 32 bytes (no text); give the same file to ``plant-sitl``, ``offboard``
and ``mavtail`` with ``--signing-key FILE``.
"""

from __future__ import annotations

import argparse
import os
import secrets
import sys
from collections.abc import Sequence

KEY_BYTES = 32


def write_key(path: str | os.PathLike, force: bool = False) -> bytes:
    """Create ``path`` with mode 0600 holding a fresh random key; returns the key.

    Refuses to replace an existing file unless ``force``."""
    key = secrets.token_bytes(KEY_BYTES)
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
    args = p.parse_args(argv)
    try:
        write_key(args.file, force=args.force)
    except OSError as exc:
        print(f"quad-keygen: {exc}", file=sys.stderr)
        return 2
    print(f"quad-keygen: wrote a {KEY_BYTES}-byte signing key to {args.file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
