"""ArduPilot-Rover-like autopilot logic for the plant (pure: no I/O, no clocks; time is passed in).

The MAVLink layer (``sim/mavlink_vehicle.py``) drives this object; the plant (``sim/plant.py``)
calls :meth:`Autopilot.update` every integration step and feeds the returned :class:`Setpoint` to the
tracking controller (:mod:`sim.controller`).

Public API
----------
``Autopilot(params=None)``
    ``params`` (Rover names where they exist): ``CRUISE_SPEED`` (m/s, 5.0), ``WP_SPEED`` (m/s, 0 = use
    CRUISE_SPEED, as Rover), ``WP_RADIUS`` (m, 5.0), ``LOIT_RADIUS`` (m, 5.0), ``RTL_SPEED`` (m/s,
    0 = WP_SPEED), ``MIS_RESTART`` (0 = AUTO resumes at the current item, 1 = restarts at item 1),
    plus plant-only ``GUID_TIMEOUT`` (s, 3.0), ``WP_DECEL`` (m/s^2, 0.5: slow-down before the final
    waypoint / a position target), ``LOS_LOOKAHEAD`` (m, 20: line-of-sight guidance), ``SPEED_MAX``
    (m/s, 10: the hull's limit; caps every speed), ``STOP_RUNOUT`` (s, 2.9: the hold point of a stop is
    SOG x STOP_RUNOUT ahead along the COG, where the Telemetron comes to rest when braking).
``mode`` -> "MANUAL" | "HOLD" | "LOITER" | "AUTO" | "RTL" | "GUIDED";  ``custom_mode`` -> Rover number
    (``MODE_NUMBERS``: MANUAL 0, HOLD 4, LOITER 5, AUTO 10, RTL 11, GUIDED 15; ``MODE_NAMES`` inverse).
``armed``; ``arm(armed) -> (ok, reason)``;  ``set_mode(name_or_number) -> (ok, reason)``;
``reboot()`` (disarmed, HOLD, mission and parameters kept).
``set_mission(items)``, ``mission`` (list copy, exactly what was uploaded), ``clear_mission()``,
``set_current(seq) -> bool``, ``current_seq``, ``mission_complete``.
    Seq 0 is HOME (as ArduPilot); AUTO starts at 1.  Commands: 16 NAV_WAYPOINT and 82
    NAV_SPLINE_WAYPOINT are flown as waypoints; 20 NAV_RETURN_TO_LAUNCH switches to RTL;
    178 DO_CHANGE_SPEED (param2 m/s) changes the AUTO speed; any other command is skipped (no-op).
``guided_velocity(course_rad, speed_mps, now_s)``, ``guided_heading(course_rad, speed_mps, now_s)``,
``guided_yaw_rate(yaw_rate_rps, speed_mps, now_s)``, ``guided_position(north_m, east_m, now_s)`` -> bool
    (False, ignored, unless the mode is GUIDED and every number is finite).  Speeds are clamped to
    WP_SPEED.
``change_speed(speed_mps)`` (MAV_CMD_DO_CHANGE_SPEED): the AUTO/RTL speed (clamped to SPEED_MAX).
``set_home(north_m, east_m)``, ``home`` -> (north_m, east_m) | None (set at the first update and on arming).
``update(now_s, own_state) -> Setpoint`` (a NamedTuple: ``course_rad | None, speed_mps, yaw_rate_rps,
    thrust_enabled, track, ref_id``); ``own_state`` needs ``north_m, east_m, heading_rad, cog_rad,
    sog_mps``.  ``setpoint`` is the last one returned.
``drain_events() -> list`` of frozen dataclasses :class:`ItemReached`, :class:`MissionCurrent`,
    :class:`StatusText`, :class:`ModeChanged` (in order of occurrence).
``nav_output`` -> :class:`NavOutput` (for NAV_CONTROLLER_OUTPUT); ``position_target`` ->
    :class:`PositionTarget` | None (what GUIDED flies; None outside GUIDED).

Behaviour (Rover semantics, simplified)
---------------------------------------
* Disarmed: no thrust in any mode; AUTO does not advance.
* MANUAL: there is no RC input in the plant, so MANUAL holds zero thrust (the boat coasts to rest).
* HOLD: stop (brake to zero speed, hold heading; no station keeping, like Rover's HOLD).
* LOITER: hold position around the point where the boat would come to rest; outside LOIT_RADIUS
  it drives back to the point (course to point, speed proportional to distance, <= WP_SPEED).
* AUTO: line-of-sight guidance along the active leg at WP_SPEED (or the DO_CHANGE_SPEED speed);
  an item is reached within WP_RADIUS or when the boat passes the line through the waypoint
  perpendicular to the leg; ItemReached(seq) for every reached item, MissionCurrent(seq) on every
  change.  After the last item: StatusText "Mission Complete", the mode stays AUTO, the boat stops
  and holds there (Rover's behaviour for boats); entering AUTO again restarts at item 1.  AUTO needs
  at least one item after HOME.
  AUTO -> GUIDED -> AUTO resumes at the current item (MIS_RESTART = 0), as Rover does.
* RTL: go to HOME at RTL_SPEED, StatusText "Reached destination", then hold position there.
* GUIDED: on entry the boat stops and holds (like Rover's stopping point).  Velocity, heading and
  turn-rate targets must be refreshed: GUID_TIMEOUT (3 s, sim time) after the last one the autopilot
  emits StatusText "target not received last 3secs, stopping" (as Rover), stays in GUIDED, comes to
  a stop and holds position.  Position targets are flown to and held (no timeout, as Rover).
"""

from __future__ import annotations

import math
from typing import Any

from sim.autopilot_types import (  # noqa: F401  (re-exported: the plant, the MAVLink layer and tests use them)
    DEFAULT_PARAMS, MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_SPLINE_WAYPOINT,
    MAV_CMD_NAV_WAYPOINT, MAV_SEVERITY_INFO, MAV_SEVERITY_NOTICE, MAV_SEVERITY_WARNING, MODE_NAMES, MODE_NUMBERS,
    NAV_WAYPOINT_COMMANDS, ItemReached, MissionCurrent, MissionItem, ModeChanged, NavOutput, PositionTarget,
    StatusText, _Guided, _StateLike,
)
from sim.autopilot_mission import MissionMixin, bearing as _bearing
from sim.controller import Setpoint
from sim.dynamics import wrap_pi


class Autopilot(MissionMixin):
    """Rover-like mode logic.  See the module docstring for the API and the rules."""

    def __init__(self, params: dict[str, float] | None = None) -> None:
        self.params: dict[str, float] = dict(DEFAULT_PARAMS)
        if params:
            for k, v in params.items():
                self.params[str(k).upper()] = float(v)
        self._mode = "HOLD"
        self._armed = False
        self._mission: tuple[MissionItem, ...] = ()
        self._current_seq = 0
        self._mission_complete = False
        self._events: list[Any] = []
        self._home: tuple[float, float] | None = None
        self._state: _StateLike | None = None
        self._now_s = 0.0
        self._auto_speed_mps: float | None = None  # DO_CHANGE_SPEED override
        self._leg_origin: tuple[float, float] | None = None
        self._hold_point: tuple[float, float] | None = None  # None: resolve at the next update
        self._holding_inside = False
        self._guided = _Guided()
        #: (target, track, ref_id, NavOutput, Setpoint) of the last GUIDED velocity step (_guided_update)
        self._guided_out: tuple | None = None
        self._ref_id = 0
        self._rtl_reached = False
        self.setpoint = Setpoint(None, 0.0, thrust_enabled=False)
        self.nav_output = NavOutput()

    # ------------------------------------------------------------------ params / properties
    def _p(self, name: str) -> float:
        return self.params[name]

    @property
    def wp_speed_mps(self) -> float:
        """WP_SPEED (0 -> CRUISE_SPEED, as Rover), capped at SPEED_MAX."""
        v = self._p("WP_SPEED") or self._p("CRUISE_SPEED")
        return max(0.0, min(v, self._p("SPEED_MAX")))

    @property
    def auto_speed_mps(self) -> float:
        v = self._auto_speed_mps if self._auto_speed_mps is not None else self.wp_speed_mps
        return max(0.0, min(v, self._p("SPEED_MAX")))

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter; non-finite values are rejected (returns False)."""
        v = float(value)
        if not math.isfinite(v):
            return False
        self.params[name.upper()] = v
        return True

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def custom_mode(self) -> int:
        return MODE_NUMBERS[self._mode]

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mission(self) -> list[MissionItem]:
        """The mission exactly as uploaded (a copy; seq 0 = HOME)."""
        return list(self._mission)

    @property
    def current_seq(self) -> int:
        return self._current_seq

    @property
    def mission_complete(self) -> bool:
        return self._mission_complete

    @property
    def home(self) -> tuple[float, float] | None:
        return self._home

    def set_home(self, north_m: float, east_m: float) -> None:
        self._home = (float(north_m), float(east_m))

    def drain_events(self) -> list[Any]:
        ev, self._events = self._events, []
        return ev

    def _emit(self, ev: Any) -> None:
        self._events.append(ev)

    # ------------------------------------------------------------------ arming / modes
    def arm(self, armed: bool) -> tuple[bool, str]:
        armed = bool(armed)
        if armed == self._armed:
            return True, "already armed" if armed else "already disarmed"
        self._armed = armed
        if armed:
            if self._state is not None:
                self._home = (self._state.north_m, self._state.east_m)
            self._emit(StatusText(MAV_SEVERITY_INFO, "Arming motors"))
            if self._mode == "AUTO" and not self._mission_complete:
                self._leg_origin = None  # the leg starts where the boat is when armed
        else:
            self._emit(StatusText(MAV_SEVERITY_INFO, "Disarming motors"))
        return True, "armed" if armed else "disarmed"

    def reboot(self) -> None:
        """A power cycle, as Rover's: the parameters and the mission survive (they are in storage);
        it comes up disarmed in its initial mode (HOLD here), with no GUIDED target, no DO_CHANGE_SPEED
        override and the mission back at its first item."""
        self._armed = False
        self._mode = "HOLD"
        self._guided = _Guided()
        self._auto_speed_mps = None
        self._current_seq = 0
        self._leg_origin = None
        self._hold_point = None
        self._holding_inside = False
        self._events.clear()      # what was pending died with the old boot

    def set_mode(self, name_or_number: str | int) -> tuple[bool, str]:
        if isinstance(name_or_number, bool):
            return False, f"unsupported mode {name_or_number!r}"
        if isinstance(name_or_number, int):
            if name_or_number not in MODE_NAMES:
                return False, f"unsupported mode number {name_or_number}"
            name = MODE_NAMES[name_or_number]
        else:
            name = str(name_or_number).strip().upper()
            if name not in MODE_NUMBERS:
                return False, f"unsupported mode {name_or_number!r}"
        if name == "AUTO" and self._first_nav_seq(1) is None:
            self._emit(StatusText(MAV_SEVERITY_NOTICE, "No Mission. Can't set AUTO."))
            return False, "no mission"
        if name == self._mode:
            return True, "already in mode"
        self._mode = name
        self._emit(ModeChanged(name, MODE_NUMBERS[name]))
        self._enter_mode(name)  # may chain to another mode (a mission starting with RTL)
        return True, "ok"

    def _enter_mode(self, name: str) -> None:
        self._holding_inside = False
        if name == "AUTO":
            self._start_auto()
        elif name == "GUIDED":
            self._guided = _Guided(kind="stop", t_s=self._now_s)
            self._request_hold()
        elif name == "LOITER":
            self._request_hold()
        elif name == "RTL":
            self._rtl_reached = False
            if self._home is None and self._state is not None:
                self._home = (self._state.north_m, self._state.east_m)

    def _request_hold(self) -> None:
        """Hold at the point where the boat would come to rest (resolved now or at next update)."""
        self._hold_point = None
        self._holding_inside = False
        if self._state is not None:
            self._resolve_hold(self._state)

    def _resolve_hold(self, s: _StateLike) -> None:
        d = max(0.0, s.sog_mps) * self._p("STOP_RUNOUT")
        self._hold_point = (s.north_m + d * math.cos(s.cog_rad), s.east_m + d * math.sin(s.cog_rad))

    # ------------------------------------------------------------------ guided targets
    def _guided_ok(self, *values: float) -> bool:
        """Targets are accepted only in GUIDED and only with finite numbers (NaN/inf rejected)."""
        if self._mode != "GUIDED":
            return False
        try:
            return all(math.isfinite(float(v)) for v in values)
        except (TypeError, ValueError):
            return False

    def _clamp_speed(self, speed_mps: float) -> float:
        return max(0.0, min(float(speed_mps), self.wp_speed_mps))

    def _set_velocity_target(self, kind: str, course_rad: float, speed_mps: float, now_s: float) -> None:
        course = float(course_rad) % (2.0 * math.pi)
        speed = self._clamp_speed(speed_mps)
        g = self._guided
        same = (
            g.kind in ("velocity", "heading") and not g.timed_out and g.course_rad is not None
            and abs(wrap_pi(course - g.course_rad)) < math.radians(0.5) and abs(speed - g.speed_mps) < 0.05
        )
        if not same:
            self._ref_id += 1
        self._guided = _Guided(kind=kind, course_rad=course, speed_mps=speed, t_s=float(now_s))

    def guided_velocity(self, course_rad: float, speed_mps: float, now_s: float) -> bool:
        """GUIDED velocity target (SET_POSITION_TARGET_* with velocity): course over ground + speed."""
        if not self._guided_ok(course_rad, speed_mps, now_s):
            return False
        self._set_velocity_target("velocity", course_rad, speed_mps, now_s)
        return True

    def guided_heading(self, course_rad: float, speed_mps: float, now_s: float) -> bool:
        """GUIDED heading + speed target (velocity + yaw case): for the boat, heading = course."""
        if not self._guided_ok(course_rad, speed_mps, now_s):
            return False
        self._set_velocity_target("heading", course_rad, speed_mps, now_s)
        return True

    def guided_yaw_rate(self, yaw_rate_rps: float, speed_mps: float, now_s: float) -> bool:
        """GUIDED turn-rate + speed target."""
        if not self._guided_ok(yaw_rate_rps, speed_mps, now_s):
            return False
        self._ref_id += 1
        self._guided = _Guided(kind="yaw_rate", yaw_rate_rps=float(yaw_rate_rps),
                               speed_mps=self._clamp_speed(speed_mps), t_s=float(now_s))
        return True

    def guided_position(self, north_m: float, east_m: float, now_s: float) -> bool:
        """GUIDED position target: fly there at WP_SPEED and hold (no timeout)."""
        if not self._guided_ok(north_m, east_m, now_s):
            return False
        self._holding_inside = False
        self._guided = _Guided(kind="position", north_m=float(north_m), east_m=float(east_m),
                               speed_mps=self.wp_speed_mps, t_s=float(now_s))
        return True

    def change_speed(self, speed_mps: float) -> bool:
        """MAV_CMD_DO_CHANGE_SPEED: the AUTO/RTL speed (<= SPEED_MAX); negative/zero is ignored."""
        if not (speed_mps > 0.0 and math.isfinite(speed_mps)):
            return False
        self._auto_speed_mps = min(float(speed_mps), self._p("SPEED_MAX"))
        return True

    @property
    def position_target(self) -> PositionTarget | None:
        if self._mode != "GUIDED":
            return None
        g = self._guided
        if g.kind in ("stop",) or g.timed_out:
            hp = self._hold_point
            return PositionTarget("stop", hp[0] if hp else None, hp[1] if hp else None, None, 0.0, None, g.t_s)
        return PositionTarget(g.kind, g.north_m, g.east_m, g.course_rad, g.speed_mps, g.yaw_rate_rps, g.t_s)

    # ------------------------------------------------------------------ guidance helpers
    def _goto_point(self, s: _StateLike, n: float, e: float, speed: float, radius: float,
                    decel: bool) -> tuple[Setpoint, float]:
        """Fly to a point (direct bearing); returns (setpoint, distance)."""
        d = math.hypot(n - s.north_m, e - s.east_m)
        brg = _bearing(s.north_m, s.east_m, n, e)
        if decel:
            speed = min(speed, max(0.5, math.sqrt(2.0 * self._p("WP_DECEL") * d)))
        self.nav_output = NavOutput(brg, brg, d, 0.0)
        return Setpoint(brg, speed, None, True, False, self._ref_id), d

    def _hold(self, s: _StateLike) -> Setpoint:
        """Station keeping around the hold point (LOITER, RTL arrival, stops): inside LOIT_RADIUS stop."""
        if self._hold_point is None:
            self._resolve_hold(s)
        n, e = self._hold_point  # type: ignore[misc]
        r = self._p("LOIT_RADIUS")
        d = math.hypot(n - s.north_m, e - s.east_m)
        brg = _bearing(s.north_m, s.east_m, n, e)
        if d <= r:
            self._holding_inside = True
        elif d > 2.0 * r:
            self._holding_inside = False
        if self._holding_inside:
            self.nav_output = NavOutput(s.heading_rad % (2 * math.pi), brg, d, 0.0)
            return Setpoint(None, 0.0, None, True, False, self._ref_id)
        speed = min(self.wp_speed_mps, 0.2 * d)
        self.nav_output = NavOutput(brg, brg, d, 0.0)
        return Setpoint(brg, speed, None, True, False, self._ref_id)

    def _stop(self, s: _StateLike) -> Setpoint:
        self.nav_output = NavOutput(s.heading_rad % (2 * math.pi), s.heading_rad % (2 * math.pi), 0.0, 0.0)
        return Setpoint(None, 0.0, None, True, False, self._ref_id)

    def _rtl(self, s: _StateLike) -> Setpoint:
        if self._home is None:
            self._home = (s.north_m, s.east_m)
        if self._rtl_reached:
            return self._hold(s)
        speed = self._p("RTL_SPEED") or self.auto_speed_mps
        sp, d = self._goto_point(s, self._home[0], self._home[1], min(speed, self._p("SPEED_MAX")),
                                 self._p("WP_RADIUS"), True)
        if d <= self._p("WP_RADIUS"):
            self._rtl_reached = True
            self._emit(StatusText(MAV_SEVERITY_INFO, "Reached destination"))
            self._hold_point = self._home
            return self._hold(s)
        return sp

    def _guided_update(self, s: _StateLike) -> Setpoint:
        g = self._guided
        if g.kind in ("velocity", "heading", "yaw_rate") and not g.timed_out:
            if self._now_s - g.t_s > self._p("GUID_TIMEOUT"):
                g.timed_out = True
                self._emit(StatusText(MAV_SEVERITY_WARNING, "target not received last 3secs, stopping"))
                self._request_hold()
        if g.kind == "stop" or g.timed_out:
            return self._hold(s)
        if g.kind == "position":
            assert g.north_m is not None and g.east_m is not None
            d = math.hypot(g.north_m - s.north_m, g.east_m - s.east_m)
            if self._holding_inside or d <= self._p("WP_RADIUS"):
                if not self._holding_inside:
                    self._hold_point = (g.north_m, g.east_m)
                return self._hold(s)
            sp, _ = self._goto_point(s, g.north_m, g.east_m, g.speed_mps, self._p("WP_RADIUS"), True)
            return sp
        if g.kind == "yaw_rate":
            self.nav_output = NavOutput(s.heading_rad % (2 * math.pi), s.heading_rad % (2 * math.pi), 0.0, 0.0)
            return Setpoint(s.heading_rad % (2 * math.pi), g.speed_mps, g.yaw_rate_rps, True, False, self._ref_id)
        assert g.course_rad is not None
        track = self._p("SIM_GUID_TRACK") >= 0.5
        # the same target, reference and tracking flag as the last step: the same (immutable) outputs
        # (built once per target instead of every plant step)
        hit = self._guided_out
        if hit is not None and hit[0] is g and hit[1] == track and hit[2] == self._ref_id:
            self.nav_output = hit[3]
            return hit[4]
        self.nav_output = nav = NavOutput(g.course_rad, g.course_rad, 0.0, 0.0)
        sp = Setpoint(g.course_rad, g.speed_mps, None, True, track, self._ref_id)
        self._guided_out = (g, track, self._ref_id, nav, sp)
        return sp

    # ------------------------------------------------------------------ main entry
    def update(self, now_s: float, own_state: _StateLike) -> Setpoint:
        """Advance the mode logic to ``now_s`` with the current own-ship state; returns the setpoint."""
        self._now_s = float(now_s)
        self._state = own_state
        s = own_state
        if self._home is None:
            self._home = (s.north_m, s.east_m)
        if self._mode == "GUIDED":
            sp = self._guided_update(s)  # timeouts run on sim time even when disarmed
        elif not self._armed:
            sp = self._stop(s)
        elif self._mode == "AUTO":
            sp = self._auto(s)
        elif self._mode == "RTL":
            sp = self._rtl(s)
        elif self._mode == "LOITER":
            sp = self._hold(s)
        elif self._mode == "HOLD":
            sp = self._stop(s)
        else:  # MANUAL: no RC in the plant -> zero thrust
            sp = Setpoint(None, 0.0, None, False, False, self._ref_id)
        if not self._armed:
            sp = sp._replace(thrust_enabled=False)
        self.setpoint = sp
        return sp
