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
