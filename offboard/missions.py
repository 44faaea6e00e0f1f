"""Missions (pure math): a trajectory plus the times that frame a flight.

A mission starts at rest on the ground with the motors off, takes off at ``t_takeoff_s``, flies
its trajectory and is scored from ``t_track_s`` to ``t_end_s``. :func:`with_landing` appends a
smooth descent to the ground after which the motors are switched off.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from offboard.control.types import Reference
from offboard.trajectory import Delayed, Figure8, Hover, Piecewise, SmoothMove, SmoothStop

FIGURE8_PERIOD_S = 64.0 / 3.0
"""Period of Eq. 65's x (and z) component, 2π/(3π/32): one full lap of the figure-8."""
PAPER_T_TAKEOFF_S = 2.0
PAPER_T_FIGURE8_S = 10.0
PAPER_EXTRA_S = 4.0
"""Seconds flown after the first full lap in the default paper mission."""
PAPER_T_END_S = PAPER_T_FIGURE8_S + FIGURE8_PERIOD_S + PAPER_EXTRA_S
"""Default end of the paper mission: one lap of the figure-8 plus 4 s, about 35.3 s."""
GROUND_YAW_RAD = 0.0
"""Heading of the vehicle standing on the ground before take-off (states at zero, paper 5.1)."""
TOUCHDOWN_DEPTH_M = 0.05
"""A landing aims this far below the ground (z = +0.05 m) so that touchdown is firm."""


@dataclass(frozen=True)
class Mission:
    """A flight: trajectory and the times framing it (s, simulated/plant time).

    ``t_takeoff_s``: motors start and the controller takes over; before it the vehicle rests on
    the ground with the motors off. ``t_track_s``: start of the scored part (the figure-8 start).
    ``t_end_s``: end of the flight. ``t_motors_off_s``: after a landing, when the motors stop
    (infinity when the mission does not land). ``airborne_start``: the vehicle starts in the air
    at rest at ``reference(0)`` with the motors running (for simulations only).
    """

    name: str
    trajectory: Piecewise
    t_takeoff_s: float
    t_track_s: float
    t_end_s: float
    t_motors_off_s: float = math.inf
    airborne_start: bool = False

    def __post_init__(self) -> None:
        times = (self.t_takeoff_s, self.t_track_s, self.t_end_s)
        if not all(math.isfinite(t) for t in times):
            raise ValueError(f"mission {self.name!r}: times must be finite, got {times}")
        if not 0.0 <= self.t_takeoff_s <= self.t_track_s < self.t_end_s:
            raise ValueError(
                f"mission {self.name!r}: need 0 <= t_takeoff_s <= t_track_s < t_end_s, got "
                f"t_takeoff_s={self.t_takeoff_s}, t_track_s={self.t_track_s}, "
                f"t_end_s={self.t_end_s}; pick a longer duration"
            )
        if self.t_motors_off_s < self.t_takeoff_s:
            raise ValueError(f"mission {self.name!r}: t_motors_off_s is before t_takeoff_s")

    def reference(self, t_s: float) -> Reference:
        """The reference at time ``t_s`` (s)."""
        return self.trajectory(t_s)

    def active(self, t_s: float) -> bool:
        """True while the motors run: from take-off until the motors are switched off."""
        return self.t_takeoff_s <= t_s < self.t_motors_off_s


def _takeoff_to(t_takeoff_s: float, t_arrive_s: float, p_ned: np.ndarray, yaw: float) -> Piecewise:
    """Rest on the ground below/at the origin, then a smooth climb to ``p_ned`` with yaw ramped
    from the ground heading to ``yaw`` (conventions note 10: a yaw step saturates the motors)."""
    ground = np.zeros(3)
    return Piecewise(
        [
            (0.0, Hover(ground, GROUND_YAW_RAD)),
            (t_takeoff_s, SmoothMove(t_takeoff_s, t_arrive_s, ground, p_ned, GROUND_YAW_RAD, yaw)),
        ]
    )


def figure8_mission(
    t_takeoff_s: float = PAPER_T_TAKEOFF_S,
    t_figure8_s: float = PAPER_T_FIGURE8_S,
    t_end_s: float | None = None,
    laps: float = 1.0,
    extra_s: float = PAPER_EXTRA_S,
    altitude_offset_m: float = 0.0,
    centre_ned: Sequence[float] = (-2.0, 0.0, -1.13),
    amplitude_m: Sequence[float] = (2.0, 1.0, 1.0 / 3.0),
    period_s: float = FIGURE8_PERIOD_S,
    name: str = "figure8",
    airborne_start: bool = False,
) -> Mission:
    """Rest on the ground, take off at ``t_takeoff_s``, climb smoothly to the figure-8's start
    point (yaw ramped to its initial heading), then fly Eq. 65 from ``t_figure8_s``.

    ``t_end_s`` defaults to ``t_figure8_s + laps * period_s + extra_s``. The scored part starts
    at ``t_figure8_s``. With ``airborne_start`` the vehicle instead hovers at the figure-8's
    start point from t = 0 (motors running) until ``t_figure8_s``.
    """
    if not t_figure8_s > t_takeoff_s:
        raise ValueError(
            f"t_figure8_s ({t_figure8_s}) must be after t_takeoff_s ({t_takeoff_s}): the climb "
            "needs time"
        )
    fig8 = Figure8(t_figure8_s, centre_ned, amplitude_m, period_s, altitude_offset_m)
    start = fig8(t_figure8_s)
    if start.p[2] >= 0.0:
        raise ValueError(
            f"the figure-8 starts at z = {start.p[2]:.3f} m, not above the ground (z < 0 in NED): "
            "raise it with altitude_offset_m or move centre_ned"
        )
    if t_end_s is None:
        t_end_s = t_figure8_s + laps * period_s + extra_s
    if airborne_start:
        hold = Piecewise([(0.0, Hover(start.p, start.yaw))])
        return Mission(name, hold.then(t_figure8_s, fig8), 0.0, t_figure8_s, float(t_end_s),
                       airborne_start=True)  # fmt: skip
    climb = _takeoff_to(t_takeoff_s, t_figure8_s, start.p, start.yaw)
    return Mission(name, climb.then(t_figure8_s, fig8), t_takeoff_s, t_figure8_s, float(t_end_s))


def paper_mission(
    t_end_s: float | None = None, altitude_offset_m: float = 0.0, airborne_start: bool = False
) -> Mission:
    """The paper's simulation (Sec. 5.1): take-off at 2 s, figure-8 (Eq. 65) from 10 s.

    The paper gives no reference between 2 s and 10 s: a smooth C4 climb to the figure-8's
    start point (0, 0, −0.797) m with yaw ramped to +π/2 (conventions note 10). Default end: one
    lap (64/3 s) plus 4 s, t = 35.33 s. ``altitude_offset_m`` raises the curve (0.3 m for the
    slung-load runs, as in the paper's experiment). ``airborne_start``: hover at the start point
    from t = 0 instead of taking off (see ``figure8_mission``).
    """
    return figure8_mission(t_end_s=t_end_s, altitude_offset_m=altitude_offset_m, name="paper",
                           airborne_start=airborne_start)  # fmt: skip


def hover_mission(
    altitude_m: float = 1.0,
    hold_s: float = 10.0,
    t_takeoff_s: float = PAPER_T_TAKEOFF_S,
    climb_s: float = 4.0,
    yaw: float = GROUND_YAW_RAD,
    t_end_s: float | None = None,
    altitude_offset_m: float = 0.0,
    airborne_start: bool = False,
) -> Mission:
    """Take off at ``t_takeoff_s``, climb in ``climb_s`` to ``altitude_m`` (+ offset) above the
    origin and hold for ``hold_s``; the hold is the scored part. ``t_end_s`` overrides the end.
    With ``airborne_start`` the vehicle hovers there from t = 0 (motors running) instead."""
    height = altitude_m + altitude_offset_m
    if not (math.isfinite(height) and height > 0.0):
        raise ValueError(f"hover altitude must be > 0 m, got {height}")
    if not climb_s > 0.0:
        raise ValueError(f"climb_s must be > 0, got {climb_s}")
    t_track = t_takeoff_s + climb_s
    if t_end_s is None:
        t_end_s = t_track + hold_s
    p = np.array([0.0, 0.0, -height])
    if airborne_start:
        return Mission("hover", Piecewise([(0.0, Hover(p, yaw))]), 0.0, t_track, float(t_end_s),
                       airborne_start=True)  # fmt: skip
    climb = _takeoff_to(t_takeoff_s, t_track, p, yaw)
    return Mission(
        "hover", climb.then(t_track, Hover(p, yaw)), t_takeoff_s, t_track, float(t_end_s)
    )


def landing_segment(
    t0_s: float,
    p_ned: Sequence[float],
    yaw: float,
    mean_speed_m_s: float = 0.2,
    touchdown_depth_m: float = TOUCHDOWN_DEPTH_M,
) -> SmoothMove:
    """Smooth vertical descent from rest at ``p_ned`` to ``touchdown_depth_m`` below the ground.

    Aiming slightly below z = 0 makes the touchdown firm: a reference exactly on the ground is
    approached asymptotically and the vehicle would hover millimetres above it. The ground
    stops the vehicle at z = 0. Duration = height / ``mean_speed_m_s`` (peak speed 2.46 times
    the mean).
    """
    p0 = np.asarray(p_ned, dtype=float).reshape(3)
    if not np.all(np.isfinite(p0)):
        raise ValueError(f"landing start p_ned must be finite, got {p0.tolist()}")
    if not mean_speed_m_s > 0.0:
        raise ValueError(f"mean_speed_m_s must be > 0, got {mean_speed_m_s}")
    if not 0.0 <= touchdown_depth_m < 1.0:
        raise ValueError(f"touchdown_depth_m must be in [0, 1) m, got {touchdown_depth_m}")
    z_end = touchdown_depth_m
    duration = max((z_end - p0[2]) / mean_speed_m_s, 1e-3)
    return SmoothMove(t0_s, t0_s + duration, p0, [p0[0], p0[1], z_end], yaw, yaw)


def _at_rest(ref: Reference) -> bool:
    moving = (ref.v, ref.a, ref.jerk, ref.snap)
    return all(float(np.max(np.abs(x))) < 1e-9 for x in moving) and (
        abs(ref.yaw_rate) < 1e-9 and abs(ref.yaw_acc) < 1e-9
    )


def with_landing(
    mission: Mission,
    t_land_s: float | None = None,
    p_from_ned: Sequence[float] | None = None,
    yaw: float | None = None,
    mean_speed_m_s: float = 0.2,
    settle_s: float = 1.0,
    stop_s: float = 3.0,
) -> Mission:
    """The mission cut at ``t_land_s`` (default its end), then a landing and motors off.

    With ``p_from_ned`` (an offboard process passes the measured position) the descent starts
    there at once, heading ``yaw`` (default the reference yaw). Without it the landing follows
    on from the reference: if that is still moving at ``t_land_s`` (a figure-8) a
    :class:`SmoothStop` first brings it to rest in ``stop_s`` with no jump in any derivative,
    then the descent starts where it stopped. The descent ends ``TOUCHDOWN_DEPTH_M`` below the
    ground (see :func:`landing_segment`); the reference stays there ``settle_s`` more, then the
    motors stop: ``t_end_s = t_motors_off_s``.
    """
    t_land = mission.t_end_s if t_land_s is None else float(t_land_s)
    if not mission.t_takeoff_s < t_land:
        raise ValueError(f"t_land_s ({t_land}) must be after take-off ({mission.t_takeoff_s})")
    ref = mission.reference(t_land)
    traj = mission.trajectory.until(t_land)
    t_descent = t_land
    if p_from_ned is not None:
        p0 = np.asarray(p_from_ned, dtype=float)
        heading = ref.yaw if yaw is None else float(yaw)
    elif _at_rest(ref):
        p0, heading = ref.p, ref.yaw if yaw is None else float(yaw)
    else:
        if yaw is not None:
            raise ValueError("yaw can only be given with p_from_ned (a stop ends at its own yaw)")
        stop = SmoothStop(t_land, stop_s, ref)
        if stop.end_ned[2] >= 0.0:
            raise ValueError(
                f"stopping the reference in {stop_s} s from t = {t_land} s would reach the "
                "ground: land from a measured position (p_from_ned) or use a shorter stop_s"
            )
        traj = traj.then(t_land, stop)
        t_descent = stop.t1_s
        p0, heading = stop.end_ned, stop.yaw_end
    descent = landing_segment(t_descent, p0, heading, mean_speed_m_s)
    t_off = descent.t1_s + settle_s
    traj = traj.then(t_descent, descent).then(descent.t1_s, Hover(descent.p1_ned, heading))
    return Mission(
        f"{mission.name}+land",
        traj,
        mission.t_takeoff_s,
        min(mission.t_track_s, t_land),
        t_off,
        t_motors_off_s=t_off,
    )


def from_hover(
    mission: Mission,
    p_ned: Sequence[float],
    yaw: float,
    settle_s: float = 2.0,
    mean_speed_m_s: float = 0.3,
    min_move_s: float = 3.0,
) -> Mission:
    """``mission`` for a vehicle already flying, at rest at ``p_ned`` heading ``yaw`` (an
    offboard taking over a hovering vehicle): no take-off. It holds there ``settle_s``, moves
    smoothly (C4, yaw ramped) to where the mission's scored part starts, arriving at rest when
    the original would, and flies the rest of the original from there, shifted in time. Mission
    time 0 is the take-over; the motors run from it (``t_takeoff_s`` = 0)."""
    p0 = np.asarray(p_ned, dtype=float).reshape(3)
    if not (np.all(np.isfinite(p0)) and math.isfinite(yaw)):
        raise ValueError(f"take-over position and yaw must be finite, got {p0.tolist()}, {yaw}")
    start = mission.reference(mission.t_track_s)
    distance = float(np.linalg.norm(start.p - p0))
    t_track = settle_s + max(min_move_s, distance / mean_speed_m_s)
    delay = t_track - mission.t_track_s
    traj = Piecewise([
        (0.0, Hover(p0, yaw)),
        (settle_s, SmoothMove(settle_s, t_track, p0, start.p, yaw, start.yaw)),
        (t_track, Delayed(mission.trajectory, delay)),
    ])  # fmt: skip
    return Mission(f"{mission.name} from hover", traj, 0.0, t_track, mission.t_end_s + delay,
                   airborne_start=True)  # fmt: skip


MISSIONS: dict[str, Callable[..., Mission]] = {
    "paper": paper_mission,
    "hover": hover_mission,
    "figure8": figure8_mission,
}
"""Mission factories by name (the ``--mission`` choices)."""


def get_mission(name: str, **params) -> Mission:
    """Build a named mission; unknown names or parameters raise ValueError saying what is valid."""
    try:
        factory = MISSIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown mission {name!r}; valid names: {', '.join(sorted(MISSIONS))}"
        ) from None
    accepted = inspect.signature(factory).parameters
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ValueError(
            f"mission {name!r} has no parameter(s) {', '.join(unknown)}; accepted: "
            f"{', '.join(accepted)}"
        )
    return factory(**params)


__all__ = [
    "FIGURE8_PERIOD_S",
    "MISSIONS",
    "PAPER_T_END_S",
    "TOUCHDOWN_DEPTH_M",
    "Mission",
    "figure8_mission",
    "from_hover",
    "get_mission",
    "hover_mission",
    "landing_segment",
    "paper_mission",
    "with_landing",
]
