"""service.modewatch: which heartbeats the service believes (issue 10, finding 4).  The oracle is the
operator's and the attacker's timeline: a real ArduPilot sends HEARTBEAT at 1 Hz and one at once on a
mode change; a forger can add frames in the autopilot's name whenever it likes."""

from __future__ import annotations

import pytest

from service.modewatch import ModeWatch

AUTO, GUIDED, MANUAL, HOLD = 10, 15, 0, 4


def replay(watch: ModeWatch, beats, expected=None):
    """Feed (t_s, mode, armed) heartbeats with 0.1 s ticks in between; return [(t, believed)] on change."""
    out, last = [], watch.believed
    t = 0.0
    for tb, mode, armed in sorted(beats):
        while t < tb:
            watch.tick(t)
            if watch.believed != last:
                out.append((round(t, 2), watch.believed))
                last = watch.believed
            t = round(t + 0.1, 6)
        watch.heartbeat(tb, mode, armed, expected)
        if watch.believed != last:
            out.append((round(tb, 2), watch.believed))
            last = watch.believed
    return out


def real(mode, start, end, period=1.0, armed=True):
    n = int(round((end - start) / period))
    return [(start + i * period, mode, armed) for i in range(n + 1)]


def test_a_forged_heartbeat_between_real_ones_is_never_believed():
    w = ModeWatch(1.5)
    beats = real(GUIDED, 0.0, 20.0) + [(5.3, MANUAL, True)]
    changes = replay(w, beats)
    assert changes == [(0.0, (GUIDED, True))]
    assert w.stats.contradicted == 1 and not w.suspect


def test_a_flood_of_forged_heartbeats_is_never_believed_while_real_ones_arrive():
    w = ModeWatch(1.5)
    forged = [(0.5 + 0.05 * i, MANUAL, False) for i in range(300)]       # 20 per second for 15 s
    changes = replay(w, real(GUIDED, 0.0, 20.0) + forged)
    assert changes == [(0.0, (GUIDED, True))]
    assert w.stats.contradicted >= 14


@pytest.mark.parametrize("phase", [0.0, 0.3, 0.99])
def test_the_operators_switch_is_believed_within_confirm_s(phase):
    """ArduPilot: a heartbeat at once on the switch, then the 1 Hz stream in the new mode."""
    w = ModeWatch(1.5)
    t_switch = 7.0 + phase
    beats = real(GUIDED, 0.0, 6.0) + [(t_switch, HOLD, True)] + real(HOLD, 8.0, 12.0)
    changes = replay(w, beats)
    assert changes[0] == (0.0, (GUIDED, True))
    (t, state), = changes[1:]
    assert state == (HOLD, True) and t_switch + 1.4 <= t <= t_switch + 1.6


def test_a_disarm_is_a_change_like_a_mode():
    w = ModeWatch(1.5)
    changes = replay(w, real(GUIDED, 0.0, 5.0) + real(GUIDED, 5.5, 9.5, armed=False))
    assert changes[-1][1] == (GUIDED, False) and 6.9 <= changes[-1][0] <= 7.1


def test_the_mode_the_service_asked_for_is_believed_at_once():
    w = ModeWatch(1.5)
    w.heartbeat(0.0, AUTO, True)
    assert w.heartbeat(0.4, GUIDED, True, expected_mode=GUIDED) == (GUIDED, True)
    assert w.heartbeat(0.5, HOLD, True, expected_mode=AUTO) is None        # not the one asked for
    assert w.suspect


def test_after_a_reboot_the_new_state_counts_at_once():
    w = ModeWatch(1.5)
    w.heartbeat(0.0, GUIDED, True)
    w.heartbeat(1.0, HOLD, False)                     # the rebooted autopilot's first heartbeat ...
    assert w.reboot() == (HOLD, False)                # ... and then its clock said "reboot"
    w2 = ModeWatch(1.5)
    w2.heartbeat(0.0, GUIDED, True)
    assert w2.reboot() is None                        # the clock first
    assert w2.heartbeat(0.5, MANUAL, False) == (MANUAL, False)


def test_confirm_zero_believes_every_heartbeat():
    w = ModeWatch(0.0)
    w.heartbeat(0.0, GUIDED, True)
    assert w.heartbeat(0.1, MANUAL, True) == (MANUAL, True)


# -- issue 12: the rules of the docstring one by one (mutation testing of service/modewatch.py) -----------

def test_a_change_is_believed_exactly_confirm_s_after_its_first_heartbeat_not_before():
    """'a real change ... is believed 1.5 s after its first heartbeat' (autopilot time)."""
    w = ModeWatch(1.5)
    w.heartbeat(0.0, GUIDED, True)
    assert w.heartbeat(10.0, HOLD, True) is None and w.suspect
    assert w.tick(11.4) is None and w.believed == (GUIDED, True)
    assert w.heartbeat(11.0, HOLD, True) is None              # the stream goes on in HOLD: window not restarted
    assert w.tick(11.5) == (HOLD, True) and w.believed == (HOLD, True) and not w.suspect
    assert w.tick(20.0) is None                               # believed once, not again


def test_a_heartbeat_of_the_candidate_itself_confirms_once_the_window_is_over():
    """No tick in between: the 1 Hz stream alone confirms the change."""
    w = ModeWatch(1.5)
    w.heartbeat(0.0, GUIDED, True)
    assert w.heartbeat(5.0, MANUAL, True) is None
    assert w.heartbeat(6.0, MANUAL, True) is None
    assert w.heartbeat(7.0, MANUAL, True) == (MANUAL, True)


def test_a_new_candidate_starts_its_own_window_and_the_stream_decides_which_mode():
    """The operator flicks HOLD then MANUAL: the mode believed is the one the stream goes on showing,
    confirm_s after *its* first heartbeat - never HOLD, which the autopilot showed for one second."""
    w = ModeWatch(1.5)
    beats = real(GUIDED, 0.0, 5.0) + [(5.5, HOLD, True), (6.5, MANUAL, True)] + real(MANUAL, 7.5, 12.0)
    changes = replay(w, beats)
    assert [s for _, s in changes] == [(GUIDED, True), (MANUAL, True)]
    assert 7.9 <= changes[-1][0] <= 8.1                        # 6.5 + 1.5


def test_the_mode_asked_for_counts_at_once_only_if_armed_is_unchanged():
    """The service asked for GUIDED; GUIDED *disarmed* is not what it asked for (a disarm is someone's act)."""
    w = ModeWatch(1.5)
    w.heartbeat(0.0, AUTO, True)
    assert w.heartbeat(1.0, GUIDED, False, expected_mode=GUIDED) is None
    assert w.suspect and w.believed == (AUTO, True)
    assert w.tick(2.5) == (GUIDED, False)
    assert w.stats.expected == 0 and w.stats.confirmed == 1


def test_the_mode_asked_for_is_believed_even_while_another_change_is_pending():
    w = ModeWatch(1.5)
    w.heartbeat(0.0, AUTO, True)
    assert w.heartbeat(0.2, MANUAL, True) is None and w.suspect           # a forged MANUAL ...
    assert w.heartbeat(0.4, GUIDED, True, expected_mode=GUIDED) == (GUIDED, True)   # ... then our GUIDED
    assert not w.suspect                                                   # the forged candidate is gone
    assert w.tick(5.0) is None and w.believed == (GUIDED, True)
    assert w.stats.expected == 1 and w.stats.changes == 1


def test_a_reboot_believes_only_the_next_heartbeat_at_once():
    """After the reboot the next state counts at once - and the one after is a candidate again: a forger
    does not get a free pass because the autopilot once rebooted."""
    w = ModeWatch(1.5)
    w.heartbeat(0.0, GUIDED, True)
    assert w.reboot() is None
    assert w.heartbeat(0.5, HOLD, False) == (HOLD, False)
    assert w.heartbeat(0.7, MANUAL, True) is None and w.suspect
    assert w.heartbeat(1.5, HOLD, False) is None and w.believed == (HOLD, False) and not w.suspect
    # a reboot that finds a candidate pending believes it, and then the watch is normal again
    w2 = ModeWatch(1.5)
    w2.heartbeat(0.0, GUIDED, True)
    w2.heartbeat(0.5, HOLD, False)
    assert w2.reboot() == (HOLD, False) and not w2.suspect
    assert w2.heartbeat(0.8, MANUAL, True) is None and w2.believed == (HOLD, False)


def test_the_same_state_again_changes_nothing_and_tick_without_candidate_is_quiet():
    w = ModeWatch(1.5)
    assert not w.suspect                                                   # nothing pending before any heartbeat
    assert w.tick(0.0) is None and w.believed is None                      # nothing heard yet
    assert w.heartbeat(0.0, GUIDED, True) == (GUIDED, True)
    for t in range(1, 6):
        assert w.heartbeat(float(t), GUIDED, True) is None
        assert w.tick(t + 0.5) is None
    assert w.believed == (GUIDED, True) and not w.suspect


def test_the_counters_say_what_happened():
    """ModeWatchStats: heartbeats seen, believed changes (confirmed / asked for / after a reboot),
    candidates contradicted."""
    w = ModeWatch(1.5)
    w.heartbeat(0.0, GUIDED, True)                      # first: believed, not a change
    w.heartbeat(0.5, MANUAL, True)                      # forged ...
    w.heartbeat(1.0, GUIDED, True)                      # ... contradicted
    w.heartbeat(2.0, HOLD, True)                        # the operator
    w.tick(3.5)                                         # ... confirmed
    w.heartbeat(4.0, GUIDED, True, expected_mode=GUIDED)   # the service took the helm
    w.reboot()
    w.heartbeat(5.0, AUTO, False)                       # after the reboot
    st = w.stats
    assert (st.heartbeats, st.contradicted, st.confirmed, st.expected, st.changes) == (6, 1, 1, 1, 3)
    w.heartbeat(6.0, GUIDED, False, expected_mode=GUIDED)   # the service asked again (armed unchanged)
    assert (w.stats.expected, w.stats.changes) == (2, 4)
    w.heartbeat(7.0, HOLD, False)                       # the operator again: a second confirmation
    w.tick(8.5)
    assert (w.stats.confirmed, w.stats.changes) == (2, 5) and w.believed == (HOLD, False)
