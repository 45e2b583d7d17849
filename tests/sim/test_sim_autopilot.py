"""Rover-like autopilot rules, exercised alone and inside the plant (sim time only)."""

import math

import pytest

from sim.autopilot import (MODE_NUMBERS, Autopilot, ItemReached, MissionCurrent, MissionItem, ModeChanged,
                           StatusText)
from sim.plant import Plant
from sim.scenario import parse_scenario


def make_plant(mode="GUIDED", waypoints=None, armed=True, speed=0.0, cruise=5.0, **ap):
    data = {
        "scenario": {"name": "t", "duration_s": 600, "safety_radius_m": 30, "origin_lat_deg": 59.9,
                     "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": 0.0, "speed_mps": speed,
                     "cruise_speed_mps": cruise, "armed": armed, "mode": mode,
                     "waypoints": waypoints or []},
    }
    return Plant(parse_scenario(data), autopilot_params=ap or None)


SQUARE = [{"north_m": 150.0, "east_m": 0.0}, {"north_m": 150.0, "east_m": 150.0}, {"north_m": 0.0, "east_m": 150.0}]


def texts(events):
    return [e.text for e in events if isinstance(e, StatusText)]


def test_mode_numbers_and_set_mode():
    assert MODE_NUMBERS == {"MANUAL": 0, "HOLD": 4, "LOITER": 5, "AUTO": 10, "RTL": 11, "GUIDED": 15}
    ap = Autopilot()
    assert ap.mode == "HOLD" and ap.custom_mode == 4
    assert ap.set_mode(15) == (True, "ok") and ap.mode == "GUIDED" and ap.custom_mode == 15
    assert ap.set_mode("loiter")[0] and ap.custom_mode == 5
    assert ap.set_mode("MANUAL")[0] and ap.custom_mode == 0
    assert ap.set_mode("RTL")[0] and ap.custom_mode == 11
    ok, reason = ap.set_mode(3)
    assert not ok and "unsupported" in reason
    assert not ap.set_mode("ACRO")[0]
    ap.drain_events()
    ok, reason = ap.set_mode("AUTO")
    assert not ok and reason == "no mission" and ap.mode == "RTL"
    assert texts(ap.drain_events()) == ["No Mission. Can't set AUTO."]
    assert ap.drain_events() == []  # drained


def test_mode_change_events():
    ap = Autopilot()
    ap.set_mode("GUIDED")
    assert ModeChanged("GUIDED", 15) in ap.drain_events()
    ap.set_mode("GUIDED")
    assert ap.drain_events() == []  # same mode: no event


def test_arm_disarm_and_no_thrust_when_disarmed():
    p = make_plant(mode="GUIDED", armed=False)
    ap = p.autopilot
    assert not ap.armed
    assert ap.guided_velocity(0.0, 4.0, p.t_s)
    p.step(10.0)
    assert p.own.sog_mps == 0.0 and p.own.tau_u_n == 0.0
    assert ap.arm(True) == (True, "armed") and ap.armed
    assert ap.arm(True)[0]
    ap.guided_velocity(0.0, 4.0, p.t_s)
    p.step(2.0)
    assert p.own.tau_u_n > 0.0
    assert ap.arm(False) == (True, "disarmed")
    p.step(2.0)
    assert p.own.tau_u_n == 0.0


def test_guided_targets_only_in_guided():
    ap = Autopilot()
    assert ap.mode == "HOLD"
    assert not ap.guided_velocity(1.0, 2.0, 0.0)
    assert not ap.guided_heading(1.0, 2.0, 0.0)
    assert not ap.guided_yaw_rate(0.1, 2.0, 0.0)
    assert not ap.guided_position(10.0, 10.0, 0.0)
    assert ap.position_target is None


def test_wp_speed_clamp():
    p = make_plant(cruise=5.0)
    ap = p.autopilot
    assert ap.wp_speed_mps == 5.0  # WP_SPEED 0 -> CRUISE_SPEED
    ap.guided_velocity(math.radians(30), 20.0, p.t_s)
    assert ap.position_target.speed_mps == 5.0
    assert ap.position_target.kind == "velocity"
    assert ap.position_target.course_rad == pytest.approx(math.radians(30))
    p2 = make_plant(cruise=5.0, WP_SPEED=3.0)
    p2.autopilot.guided_velocity(0.0, 4.5, 0.0)
    assert p2.autopilot.position_target.speed_mps == 3.0
    p2.step(60.0)  # refresh is missing -> timeout, but it never exceeded WP_SPEED
    assert p2.own.sog_mps < 3.0 + 0.8


def test_guided_velocity_is_flown():
    p = make_plant()
    ap = p.autopilot
    for k in range(60):
        ap.guided_velocity(math.radians(45), 4.0, p.t_s)
        p.step(1.0)
    assert math.degrees(p.own.cog_rad) == pytest.approx(45.0, abs=3.0)
    assert p.own.sog_mps == pytest.approx(4.0, abs=0.3)
    assert "target not received last 3secs, stopping" not in texts(ap.drain_events())


def test_guided_timeout_on_sim_time():
    p = make_plant()
    ap = p.autopilot
    for _ in range(30):
        ap.guided_velocity(0.0, 5.0, p.t_s)
        p.step(1.0)
    ap.drain_events()
    t_last = p.t_s - 1.0
    p.run_until(t_last + 2.9)
    assert "target not received last 3secs, stopping" not in texts(ap.drain_events())
    p.run_until(t_last + 3.2)
    ev = ap.drain_events()
    assert StatusText(4, "target not received last 3secs, stopping") in ev
    assert ap.mode == "GUIDED"
    assert ap.position_target.kind == "stop"
    hold = ap.position_target
    p.step(40.0)
    assert p.own.sog_mps < 0.2
    assert math.hypot(p.own.north_m - hold.north_m, p.own.east_m - hold.east_m) < ap.params["LOIT_RADIUS"]
    assert abs(math.degrees(math.remainder(p.own.heading_rad, 2 * math.pi))) < 10.0  # no U-turn
    pos = (p.own.north_m, p.own.east_m)
    p.step(60.0)
    assert math.hypot(p.own.north_m - pos[0], p.own.east_m - pos[1]) < 2 * ap.params["LOIT_RADIUS"]
    assert texts(ap.drain_events()).count("target not received last 3secs, stopping") == 0  # once only


def test_guided_position_target_reached_and_held():
    p = make_plant()
    ap = p.autopilot
    assert ap.guided_position(100.0, 100.0, p.t_s)
    p.step(120.0)
    assert math.hypot(p.own.north_m - 100.0, p.own.east_m - 100.0) < ap.params["LOIT_RADIUS"] * 2
    assert p.own.sog_mps < 0.3
    assert ap.position_target.kind == "position"


def test_auto_mission_completes_and_holds():
    p = make_plant(mode="AUTO", waypoints=SQUARE, speed=5.0)
    ap = p.autopilot
    assert ap.mode == "AUTO" and ap.current_seq == 1
    events = []
    for _ in range(200):
        p.step(1.0)
        events += ap.drain_events()
        if ap.mission_complete:
            break
    reached = [e.seq for e in events if isinstance(e, ItemReached)]
    assert reached == [1, 2, 3]
    assert [e.seq for e in events if isinstance(e, MissionCurrent)] == [1, 2, 3]  # 1 from the upload
    assert "Mission Complete" in texts(events)
    assert ap.mode == "AUTO"
    p.step(40.0)
    assert p.own.sog_mps < 0.2
    assert math.hypot(p.own.north_m - 0.0, p.own.east_m - 150.0) < 15.0


def test_auto_follows_legs_at_wp_speed():
    p = make_plant(mode="AUTO", waypoints=[{"north_m": 600.0, "east_m": 0.0}], speed=0.0, cruise=4.0)
    p.step(60.0)
    assert p.own.sog_mps == pytest.approx(4.0, abs=0.2)
    assert abs(p.autopilot.nav_output.xtrack_error_m) < 1.0
    assert p.autopilot.nav_output.wp_dist_m == pytest.approx(600.0 - p.own.north_m, abs=1.0)


def test_auto_guided_auto_resumes_at_current_item():
    p = make_plant(mode="AUTO", waypoints=SQUARE, speed=5.0)
    ap = p.autopilot
    events = []
    for _ in range(100):
        p.step(1.0)
        events += ap.drain_events()
        if ItemReached(1) in events:
            break
    assert ap.current_seq == 2
    assert ap.set_mode("GUIDED")[0]
    for _ in range(20):
        ap.guided_velocity(math.radians(300), 4.0, p.t_s)
        p.step(1.0)
    assert ap.current_seq == 2
    assert ap.set_mode("AUTO")[0]
    assert ap.current_seq == 2
    events = ap.drain_events()
    for _ in range(200):
        p.step(1.0)
        events += ap.drain_events()
        if ap.mission_complete:
            break
    assert [e.seq for e in events if isinstance(e, ItemReached)] == [2, 3]


def test_set_current_and_mission_roundtrip():
    ap = Autopilot()
    items = [MissionItem(0, 16, 0, 0, frame=0, x=599000000, y=107000000),
             MissionItem(1, 16, 100, 0, x=599008983, y=107000000, z=0.0, param1=1.5),
             MissionItem(2, 178, param2=3.0), MissionItem(3, 16, 100, 100)]
    ap.set_mission(items)
    assert list(ap.mission) == items
    assert ap.current_seq == 1
    assert ap.set_current(3) and ap.current_seq == 3
    assert not ap.set_current(4)
    assert ap.set_current(0) and ap.current_seq == 1
    ap.clear_mission()
    assert ap.mission == [] and ap.current_seq == 0


def test_do_change_speed_item_and_command():
    wps = [{"north_m": 400.0, "east_m": 0.0}]
    p = make_plant(mode="AUTO", waypoints=wps, speed=0.0, cruise=5.0)
    ap = p.autopilot
    assert ap.change_speed(3.0)
    p.step(60.0)
    assert p.own.sog_mps == pytest.approx(3.0, abs=0.2)
    assert not ap.change_speed(-1.0)


def test_rtl_goes_home_and_holds():
    p = make_plant()
    ap = p.autopilot
    for _ in range(40):
        ap.guided_velocity(math.radians(90), 5.0, p.t_s)
        p.step(1.0)
    assert p.own.east_m > 150.0
    assert ap.set_mode("RTL")[0]
    events = []
    for _ in range(150):
        p.step(1.0)
        events += ap.drain_events()
    assert "Reached destination" in texts(events)
    assert math.hypot(p.own.north_m, p.own.east_m) < 2 * ap.params["WP_RADIUS"] + ap.params["LOIT_RADIUS"]
    assert p.own.sog_mps < 0.3


def test_loiter_holds_near_entry_point():
    p = make_plant()
    ap = p.autopilot
    for _ in range(20):
        ap.guided_velocity(0.0, 5.0, p.t_s)
        p.step(1.0)
    ap.set_mode("LOITER")
    p.step(5.0)
    hold = p.autopilot._hold_point
    p.step(90.0)
    assert math.hypot(p.own.north_m - hold[0], p.own.east_m - hold[1]) < 2 * ap.params["LOIT_RADIUS"]
    assert p.own.sog_mps < 0.3


def test_hold_stops_and_manual_has_no_thrust():
    p = make_plant(mode="HOLD", speed=6.0)
    p.step(30.0)
    assert p.own.sog_mps < 0.1
    p = make_plant(mode="MANUAL", speed=6.0)
    p.step(1.0)
    assert p.own.tau_u_n < 3000.0  # slewing to zero
    p.step(5.0)
    assert p.own.tau_u_n == 0.0 and p.autopilot.setpoint.thrust_enabled is False


def test_mis_restart_1_restarts_at_item_1():
    p = make_plant(mode="AUTO", waypoints=SQUARE, speed=5.0, MIS_RESTART=1)
    ap = p.autopilot
    for _ in range(100):
        p.step(1.0)
        if ap.current_seq == 2:
            break
    ap.set_mode("HOLD")
    ap.set_mode("AUTO")
    assert ap.current_seq == 1


def test_completed_mission_restarts_on_reentering_auto():
    p = make_plant(mode="AUTO", waypoints=[{"north_m": 60.0, "east_m": 0.0}], speed=3.0)
    ap = p.autopilot
    p.step(60.0)
    assert ap.mission_complete
    ap.set_mode("HOLD")
    ap.drain_events()
    ap.set_mode("AUTO")
    assert not ap.mission_complete and ap.current_seq == 1
    assert ModeChanged("AUTO", 10) in ap.drain_events()


def test_mission_starting_with_rtl_chains_modes_in_order():
    ap = Autopilot()
    ap.set_mission([MissionItem(0), MissionItem(1, 20)])
    ap.drain_events()
    assert ap.set_mode("AUTO")[0]
    modes = [e.mode for e in ap.drain_events() if isinstance(e, ModeChanged)]
    assert modes == ["AUTO", "RTL"] and ap.mode == "RTL"


def test_auto_holds_the_track_in_a_cross_current():
    data = {
        "scenario": {"name": "c", "duration_s": 300, "safety_radius_m": 30, "origin_lat_deg": 59.9,
                     "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "speed_mps": 4.0, "cruise_speed_mps": 4.0,
                     "mode": "AUTO", "waypoints": [{"north_m": 800.0, "east_m": 0.0}]},
        "environment": {"current_mps": 1.0, "current_to_deg": 90.0},
    }
    p = Plant(parse_scenario(data))
    worst = 0.0
    for _ in range(150):
        p.step(1.0)
        if p.t_s > 60.0:
            worst = max(worst, abs(p.own.east_m))
    # plain LOS crabs against the set with a steady offset of lookahead * tan(asin(Vc / U)) = 5.2 m
    assert worst < 20.0 * math.tan(math.asin(1.0 / 4.0)) + 0.5
    assert p.own.sog_mps == pytest.approx(4.0, abs=0.3)
    assert abs(math.degrees(math.remainder(p.own.cog_rad, 2 * math.pi))) < 3.0
    assert math.degrees(math.remainder(p.own.heading_rad, 2 * math.pi)) < -8.0  # heading into the set


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_OPS = st.one_of(
    st.tuples(st.just("mode"), st.sampled_from(["MANUAL", "HOLD", "LOITER", "AUTO", "RTL", "GUIDED", "ACRO", 0, 4, 15, 99])),
    st.tuples(st.just("arm"), st.booleans()),
    st.tuples(st.just("vel"), st.floats(-10, 10), st.floats(-5, 30)),
    st.tuples(st.just("yaw"), st.floats(-1, 1), st.floats(0, 10)),
    st.tuples(st.just("pos"), st.floats(-500, 500), st.floats(-500, 500)),
    st.tuples(st.just("cur"), st.integers(-1, 5)),
    st.tuples(st.just("speed"), st.floats(-2, 20)),
    st.tuples(st.just("clear"),),
    st.tuples(st.just("step"), st.floats(0, 5)),
)


@settings(max_examples=30, deadline=None)
@given(ops=st.lists(_OPS, max_size=25))
def test_random_command_sequences_never_break_the_rules(ops):
    from sim.vessel_telemetron import TELEMETRON as P

    p = make_plant(mode="AUTO", waypoints=SQUARE, speed=3.0)
    ap = p.autopilot
    for op in ops:
        kind = op[0]
        if kind == "mode":
            ap.set_mode(op[1])
        elif kind == "arm":
            ap.arm(op[1])
        elif kind == "vel":
            ap.guided_velocity(op[1], op[2], p.t_s)
        elif kind == "yaw":
            ap.guided_yaw_rate(op[1], op[2], p.t_s)
        elif kind == "pos":
            ap.guided_position(op[1], op[2], p.t_s)
        elif kind == "cur":
            ap.set_current(op[1])
        elif kind == "speed":
            ap.change_speed(op[1])
        elif kind == "clear":
            ap.clear_mission()
        else:
            before = p.steps
            p.step(op[1])
            if p.steps > before and not ap.armed:
                assert ap.setpoint.thrust_enabled is False  # disarmed: no thrust commanded
        assert ap.custom_mode == MODE_NUMBERS[ap.mode]
        assert ap.setpoint.speed_mps <= ap.params["SPEED_MAX"]
        o = p.own
        assert P.tau_u_min_n <= o.tau_u_n <= P.tau_u_max_n and abs(o.tau_r_nm) <= P.tau_r_max_nm
        assert o.sog_mps < P.speed_max_mps and abs(o.r_rps) <= P.yaw_rate_max_rps + 1e-12
        if ap.mode == "AUTO":
            assert ap.mission  # AUTO is never entered or kept without a mission
        ap.drain_events()


def test_non_finite_targets_are_rejected():
    p = make_plant()
    ap = p.autopilot
    nan, inf = float("nan"), float("inf")
    assert not ap.guided_velocity(nan, 3.0, p.t_s)
    assert not ap.guided_heading(0.0, inf, p.t_s)
    assert not ap.guided_yaw_rate(nan, 1.0, p.t_s)
    assert not ap.guided_position(nan, 0.0, p.t_s)
    assert not ap.change_speed(nan) and not ap.change_speed(inf)
    assert ap.set_param("WP_RADIUS", nan) is False and ap.params["WP_RADIUS"] == 5.0
    p.step(5.0)
    assert all(math.isfinite(x) for x in (p.own.north_m, p.own.east_m, p.own.sog_mps))


def test_guided_velocity_outputs_are_rebuilt_for_each_target():
    """GUIDED velocity: the setpoint and NAV output of a held target are built once and reused (the
    same values a fresh build gives); a new target, a new reference or SIM_GUID_TRACK builds anew."""
    from sim.autopilot_types import NavOutput
    from sim.controller import Setpoint

    p = make_plant()
    ap = p.autopilot

    def fresh():
        g = ap._guided
        track = ap.params["SIM_GUID_TRACK"] >= 0.5
        return (NavOutput(g.course_rad, g.course_rad, 0.0, 0.0),
                Setpoint(g.course_rad, g.speed_mps, None, True, track, ap._ref_id))

    ap.guided_velocity(math.radians(30.0), 3.0, p.t_s)
    first = ap.update(p.t_s, p.state)
    assert (ap.nav_output, first) == fresh()
    p.step(0.5)
    assert ap.update(p.t_s, p.state) is first and (ap.nav_output, first) == fresh()
    ap.guided_velocity(math.radians(30.2), 3.0, p.t_s)     # the same reference (within 0.5 deg), a new target
    sp = ap.update(p.t_s, p.state)
    assert sp is not first and (ap.nav_output, sp) == fresh() and sp.ref_id == first.ref_id
    ap.guided_velocity(math.radians(90.0), 2.0, p.t_s)     # a new reference
    sp2 = ap.update(p.t_s, p.state)
    assert sp2.ref_id == sp.ref_id + 1 and (ap.nav_output, sp2) == fresh()
    track = sp2.track
    ap.set_param("SIM_GUID_TRACK", 0.0 if track else 1.0)
    sp3 = ap.update(p.t_s, p.state)
    assert sp3.track is (not track) and (ap.nav_output, sp3) == fresh()
