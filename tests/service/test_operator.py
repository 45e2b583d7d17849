"""service.operator: what the operator is told, and how often (issue 10, build 7)."""

from __future__ import annotations

from service.operator import LINK_FLAP_S, Notices

REFUSED = "COLAV: GUIDED refused, avoid manually!"


def test_guided_refused_is_one_critical_a_minute_other_texts_every_time():
    n = Notices()
    sent = [t for t in range(0, 300, 5) if n.allow(REFUSED, float(t))]       # refused every 5 s
    assert sent == [0, 60, 120, 180, 240]
    assert all(n.allow("COLAV: give-way head-on MMSI 1, alter 035", float(t)) for t in range(0, 20, 5))
    assert n.stats.suppressed["COLAV: GUIDED refused"] == 55


def test_link_lost_and_back_are_told_as_a_pair_and_a_flapping_link_once():
    n = Notices()
    texts = lambda out: [s.text for s in out]  # noqa: E731
    assert texts(n.link_event("up", 0.0)) == []                    # the first connection: nothing
    assert texts(n.link_event("lost", 10.0)) == ["COLAV: autopilot link lost"]
    assert texts(n.link_event("up", 22.4)) == ["COLAV: autopilot link back after 12 s"]
    # flapping: lost again 2 s later, back, lost ... nothing new until it stays lost LINK_FLAP_S
    assert texts(n.link_event("lost", 24.0)) == []
    assert texts(n.link_event("up", 25.0)) == []
    assert texts(n.link_event("lost", 26.0)) == []
    assert texts(n.link_tick(26.0 + LINK_FLAP_S - 1)) == []
    assert texts(n.link_tick(26.0 + LINK_FLAP_S)) == ["COLAV: autopilot link lost"]
    assert texts(n.link_tick(100.0)) == []                          # once
    assert texts(n.link_event("up", 120.0)) == ["COLAV: autopilot link back after 94 s"]
    assert n.link_flaps == 2


def test_a_burst_of_rejected_input_is_summarised_once_a_minute():
    n = Notices()
    assert n.rejections({"nmea.checksum": 9}, 0.0) == []            # fewer than 10: nothing
    (t,) = n.rejections({"nmea.checksum": 9, "mavlink.unsigned": 40}, 1.0)
    assert t.text == "COLAV: 49 rejected: mavlink.unsigned" and t.severity == 4
    assert n.rejections({"nmea.checksum": 9, "mavlink.unsigned": 400}, 30.0) == []   # within a minute
    (t,) = n.rejections({"nmea.checksum": 509, "mavlink.unsigned": 400}, 61.0)
    assert t.text == "COLAV: 860 rejected: nmea.checksum"          # counted since the last notice
    assert len(t.text) <= 50


def test_guided_without_anyone_steering_is_told_once_per_episode():
    n = Notices()
    assert n.unsteered(False, True) == []                            # avoiding in GUIDED: fine
    assert n.unsteered(True, False) == []                            # stood down, operator in HOLD
    (t,) = n.unsteered(True, True)
    assert t.text == "COLAV: GUIDED but not steering, take control" and t.severity == 2
    assert n.unsteered(True, True) == []
    assert n.unsteered(True, False) == [] and len(n.unsteered(True, True)) == 1   # a new episode


# -- issue 12: the rules of the docstring one by one (mutation testing of service/operator.py) ------------

import logging  # noqa: E402

from service.operator import CHECK_PERIOD_S, RATE_LIMITS_S  # noqa: E402

REBOOTED = "COLAV: autopilot rebooted, standing down"


def test_each_rate_limited_text_has_its_own_interval():
    """'a text whose lead is in RATE_LIMITS_S is sent at most once per that interval': the reboot text
    every 30 s, the refused takeover every 60 s, independently of each other."""
    assert RATE_LIMITS_S["COLAV: autopilot rebooted"] == 30.0
    n = Notices()
    reb = [t for t in range(0, 100, 5) if n.allow(REBOOTED, float(t))]
    ref = [t for t in range(0, 100, 5) if n.allow(REFUSED, float(t))]
    assert reb == [0, 30, 60, 90] and ref == [0, 60]
    assert n.stats.suppressed == {"COLAV: autopilot rebooted": 16, "COLAV: GUIDED refused": 18}
    assert n.stats.sent == 6


def test_a_text_is_held_back_until_the_full_interval_has_passed():
    n = Notices()
    assert n.allow(REFUSED, 100.0)
    assert not n.allow(REFUSED, 159.9)
    assert n.allow(REFUSED, 160.0)                          # 60 s after the last one sent
    assert not n.allow(REFUSED, 219.0)                      # counted from 160, not from 100


def test_other_texts_are_never_held_back_and_are_counted_as_sent():
    n = Notices()
    texts = ["COLAV: give-way head-on MMSI 1, alter 035", "COLAV: operator took control (MANUAL)",
             "COLAV: track lost MMSI 7"]
    assert all(n.allow(t, 0.0) for t in texts for _ in range(3))
    assert n.stats.sent == 9 and n.stats.suppressed == {}


def test_the_held_back_texts_are_summarised_in_the_log_when_the_next_one_goes_out(caplog):
    n = Notices()
    caplog.set_level(logging.INFO, logger="usv_colav.operator")
    for t in range(0, 65, 5):
        n.allow(REFUSED, float(t))
    lines = [r.getMessage() for r in caplog.records if "statustext_suppressed" in r.getMessage()]
    assert lines == ["event=statustext_suppressed text='COLAV: GUIDED refused' count=11 over_s=60"]
    caplog.clear()
    n.allow(REFUSED, 130.0)                                  # nothing held back since: no summary
    assert not [r for r in caplog.records if "statustext_suppressed" in r.getMessage()]


def test_custom_limits_replace_the_default_ones():
    n = Notices({"COLAV: X": 10.0})
    assert [t for t in range(0, 30, 2) if n.allow("COLAV: X happened", float(t))] == [0, 10, 20]
    assert all(n.allow(REFUSED, float(t)) for t in range(0, 30, 2))       # not limited here


def test_link_texts_and_their_severities():
    from service.guidance import SEVERITY_NOTICE, SEVERITY_WARNING
    n = Notices()
    assert n.link_event("up", 5.0) == [] and n.link_tick(100.0) == []      # never lost: nothing
    (lost,) = n.link_event("lost", 200.0)
    assert lost.text == "COLAV: autopilot link lost" and lost.severity == SEVERITY_WARNING
    assert n.link_tick(200.0 + 10 * LINK_FLAP_S) == []                     # told already
    (back,) = n.link_event("up", 203.4)
    assert back.text == "COLAV: autopilot link back after 3 s" and back.severity == SEVERITY_NOTICE
    assert n.link_event("up", 204.0) == []                                  # up again: nothing new
    assert n.link_event("other", 205.0) == []


def test_a_link_lost_well_after_it_came_back_is_told_at_once():
    n = Notices()
    n.link_event("lost", 0.0)
    n.link_event("up", 10.0)
    assert [s.text for s in n.link_event("lost", 10.0 + LINK_FLAP_S + 1.0)] == ["COLAV: autopilot link lost"]
    assert n.link_flaps == 0


def test_a_flapping_link_that_comes_back_in_time_is_never_told():
    """Lost again within LINK_FLAP_S of 'back' and back before LINK_FLAP_S: neither 'lost' nor 'back'
    (a 'back' is told only if its 'lost' was)."""
    n = Notices()
    n.link_event("lost", 0.0)
    n.link_event("up", 5.0)
    assert n.link_event("lost", 6.0) == []
    assert n.link_tick(6.0 + LINK_FLAP_S - 0.5) == []
    assert n.link_event("up", 6.0 + LINK_FLAP_S - 0.1) == []
    assert n.link_tick(200.0) == []                                          # back: nothing pending
    assert n.link_flaps == 1


def test_rejections_exactly_burst_min_are_told_and_earlier_ones_count_towards_it():
    """'at least burst_min inputs were refused ... since the last notice'."""
    n = Notices()
    assert n.rejections({"zenoh.malformed": 9}, 0.0) == []
    (t,) = n.rejections({"zenoh.malformed": 10}, 1.0)                       # 9 earlier + 1 now
    assert t.text == "COLAV: 10 rejected: zenoh.malformed"
    assert n.stats.bursts == 1
    m = Notices(burst_min=3, burst_period_s=5.0)
    assert m.rejections({"a": 2}, 0.0) == []
    assert len(m.rejections({"a": 3}, 0.0)) == 1
    assert m.rejections({"a": 100}, 4.9) == []                              # within its period
    (u,) = m.rejections({"a": 100, "b": 2}, 5.0)
    assert u.text == "COLAV: 99 rejected: a"


def test_rejections_reasons_without_new_refusals_are_not_named(caplog):
    caplog.set_level(logging.INFO, logger="usv_colav.operator")
    n = Notices()
    n.rejections({"nmea.checksum": 500, "mavlink.unsigned": 20}, 0.0)
    caplog.clear()
    (t,) = n.rejections({"nmea.checksum": 500, "mavlink.unsigned": 35}, 60.0)
    assert t.text == "COLAV: 15 rejected: mavlink.unsigned"
    lines = [r.getMessage() for r in caplog.records if "rejected_inputs" in r.getMessage()]
    assert lines == ["event=rejected_inputs count=15 mavlink.unsigned=15"]


def test_the_rejection_totals_are_gathered_at_most_once_a_second():
    n = Notices()
    assert CHECK_PERIOD_S == 1.0
    got = [t / 10 for t in range(0, 35) if n.check_due(t / 10)]
    assert got == [0.0, 1.0, 2.0, 3.0]


def test_one_rejection_summary_per_period_at_any_clock():
    """At autopilot time 1000 s as at 0: a burst told, the next within the minute not."""
    n = Notices()
    assert len(n.rejections({"nmea.checksum": 20}, 1000.0)) == 1
    assert n.rejections({"nmea.checksum": 400}, 1030.0) == []
    assert len(n.rejections({"nmea.checksum": 400}, 1000.0 + n.burst_period_s)) == 1


def test_a_link_lost_told_late_after_a_flap_is_the_same_warning():
    """issue 12, seed-24 triage: told by link_tick (it flapped, then stayed lost) or at once, the
    operator gets the same text at WARNING severity (README's table), never a quieter INFO."""
    from service.guidance_events import SEVERITY_WARNING
    n = Notices()
    n.link_event("up", 0.0)
    (now,) = n.link_event("lost", 10.0)
    n.link_event("up", 12.0)
    assert n.link_event("lost", 13.0) == []                          # a flap: not yet
    (late,) = n.link_tick(13.0 + LINK_FLAP_S)
    assert (late.text, late.severity) == (now.text, now.severity) == ("COLAV: autopilot link lost", SEVERITY_WARNING)
