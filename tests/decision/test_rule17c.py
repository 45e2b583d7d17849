"""Rule 17(c) for the way back to the leg (service.decision.rule17c.port_return_waits), on the
geometry of campaign trafficgen 48 (the return straight for the waypoint, 43 deg to port of the
parallel leg, handed back 9 s before the CPA of a vessel crossing from port, passed 199.45 m off) and
random-0-0080 (a port intercept that opened a crossing vessel's passing distance).  Each condition of
the rule is checked on its own: a port turn, the vessel's side, her course crossing ours, under way,
before her CPA, nearer on the return, within close quarters."""

from __future__ import annotations

import dataclasses
import math

from service.decision import DecisionSettings, OwnShip, Target
from service.decision.rule17c import CLOSE_QUARTERS_MARGIN_FRAC, CLOSE_QUARTERS_R, _cpa, port_return_waits

D = math.radians
S = DecisionSettings(rule8_min_course_change_rad=D(33.0), safety_radius_m=60.0)


# trafficgen 48 at t = 304 s: on the parallel leg (000) 386 m to starboard of the leg, the return straight
# for the waypoint is 319 deg; a vessel crossing from port (083, 4.45 m/s) 204 m off on the port
# quarter, at her CPA for the mission course but still closing for the return.
OWN_48 = OwnShip(0.0, 0.0, 0.0, 5.0)
TG_48 = Target("tg0", -151.0, -135.0, D(82.74), 4.45)


def _back(own, deg):
    return dataclasses.replace(own, course_rad=D(deg) % (2 * math.pi))


def test_the_port_return_waits_for_a_vessel_crossing_from_port_before_her_cpa():
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48], S)
    # a starboard return, or one within 5 deg of the mission course, is no port turn
    assert not port_return_waits(OWN_48, _back(OWN_48, 40.0), [TG_48], S)
    assert not port_return_waits(OWN_48, _back(OWN_48, 357.0), [TG_48], S)
    # past her CPA for both courses (she has drawn away astern): the return goes ahead
    later = dataclasses.replace(TG_48, north_m=TG_48.north_m - 5.0 * 60.0 + 4.45 * math.cos(D(82.74)) * 60.0,
                                east_m=TG_48.east_m + 4.45 * math.sin(D(82.74)) * 60.0)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [later], S)
    # on a near-parallel course (overtaking / overtaken, not crossing), or not under way: no wait
    par = dataclasses.replace(TG_48, course_rad=D(340.0))
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [par], S)
    stopped = Target("stopped", 200.0, -150.0, D(82.74), 0.1)         # ahead on the port bow, stopped
    assert _cpa(_back(OWN_48, 319.0), stopped)[0] < _cpa(OWN_48, stopped)[0] < 200.0
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [stopped], S)
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [dataclasses.replace(stopped, speed_mps=1.0)], S)
    # on the starboard side: not "for a vessel on her own port side"
    mirror = Target("s", -151.0, 135.0, D(360.0 - 82.74), 4.45)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [mirror], S)
    # ... even when the port return brings her nearer (a vessel from starboard crossing ahead to port:
    # Rule 15 and the risk gate are hers; this is no turn towards a vessel on the own port side)
    stbd = Target("s2", 500.0, 150.0, D(260.0), 4.0)
    assert _cpa(_back(OWN_48, 319.0), stbd)[0] < _cpa(OWN_48, stbd)[0] < 200.0
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [stbd], S)


def test_the_port_return_goes_when_it_opens_her_passing_distance():
    """random-0-0080: the intercept to port passed the vessel from port farther off than the parallel
    leg would have; waiting there brought her to 159 m."""
    own = OwnShip(0.0, 0.0, 0.0, 5.0)
    # a vessel from port ahead, crossing to starboard: the parallel leg passes her bow 120 m off,
    # turning to port (towards her stern) opens it
    t = Target("p", 500.0, -300.0, D(100.0), 3.0)
    assert _cpa(_back(own, 330.0), t)[0] > _cpa(own, t)[0]
    assert not port_return_waits(own, _back(own, 330.0), [t], S)


def test_the_close_quarters_line_decides_the_wait():
    """Far off (her DCPA on the return beyond 4 R with the margin), the return is flown."""
    far = dataclasses.replace(TG_48, north_m=TG_48.north_m * 3.0, east_m=TG_48.east_m * 3.0)
    assert _cpa(_back(OWN_48, 319.0), far)[0] > CLOSE_QUARTERS_R * S.safety_radius_m * (1 + CLOSE_QUARTERS_MARGIN_FRAC)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [far], S)


def test_the_wait_is_only_near_her_cpa():
    """Farther than the in-extremis window from her CPA (at both velocities) the return is flown:
    waiting for a distant crossing vessel held the boat on its parallel leg for minutes."""
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48], S)
    # the same passing geometry a minute and a half earlier: both vessels moved back along their tracks
    dt = S.in_extremis_tcpa_s + 30.0
    early_own = dataclasses.replace(OWN_48, north_m=-5.0 * dt)
    early = dataclasses.replace(TG_48, north_m=TG_48.north_m - 4.45 * math.cos(D(82.74)) * dt,
                                east_m=TG_48.east_m - 4.45 * math.sin(D(82.74)) * dt)
    back = _back(early_own, 319.0)
    assert _cpa(early_own, early)[1] > S.in_extremis_tcpa_s and _cpa(back, early)[1] > S.in_extremis_tcpa_s
    assert _cpa(back, early)[0] < CLOSE_QUARTERS_R * S.safety_radius_m      # it would still come close
    assert not port_return_waits(early_own, back, [early], S)


def test_no_wait_when_the_parallel_leg_is_the_nearer_pass_for_another_vessel():
    """table3: waiting for one vessel from port took the boat nearer a second one (223 m instead of 301)."""
    from service.decision.rule17c import CLOSE_QUARTERS_MARGIN_FRAC as M
    limit = CLOSE_QUARTERS_R * S.safety_radius_m * (1 + M)
    # a second vessel ahead on the port bow, crossing to starboard: the parallel leg passes her bow
    # close, the port return passes astern of her, farther off
    other = Target("o", 400.0, -250.0, D(100.0), 3.0)
    assert _cpa(OWN_48, other)[0] < limit and _cpa(OWN_48, other)[0] < _cpa(_back(OWN_48, 319.0), other)[0]
    assert port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48], S)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48, other], S)
    assert not port_return_waits(OWN_48, _back(OWN_48, 319.0), [other, TG_48], S)


def test_long_past_her_cpa_the_return_goes_even_if_it_meets_her_again():
    """Past her CPA at the mission course by more than a turn's time (TURN_S), a return that would close
    her again is a new approach, not a port turn before this encounter's CPA (random-0-0019: waited 45 s,
    100 s after her CPA)."""
    import service.decision.rule17c as r17
    t = Target("x", -104.0, -187.0, D(307.0), 2.2)            # on the port quarter, drawing away
    back = _back(OWN_48, 300.0)
    (dm, tm), (db, tb) = _cpa(OWN_48, t), _cpa(back, t)
    assert tm < -r17.TURN_S and 0.0 < tb <= S.in_extremis_tcpa_s and db < dm and db < CLOSE_QUARTERS_R * 60.0
    assert not port_return_waits(OWN_48, back, [t], S)
    # within a turn's time of it (her CPA at the mission course just passed): the wait stands (trafficgen 48)
    assert -r17.TURN_S < _cpa(OWN_48, TG_48)[1] <= 0.0 and port_return_waits(OWN_48, _back(OWN_48, 319.0), [TG_48], S)


def test_her_cpa_on_the_course_being_steered_decides_too():
    """random-0-0019: displaced by a starboard alteration, the mission course from there put her 7 s
    before a "CPA" 70 s after the real one (on the course the boat was steering): no wait then."""
    import service.decision.rule17c as r17
    back = _back(OWN_48, 319.0)
    steering = _back(OWN_48, 50.0)                     # still on a 50 deg starboard alteration
    assert _cpa(steering, TG_48)[1] < -r17.TURN_S
    assert port_return_waits(OWN_48, back, [TG_48], S)                 # (without the course steered)
    assert not port_return_waits(OWN_48, back, [TG_48], S, steering)
    assert port_return_waits(OWN_48, back, [TG_48], S, OWN_48)         # on the parallel leg: she is at her CPA
