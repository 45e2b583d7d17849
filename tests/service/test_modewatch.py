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
