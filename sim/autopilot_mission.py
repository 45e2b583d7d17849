"""The plant autopilot's mission (a mixin of :class:`sim.autopilot.Autopilot`): the uploaded items,
the current item, AUTO's line-of-sight guidance along the active leg, item reached / mission
complete, as ArduPilot Rover (AP_Mission: HOME is seq 0, AUTO starts at 1, MIS_RESTART, non-nav
items executed on the way).  State lives on the autopilot; see its module docstring."""

from __future__ import annotations

import math

from sim.autopilot_types import (
    MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_SEVERITY_INFO, MODE_NUMBERS, NAV_WAYPOINT_COMMANDS,
    ItemReached, MissionCurrent, MissionItem, ModeChanged, NavOutput, StatusText, _StateLike,
)
from sim.controller import Setpoint


def bearing(n0: float, e0: float, n1: float, e1: float) -> float:
    return math.atan2(e1 - e0, n1 - n0) % (2.0 * math.pi)


class MissionMixin:
    """Mission items and AUTO of :class:`sim.autopilot.Autopilot`."""

    def set_mission(self, items: list[MissionItem] | tuple[MissionItem, ...]) -> None:
        self._mission = tuple(items)
        self._mission_complete = False
        new_seq = 1 if len(self._mission) > 1 else 0
        self._set_seq(new_seq)
        self._leg_origin = None
        if self._mode == "AUTO":
            if self._first_nav_seq(1) is None:
                self._mode = "HOLD"
                self._emit(ModeChanged("HOLD", MODE_NUMBERS["HOLD"]))
            else:
                self._start_auto(restart=True)

    def clear_mission(self) -> None:
        self.set_mission(())

    def set_current(self, seq: int) -> bool:
        if not (0 <= seq < len(self._mission)):
            return False
        if seq == 0:
            seq = 1 if len(self._mission) > 1 else 0
        self._mission_complete = False
        self._leg_origin = None
        self._set_seq(seq, force=True)
        if self._mode == "AUTO":
            self._advance_to_nav(self._current_seq)
        return True

    def _set_seq(self, seq: int, force: bool = False) -> None:
        if seq != self._current_seq or force:
            self._current_seq = seq
            self._emit(MissionCurrent(seq))

    def _first_nav_seq(self, start: int) -> int | None:
        """Index of the first navigation item at or after ``start`` (None if there is none)."""
        for idx in range(start, len(self._mission)):
            cmd = self._mission[idx].command
            if cmd in NAV_WAYPOINT_COMMANDS or cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                return idx
        return None

    def _start_auto(self, restart: bool = False) -> None:
        """Enter AUTO: resume at the current item (MIS_RESTART = 0) or restart at item 1; a completed
        mission restarts from item 1 (as ArduPilot's AP_Mission::resume does)."""
        if restart or self._mission_complete or self._p("MIS_RESTART") >= 1.0 or self._current_seq < 1:
            self._mission_complete = False
            self._set_seq(1 if len(self._mission) > 1 else 0)
        self._leg_origin = None  # the leg starts from where the boat is (as Rover)
        if not self._mission_complete:
            self._advance_to_nav(self._current_seq)

    def _advance_to_nav(self, idx: int) -> None:
        """Execute non-navigation items from ``idx`` until a navigation item; set it current."""
        n = len(self._mission)
        while idx < n:
            it = self._mission[idx]
            if it.command in NAV_WAYPOINT_COMMANDS:
                self._set_seq(idx)
                return
            if it.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._set_seq(idx)
                self._mode = "RTL"
                self._enter_mode("RTL")
                self._emit(ModeChanged("RTL", MODE_NUMBERS["RTL"]))
                return
            if it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0.0:
                self._auto_speed_mps = float(it.param2)
            idx += 1
        self._finish_mission()

    def _finish_mission(self) -> None:
        self._mission_complete = True
        self._emit(StatusText(MAV_SEVERITY_INFO, "Mission Complete"))
        self._request_hold()

    def _auto(self, s: _StateLike) -> Setpoint:
        if self._mission_complete:
            return self._hold(s)
        idx = self._current_seq
        if not (0 < idx < len(self._mission)) or self._mission[idx].command not in NAV_WAYPOINT_COMMANDS:
            self._advance_to_nav(max(idx, 1))
            if self._mode != "AUTO" or self._mission_complete:
                return self._hold(s) if self._mode == "AUTO" else self._stop(s)
            idx = self._current_seq
        wp = self._mission[idx]
        if self._leg_origin is None:
            self._leg_origin = (s.north_m, s.east_m)
        an, ae = self._leg_origin
        bn, be = wp.north_m, wp.east_m
        ln, le = bn - an, be - ae
        leg = math.hypot(ln, le)
        dn, de = s.north_m - an, s.east_m - ae
        dist = math.hypot(bn - s.north_m, be - s.east_m)
        if leg > 1e-6:
            tn, te = ln / leg, le / leg
            along = dn * tn + de * te
            xte = -dn * te + de * tn  # + = right of the leg
        else:
            along, xte = leg, 0.0
        if dist <= self._p("WP_RADIUS") or along >= leg:
            self._emit(ItemReached(idx))
            self._leg_origin = (bn, be)
            nxt = idx + 1
            self._advance_to_nav(nxt)
            if self._mission_complete or self._mode != "AUTO":
                return self._hold(s) if self._mode == "AUTO" else self._stop(s)
            return self._auto(s)
        path = math.atan2(le, ln) if leg > 1e-6 else bearing(s.north_m, s.east_m, bn, be)
        course = (path - math.atan2(xte, self._p("LOS_LOOKAHEAD"))) % (2.0 * math.pi)
        speed = self.auto_speed_mps
        if self._is_last_nav(idx):
            speed = min(speed, max(0.5, math.sqrt(2.0 * self._p("WP_DECEL") * dist)))
        self.nav_output = NavOutput(course, bearing(s.north_m, s.east_m, bn, be), dist, xte)
        return Setpoint(course, speed, None, True, False, self._ref_id)

    def _is_last_nav(self, idx: int) -> bool:
        for it in self._mission[idx + 1:]:
            if it.command in NAV_WAYPOINT_COMMANDS or it.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                return False
        return True


__all__ = ["MissionMixin", "bearing"]
