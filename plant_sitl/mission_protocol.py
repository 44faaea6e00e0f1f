"""The MAVLink mission protocol (missions, fences, rally points) as PX4 and ArduPilot answer it.

A pure state machine: :meth:`MissionProtocol.handle` takes one received mission message, the
index of the link it came on, a read-only :class:`View` (system and component id, flavour, home,
time) and the vehicle's lists (``plant_sitl.mission_store.MissionStore``, only read), and
returns the actions for the server to carry out: :class:`Reply` (a message to send), :class:`Text`
(a STATUSTEXT), :class:`Store` (a list replaced) and :class:`Current` (the mission's current item
changed). :meth:`MissionProtocol.tick` re-requests a missing item and gives up on a silent peer.

Read from the firmware:

- PX4, ``src/modules/mavlink/mavlink_mission.cpp`` (``MavlinkMissionManager``): one transfer at
  a time. ``handle_mission_count`` starts an upload (0 items: the list is cleared and ACCEPTED;
  more than the type holds: NO_SPACE; a second MISSION_COUNT before item 0 re-requests item 0,
  later one is ERROR "WPM: REJ. CMD: Busy"); ``send_mission_request`` asks in the mode the last
  message of the peer used (``_int_mode``: MISSION_REQUEST_INT after a MISSION_ITEM_INT or
  MISSION_REQUEST_INT, MISSION_REQUEST after the float ones; false at boot);
  ``handle_mission_item_both`` ignores an item of another sequence number, refuses what
  ``parse_mavlink_mission_item`` cannot read (UNSUPPORTED command, UNSUPPORTED_FRAME, with
  "IGN MISSION_ITEM: Invalid item") and a fence or rally command in a mission (ERROR), stores
  the list when the last item came and ACKs ACCEPTED; ``send()`` re-requests after 250 ms
  (``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``) and gives up after 5 s of silence
  (``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT``, "Operation timeout", no ACK).
  ``handle_mission_request_list`` answers MISSION_COUNT; ``handle_mission_request_both`` sends
  the item asked for (the one expected or the one before it again; another is ERROR "WPM: REJ.
  CMD: Req. WP was unexpected"), MISSION_ITEM_INT or MISSION_ITEM as it was asked, with the
  frame's int or float variant. ``handle_mission_clear_all`` clears one type or all
  (MAV_MISSION_TYPE_ALL). ``handle_mission_set_current`` answers nothing (MISSION_CURRENT tells;
  out of the list: "WPM: WP CURR CMD: Not in list"). MISSION_WRITE_PARTIAL_LIST has no handler.
- ArduPilot, ``libraries/GCS_MAVLink/MissionItemProtocol.cpp`` (``handle_mission_count``,
  ``handle_mission_item``, ``handle_mission_request(_int)``,
  ``handle_mission_write_partial_list``, ``update``) and ``MissionItemProtocol_Waypoints.cpp``:
  the mission is truncated to the count at MISSION_COUNT and each item is written as it comes;
  items are asked with MISSION_REQUEST; an item of another sequence number is
  INVALID_SEQUENCE, one from another peer DENIED; the same peer's new MISSION_COUNT restarts
  the upload, another's is DENIED; a request is re-sent after 1 s and the upload is CANCELLED
  after 8 s of silence ("Mission upload timeout"); a complete mission says "Flight plan
  received". Downloads while an upload runs are DENIED. Item 0 of the mission is home
  (``AP_Mission::read_cmd_from_storage`` always reads index 0 as home), so a download starts
  with home and the list always counts it; a request past the end is answered with the
  mission's MISSION_COUNT and ERROR (``get_item``). A DO_JUMP to item 0 or past the list is
  ERROR (``append_item``). MISSION_WRITE_PARTIAL_LIST rewrites a range in place (start or end
  past the list: ERROR, "Flight plan update rejected").

A complete fence list is checked as each firmware checks it before it is stored
(``plant_sitl.geofence.check_upload``: PX4's vertex count, ArduPilot's
``AC_PolyFence_loader::validate_fence``); ArduPilot writes a fence whole at the end
(``MissionItemProtocol_Fence::complete``), not item by item as a mission.

A MISSION_ITEM or MISSION_ITEM_INT with ``current`` 2 or 3 on ArduPilot is a GUIDED command,
not part of this protocol: ``mission_items.is_protocol_item`` says so and the caller handles it
elsewhere. What each list takes and the item refusals: ``plant_sitl.mission_items``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from plant_sitl.geofence import check_upload
from plant_sitl.mission_actions import Action, Current, Reply, Store, Text, View
from plant_sitl.mission_items import (
    is_protocol_item,
    item_fields,
    item_from_message,
    item_refusal,
    listed,
)
from plant_sitl.mission_store import FENCE, MISSION, MISSION_TYPES, RALLY, MissionItem
from quadlink.mav import mavlink

_FENCE_SEVERITY = {"info": mavlink.MAV_SEVERITY_INFO, "warning": mavlink.MAV_SEVERITY_WARNING}

MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL

PX4_RETRY_US = 250_000
"""PX4's ``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``: an item request is sent again after this."""
PX4_TIMEOUT_US = 5_000_000
"""PX4's ``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT``: a transfer silent this long is dropped."""
ARDUPILOT_RETRY_US = 1_000_000
"""ArduPilot's item re-request period (``MissionItemProtocol::update``, no stream slow-down)."""
ARDUPILOT_TIMEOUT_US = 8_000_000
"""ArduPilot's ``upload_timeout_ms``: an upload silent this long is CANCELLED."""

PX4_MAX_ITEMS = {MISSION: 65534, FENCE: 64, RALLY: 32}
"""PX4 SITL's capacity (``dataman.h``: ``NUM_MISSIONS_SUPPORTED`` on POSIX is UINT16_MAX - 1,
``DM_KEY_FENCE_POINTS_MAX``, ``DM_KEY_SAFE_POINTS_MAX``)."""
ARDUPILOT_MAX_ITEMS = {MISSION: 700, FENCE: 70, RALLY: 20}
"""plant-sitl's capacity on the ArduPilot flavour (ArduPilot's depends on the board's storage:
``AP_Mission::num_commands_max``, ``AC_PolyFence_loader``, RALLY_TOTAL)."""


@dataclass
class _Upload:
    link: int
    peer: tuple[int, int]
    mission_type: int
    first: int
    last: int
    items: list[MissionItem]
    next_seq: int
    recv_us: int
    request_us: int
    current: int = -1


@dataclass
class _Download:
    link: int
    peer: tuple[int, int]
    mission_type: int
    count: int
    next_seq: int = 0
    recv_us: int = 0


@dataclass
class _Links:
    int_mode: dict[int, bool] = field(default_factory=dict)


def _peer(msg) -> tuple[int, int]:
    return (msg.get_srcSystem(), msg.get_srcComponent())


def _mission_type(msg) -> int:
    return int(getattr(msg, "mission_type", MISSION) or 0)


class MissionProtocol:
    """One vehicle's mission protocol: at most one upload and one download at a time.

    Attributes
    ----------
    current_seq : int
        The mission's current item (MISSION_CURRENT's ``seq``; ``current`` in a download).
    """

    def __init__(self) -> None:
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        self._links = _Links()
        self._last_upload: tuple[tuple[int, int], int, int] | None = None
        self.current_seq = 0

    @property
    def busy(self) -> bool:
        """Whether a transfer is in progress (:meth:`tick` has something to do)."""
        return self._upload is not None or self._download is not None

    # --- entry points ------------------------------------------------------------------------
    def handle(self, msg, link: int, view: View, store) -> list[Action]:
        """The actions answering one mission message ``msg`` that came on link ``link``.

        Parameters
        ----------
        msg : pymavlink message
            MISSION_COUNT, MISSION_ITEM(_INT), MISSION_REQUEST_LIST, MISSION_REQUEST(_INT),
            MISSION_ACK, MISSION_CLEAR_ALL, MISSION_SET_CURRENT or MISSION_WRITE_PARTIAL_LIST,
            addressed to this vehicle (the caller checks ``target_system``); one for another
            component is ignored (PX4's ``CHECK_SYSID_COMPID_MISSION`` also takes 190, the
            mission planner's).
        link : int
            The index of the link it came on; replies go there.
        view : View
            What the protocol reads of the vehicle.
        store : plant_sitl.mission_store.MissionStore
            The vehicle's lists, only read.

        Returns
        -------
        list of Action
        """
        kind = msg.get_type()
        handler = getattr(self, "_" + kind.lower(), None)
        if handler is None:
            return []
        components = (0, view.component_id) if view.ardupilot else (0, view.component_id, 190)
        if getattr(msg, "target_component", 0) not in components:
            return []
        if kind != "MISSION_ACK" and _mission_type(msg) not in (*MISSION_TYPES, MISSION_TYPE_ALL):
            return [self._ack(link, msg, mavlink.MAV_MISSION_INVALID, _mission_type(msg))]
        return handler(msg, link, view, store)

    def tick(self, view: View) -> list[Action]:
        """Re-request a missing item or give up on a silent peer (call at least every 50 ms)."""
        up = self._upload
        retry_us, timeout_us = (
            (ARDUPILOT_RETRY_US, ARDUPILOT_TIMEOUT_US)
            if view.ardupilot
            else (PX4_RETRY_US, PX4_TIMEOUT_US)
        )
        if up is not None:
            if view.now_us - up.recv_us > timeout_us:
                self._upload = None
                if view.ardupilot:
                    text = Text(mavlink.MAV_SEVERITY_WARNING, "Mission upload timeout")
                    cancel = Reply(up.link, "mission_ack",
                                   (*up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                                    up.mission_type))  # fmt: skip
                    return [text, cancel]
                return [Text(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")]
            if view.now_us - up.request_us > retry_us:
                return [self._request(up, view)]
        down = self._download
        if down is not None and not view.ardupilot and view.now_us - down.recv_us > timeout_us:
            self._download = None
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")]
        return []

    # --- helpers -----------------------------------------------------------------------------
    def _ack(self, link: int, msg, result: int, mission_type: int | None = None) -> Reply:
        mt = _mission_type(msg) if mission_type is None else mission_type
        return Reply(link, "mission_ack", (*_peer(msg), result, mt))

    def _max_items(self, view: View, mission_type: int) -> int:
        table = ARDUPILOT_MAX_ITEMS if view.ardupilot else PX4_MAX_ITEMS
        return table[mission_type]

    def _request(self, up: _Upload, view: View) -> Reply:
        up.request_us = view.now_us
        int_mode = not view.ardupilot and self._links.int_mode.get(up.link, False)
        method = "mission_request_int" if int_mode else "mission_request"
        return Reply(up.link, method, (*up.peer, up.next_seq, up.mission_type))

    @staticmethod
    def listed(view: View, store, mission_type: int) -> tuple[MissionItem, ...]:
        """The list of ``mission_type`` as a download gives it (``mission_items.listed``)."""
        return listed(store.items(mission_type), mission_type, view.ardupilot, view.home)

    # --- upload ------------------------------------------------------------------------------
    def _mission_count(self, msg, link, view, store) -> list[Action]:
        mission_type = _mission_type(msg)
        if mission_type == MISSION_TYPE_ALL:
            return [self._ack(link, msg, mavlink.MAV_MISSION_INVALID)]
        peer = _peer(msg)
        up = self._upload
        if view.ardupilot:
            if self._download is not None and self._download.peer != peer:
                self._download = None
            if up is not None and up.peer != peer:
                return [self._ack(link, msg, mavlink.MAV_MISSION_DENIED)]
        elif up is not None:
            if up.peer == peer and up.next_seq == 0 and up.mission_type == mission_type:
                up.recv_us = view.now_us
                return [self._request(up, view)]
            refused = self._ack(link, msg, mavlink.MAV_MISSION_ERROR)
            if up.peer != peer:
                return [refused]
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy"), refused]
        elif self._download is not None:
            return [
                Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy"),
                self._ack(link, msg, mavlink.MAV_MISSION_ERROR),
            ]
        count = int(msg.count)
        max_items = self._max_items(view, mission_type)
        if count > max_items:
            out: list[Action] = [self._ack(link, msg, mavlink.MAV_MISSION_NO_SPACE)]
            if view.ardupilot:
                out.insert(0, Text(mavlink.MAV_SEVERITY_WARNING,
                                   f"Only {max_items} items are supported"))  # fmt: skip
            return out
        self._upload = None
        out = []
        items = list(store.items(mission_type))
        if view.ardupilot:  # AP_Mission::truncate at the count; items are written as they come
            items = items[:count]
            out.append(Store(mission_type, tuple(items)))
        if count == 0:
            if not view.ardupilot:
                out.append(Store(mission_type, ()))
                if mission_type == MISSION:
                    out.append(Current(0))
            elif mission_type == MISSION:
                out.append(Text(mavlink.MAV_SEVERITY_INFO, "Flight plan received"))
            out.append(self._ack(link, msg, mavlink.MAV_MISSION_ACCEPTED))
            return out
        if not view.ardupilot:
            items = []
        up = _Upload(link, peer, mission_type, 0, count - 1, items, 0, view.now_us, view.now_us)
        self._upload = up
        out.append(self._request(up, view))
        return out

    def _mission_write_partial_list(self, msg, link, view, store) -> list[Action]:
        if not view.ardupilot:
            return []  # PX4's MavlinkMissionManager has no handler for it
        mission_type = _mission_type(msg)
        if mission_type == MISSION_TYPE_ALL:
            return [self._ack(link, msg, mavlink.MAV_MISSION_INVALID)]
        n = len(self.listed(view, store, mission_type))
        start, end = int(msg.start_index), int(msg.end_index)
        if start > n or end > n or end < start or start < 0:
            return [
                Text(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected"),
                self._ack(link, msg, mavlink.MAV_MISSION_ERROR),
            ]
        if self._upload is not None and self._upload.peer != _peer(msg):
            return [self._ack(link, msg, mavlink.MAV_MISSION_DENIED)]
        items = list(store.items(mission_type))
        up = _Upload(link, _peer(msg), mission_type, start, end, items, start,
                     view.now_us, view.now_us)  # fmt: skip
        self._upload = up
        return [self._request(up, view)]

    def _mission_item(self, msg, link, view, store) -> list[Action]:
        return self._item(msg, link, view, float_message=True)

    def _mission_item_int(self, msg, link, view, store) -> list[Action]:
        return self._item(msg, link, view, float_message=False)

    def _item(self, msg, link, view, float_message: bool) -> list[Action]:
        if not is_protocol_item(msg, view.ardupilot):
            return []
        if not view.ardupilot:
            self._links.int_mode[link] = not float_message
        up = self._upload
        peer = _peer(msg)
        seq = int(msg.seq)
        if up is None:
            if view.ardupilot:
                return [self._ack(link, msg, mavlink.MAV_MISSION_ERROR)]
            last = self._last_upload
            if last is not None and last[0] == peer and last[1] == seq + 1:
                return [self._ack(link, msg, mavlink.MAV_MISSION_ACCEPTED, last[2])]
            return [
                Text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer"),
                self._ack(link, msg, mavlink.MAV_MISSION_ERROR),
            ]
        if view.ardupilot:
            if seq != up.next_seq:
                return [self._ack(up.link, msg, mavlink.MAV_MISSION_INVALID_SEQUENCE,
                                  up.mission_type)]  # fmt: skip
            if peer != up.peer:
                return [self._ack(up.link, msg, mavlink.MAV_MISSION_DENIED, up.mission_type)]
        else:
            if peer != up.peer:
                return [Text(mavlink.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")]
            if _mission_type(msg) != up.mission_type:
                return [self._ack(up.link, msg, mavlink.MAV_MISSION_ERROR, up.mission_type)]
            up.recv_us = view.now_us
            if seq != up.next_seq:
                return []  # PX4 ignores an item it did not ask for and asks again later
        item = item_from_message(msg)
        refusal = item_refusal(item, up.mission_type, view.ardupilot, float_message)
        if refusal is None and view.ardupilot and item.command == mavlink.MAV_CMD_DO_JUMP:
            target = int(item.param1)
            if target == 0 or (target >= len(up.items) and target > up.last):
                refusal = mavlink.MAV_MISSION_ERROR
        if refusal is not None:
            self._upload = None
            out: list[Action] = []
            if not view.ardupilot:
                out.append(Text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Invalid item"))
            out.append(self._ack(up.link, msg, refusal, up.mission_type))
            return out
        out = []
        if view.ardupilot:
            if seq < len(up.items):
                up.items[seq] = item
            elif seq == len(up.items):
                up.items.append(item)
            else:
                self._upload = None
                return [self._ack(up.link, msg, mavlink.MAV_MISSION_ERROR, up.mission_type)]
            if up.mission_type != FENCE:  # a fence is written whole, once checked (below)
                out.append(Store(up.mission_type, tuple(up.items)))
        else:
            up.items.append(item)
            if msg.current:
                up.current = seq
        up.recv_us = view.now_us
        up.next_seq = seq + 1
        if up.next_seq <= up.last:
            out.append(self._request(up, view))
            return out
        self._upload = None
        if up.mission_type == FENCE:
            fence = check_upload(up.items, view.ardupilot)  # plant_sitl.geofence
            if not fence.ok:
                out += [Text(_FENCE_SEVERITY[level], text) for level, text in fence.notices]
                return [*out, self._ack(up.link, msg, fence.result, FENCE)]
            if view.ardupilot:
                out.append(Store(FENCE, tuple(up.items)))
        if not view.ardupilot:
            out.append(Store(up.mission_type, tuple(up.items)))
            if up.mission_type == MISSION:
                out.append(Current(max(0, up.current)))
            self._last_upload = (up.peer, up.next_seq, up.mission_type)
        elif up.mission_type == MISSION:
            out.append(Text(mavlink.MAV_SEVERITY_INFO, "Flight plan received"))
        out.append(self._ack(up.link, msg, mavlink.MAV_MISSION_ACCEPTED, up.mission_type))
        return out

    # --- download ----------------------------------------------------------------------------
    def _mission_request_list(self, msg, link, view, store) -> list[Action]:
        mission_type = _mission_type(msg)
        if mission_type == MISSION_TYPE_ALL:
            return [self._ack(link, msg, mavlink.MAV_MISSION_INVALID)]
        peer = _peer(msg)
        if view.ardupilot:
            if self._upload is not None:
                return [self._ack(link, msg, mavlink.MAV_MISSION_DENIED)]
        else:
            down = self._download
            if down is not None and down.next_seq >= down.count:
                self._download = None
            down = self._download
            busy = self._upload is not None or (
                down is not None and (down.peer != peer or down.mission_type != mission_type)
            )
            if busy:
                return [Text(mavlink.MAV_SEVERITY_INFO,
                             "Mission download request ignored, already active")]  # fmt: skip
        count = len(self.listed(view, store, mission_type))
        self._download = _Download(link, peer, mission_type, count, 0, view.now_us)
        return [Reply(link, "mission_count", (*peer, count, mission_type))]

    def _mission_request(self, msg, link, view, store) -> list[Action]:
        return self._send_item(msg, link, view, store, int_message=False)

    def _mission_request_int(self, msg, link, view, store) -> list[Action]:
        return self._send_item(msg, link, view, store, int_message=True)

    def _send_item(self, msg, link, view, store, int_message: bool) -> list[Action]:
        mission_type = _mission_type(msg)
        seq = int(msg.seq)
        peer = _peer(msg)
        if view.ardupilot:
            if self._upload is not None:
                return [self._ack(link, msg, mavlink.MAV_MISSION_DENIED)]
            items = self.listed(view, store, mission_type)
            if seq >= len(items):
                out: list[Action] = []
                if mission_type == MISSION:
                    out.append(Reply(link, "mission_count", (*peer, len(items), MISSION)))
                return [*out, self._ack(link, msg, mavlink.MAV_MISSION_ERROR)]
            return [self._item_reply(link, peer, seq, items[seq], mission_type, int_message, view)]
        self._links.int_mode[link] = int_message
        down = self._download
        if down is None:
            if self._upload is not None:
                return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")]
            return []  # PX4 ignores a request outside a download without a word
        if peer != down.peer:
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: partner id mismatch")]
        if mission_type != down.mission_type:
            return []
        down.recv_us = view.now_us
        items = self.listed(view, store, mission_type)
        if seq == down.next_seq and seq < down.count:
            down.next_seq += 1
        elif seq != down.next_seq - 1 or seq >= len(items):
            self._download = None
            return [
                self._ack(link, msg, mavlink.MAV_MISSION_ERROR),
                Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected"),
            ]
        return [self._item_reply(link, peer, seq, items[seq], mission_type, int_message, view)]

    def _item_reply(self, link, peer, seq, item: MissionItem, mission_type, int_message, view):
        current = mission_type == MISSION and seq == self.current_seq
        method, fields = item_fields(seq, item, mission_type, current, int_message, view.ardupilot)
        return Reply(link, method, (*peer, *fields))

    def _mission_ack(self, msg, link, view, store) -> list[Action]:
        down = self._download
        if down is not None and _peer(msg) == down.peer:
            self._download = None
        up = self._upload
        if (
            up is not None
            and not view.ardupilot
            and _peer(msg) == up.peer
            and msg.type == mavlink.MAV_MISSION_UNSUPPORTED
        ):  # PX4 tries the other item kind when the peer does not take the one it asked for
            self._links.int_mode[up.link] = not self._links.int_mode.get(up.link, False)
            return [self._request(up, view)]
        if (
            up is not None
            and _peer(msg) == up.peer
            and (msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED)
        ):
            self._upload = None
        return []

    # --- clear, current ----------------------------------------------------------------------
    def _mission_clear_all(self, msg, link, view, store) -> list[Action]:
        if self._upload is not None:
            if view.ardupilot:
                return [self._ack(link, msg, mavlink.MAV_MISSION_ERROR)]
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")]
        mission_type = _mission_type(msg)
        types = MISSION_TYPES if mission_type == MISSION_TYPE_ALL else (mission_type,)
        out: list[Action] = [Store(t, ()) for t in types]
        if MISSION in types:
            out.append(Current(0))
        out.append(self._ack(link, msg, mavlink.MAV_MISSION_ACCEPTED))
        return out

    def _mission_set_current(self, msg, link, view, store) -> list[Action]:
        seq = int(msg.seq)
        n = len(self.listed(view, store, MISSION))
        if self._upload is not None and not view.ardupilot:
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN WP CURR CMD: Busy")]
        if seq >= n:
            if view.ardupilot:
                return []
            return [Text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")]
        return [Current(seq)]
