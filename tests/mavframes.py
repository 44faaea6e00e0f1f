"""A pymavlink endpoint over a list of frames, for signing tests without sockets."""

from __future__ import annotations

from quadlink.mav import mavlink, mavutil


class Frames:
    """A file-like sink for pymavlink: keeps every packed frame."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


class Endpoint:
    """The part of a mavutil connection that signing uses, over a frame sink."""

    def __init__(self, system: int, component: int) -> None:
        self.sink = Frames()
        self.mav = mavlink.MAVLink(self.sink, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True

    setup_signing = mavutil.mavfile.setup_signing

    def heartbeat(self) -> bytes:
        """A signed (if set up) HEARTBEAT frame as sent."""
        self.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, 8, 0, 0, 4)
        return self.sink.frames[-1]

    def receive(self, frame: bytes) -> str:
        """The type of what the parser makes of ``frame`` ("none" for nothing yet)."""
        msg = self.mav.parse_char(frame)
        return "none" if msg is None else msg.get_type()
