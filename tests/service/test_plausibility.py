"""Plausibility gates at the MAVLink edge (issue 10, build 3): the autopilot clock, the own-ship
innovation gate and its command gate, PARAM_VALUE only when requested and from the autopilot."""

from __future__ import annotations

import asyncio
import json
import math

import pytest

from protocols.geo import LocalFrame
from service.clock import AutopilotClock
from service.config import MavlinkConfig
from service.link import AutopilotLink
from service.ownship import OwnShipEstimator
from service.plausibility import OwnShipGate

ORIGIN = (59.9, 10.7)
FR = LocalFrame(*ORIGIN)


def _stream(c, t0_ms, n, w0, dt_ms=100, dw=0.004):
    w = w0
    for i in range(n):
        c.observe_boot_ms(t0_ms + i * dt_ms, w)
        w += dw
    return w


def test_clock_rejects_a_forward_jump_and_a_stale_stamp():
    c = AutopilotClock()
    w = _stream(c, 100_000, 50, 0.0)
    t = c.now_s
    assert not c.observe_boot_ms(4_000_000_000, w)       # +46 days in 4 ms of wall time
    assert not c.observe_boot_ms(60_000, w)              # 45 s back, not a fresh boot
    assert c.now_s == t and c.stats.jumps_rejected == 2 and c.stats.reboots == 0
    _stream(c, 105_000, 10, w)
    assert c.now_s == pytest.approx(t + 0.1 + 0.9)
    # a real reboot: time_boot_ms restarts near 0 and goes on from there: believed at the 5th stamp
    flags = [c.observe_boot_ms(1500 + 100 * i, w + 1.0 + 0.1 * i) for i in range(5)]
    assert flags == [False] * 4 + [True] and c.stats.reboots == 1 and c.stats.reboot_stamps_held == 4
    assert c.stats.jumps_rejected == 2 and c.stats.reboots_refused == 0


def test_one_stamp_like_a_fresh_boot_is_not_a_reboot():
    """A single frame stamped 1 s after boot amid a 100 s stream (a forger with the autopilot's ids,
    or a stray frame): held, then refused when the stream carries on; the clock never moved."""
    c = AutopilotClock()
    w = _stream(c, 100_000, 50, 0.0)
    t = c.now_s
    for forged in range(3):          # three separate forgeries, each followed by the real stream
        assert not c.observe_boot_ms(1_000, w)
        assert c.now_s == t
        w = _stream(c, 105_000 + forged * 1_000, 5, w)
        t = c.now_s
    assert c.stats.reboots == 0 and c.epoch == 0 and c.stats.reboots_refused == 3
    # four stamps of a "reboot", then the old stream again: still not one
    for i in range(4):
        assert not c.observe_boot_ms(1_000 + 100 * i, w + 0.01 * i)
    _stream(c, 110_000, 2, w + 0.1)
    assert c.stats.reboots == 0 and c.stats.reboots_refused == 4


def test_clock_accepts_a_confirmed_jump_and_a_long_gap():
    c = AutopilotClock(confirm_stamps=3)
    w = _stream(c, 100_000, 10, 0.0)
    # 100 s later after 1 s of wall time (a sped-up autopilot, link silent): plausible
    assert not c.observe_boot_ms(201_000, w + 1.0) and c.stats.jumps_rejected == 0
    # a jump the stamps after it continue, the old stream silent 0.5 s of wall time meanwhile: a new
    # epoch, reported like a reboot
    t = c.now_s
    w += 1.0
    flags = [c.observe_boot_ms(10_000_000 + i * 100, w + 0.3 * i) for i in range(3)]
    assert flags == [False, False, True] and c.stats.jumps_accepted == 1
    assert c.now_s == pytest.approx(t)                 # continuous time carries on


def test_a_burst_of_forged_stamps_amid_the_real_stream_is_never_a_new_epoch():
    """Ten rising stamps (a jump +46 days, or a fresh boot) within 10 ms, then the real stream again,
    five times over: the candidate has its stamps but the old stream never fell silent 0.5 s."""
    c = AutopilotClock()
    w = _stream(c, 100_000, 20, 0.0, dt_ms=50, dw=0.05)
    t_ms = 101_000
    for k in range(5):
        base = 4_000_000_000 if k % 2 else 1_000
        assert not any(c.observe_boot_ms(base + 10 * i, w + 0.001 * i) for i in range(10))
        w = _stream(c, t_ms, 4, w + 0.02, dt_ms=50, dw=0.05)
        t_ms += 200
    assert c.epoch == 0 and c.stats.reboots == 0 and c.stats.jumps_accepted == 0
    assert c.stats.reboots_refused == 3 and c.now_s == pytest.approx((t_ms - 50 - 100_000) / 1000.0)


def _e7(north, east):
    lat, lon = FR.to_geodetic(north, east)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def test_own_ship_gate_teleport_speed_and_coast():
    o = OwnShipEstimator(origin=ORIGIN, max_dr_s=5.0, max_speed_mps=20.0, reacquire_fixes=3)
    for i in range(10):
        assert o.on_global_position(i * 0.1, *_e7(0.5 * i, 0.0), 500, 0)
    # 11,771 km away; 46 m ahead of the prediction (463 m/s); 300 m/s reported
    lat7 = int(-46.0e7)
    assert not o.on_global_position(1.0, lat7, _e7(0, 0)[1], 500, 0)
    assert not o.on_global_position(1.1, *_e7(0.5 * 11 + 46.3, 0.0), 500, 0)
    assert not o.on_global_position(1.2, *_e7(6.0, 0.0), 30000, 0)
    assert o.stats.rejections() == {"invalid": 0, "speed": 1, "innovation": 2}
    s = o.state_at(1.2)                                 # the last good fix, dead-reckoned
    assert s.north_m == pytest.approx(4.5 + 5.0 * 0.3, abs=0.05) and s.speed_mps == pytest.approx(5.0)
    assert o.coasting
    # the coast is bounded: no own ship after max_dr_s
    assert o.state_at(0.9 + 5.1) is None
    # a real re-acquisition (3 fixes agreeing with one another, 200 m away): taken
    for i in range(3):
        o.on_global_position(2.0 + 0.1 * i, *_e7(200.0 + 0.5 * i, 0.0), 500, 0)
    assert o.stats.reacquired == 1 and o.state_at(2.2).north_m == pytest.approx(201.0, abs=0.05)
    # an ordinary manoeuvre passes: 5 m/s north to 5 m/s east over 5 s (1.4 m/s^2)
    o2 = OwnShipEstimator(origin=ORIGIN)
    n = e = 0.0
    for i in range(51):
        a = math.radians(90.0 * min(1.0, i / 50.0))
        vn, ve = 5.0 * math.cos(a), 5.0 * math.sin(a)
        assert o2.on_global_position(i * 0.1, *_e7(n, e), int(vn * 100), int(ve * 100)), i
        n, e = n + vn * 0.1, e + ve * 0.1
    assert o2.stats.rejected_innovation == 0


def test_command_gate_says_so_once():
    g = OwnShipGate()
    assert g.check(True, True) == []
    (t,) = g.check(False, True)
    assert "not commanding" in t.text and t.severity == 2 and g.blocked
    assert g.check(False, True) == []
    (t,) = g.check(True, True)
    assert not g.blocked and "good" in t.text


class _Param:
    def __init__(self, name, value, comp):
        self.param_id, self.param_value, self._comp = name, value, comp

    def get_srcComponent(self):
        return self._comp


async def test_param_value_only_when_requested_and_from_the_autopilot():
    link = AutopilotLink(MavlinkConfig(url="tcp:127.0.0.1:5760"))
    link.target_system, link.target_component = 1, 1
    link._on_param(_Param("WP_SPEED", 0.5, 1))          # unrequested
    assert link.wp_speed_mps is None and link.stats.params_rejected == 1
    fut = asyncio.get_running_loop().create_future()
    link._param_waiters["WP_SPEED"] = [fut]
    link._on_param(_Param("WP_SPEED", 0.5, 2))          # requested, but from another component
    assert link.wp_speed_mps is None and link.stats.params_rejected == 2
    link._on_param(_Param("WP_SPEED", 4.0, 1))          # the answer
    assert link.wp_speed_mps == 4.0 and fut.result() == 4.0
    link._on_param(_Param("WP_SPEED", 0.5, 1))          # a second, unrequested one
    assert link.wp_speed_mps == 4.0 and link.stats.params_rejected == 3


async def test_service_stops_commanding_when_own_position_is_implausible(tmp_path):
    """Own-ship fixes that jump about (a faulty or spoofed GNSS): the last good fix is held for the
    bounded coast, then the service sends no setpoints and tells the GCS once; it commands again once
    consistent fixes come back."""
    import random
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_app_loop import GUIDED, State, start_rig, until

    r = await start_rig(tmp_path)
    ap, svc, fake = r.ap, r.svc, r.fake
    try:
        fake.threat = True
        assert await until(lambda: ap.mode == GUIDED and svc.guidance.state is State.AVOID)
        good = ap.lat_lon_e7
        rng = random.Random(1)
        ap.lat_lon_e7 = lambda n, e: good(n + rng.uniform(-2000, 2000), e + rng.uniform(-2000, 2000))
        assert await until(lambda: any("own position rejected" in t for t in ap.statustexts), 5.0)
        n_sp = len(ap.setpoints)
        await asyncio.sleep(0.3)                       # ~3 s of autopilot time
        assert len(ap.setpoints) <= n_sp + 1 and svc._own_gate.withheld > 0
        assert svc.ownship.stats.rejected_innovation > 10
        assert sum("own position rejected" in t for t in ap.statustexts) == 1
        ap.lat_lon_e7 = good
        assert await until(lambda: any("own position good" in t for t in ap.statustexts), 5.0)
        n_sp = len(ap.setpoints)
        assert await until(lambda: len(ap.setpoints) > n_sp + 2, 5.0)
    finally:
        svc.request_stop()
        await asyncio.wait_for(r.task, 10)
        await ap.close()


# -- issue 12: the innovation gate's formula, term by term (mutation testing of service/ownship.py) -------

def test_own_ship_gate_position_allows_the_hulls_acceleration_over_the_gap():
    """|p - (p0 + v0 dt)| <= noise_m + 0.5 max_accel dt^2 + vel_noise dt: after a 4 s gap (15 + 16 + 4
    = 35 m) a fix 30 m off the prediction is a boat that accelerated; 40 m off is not."""
    for off, ok in ((30.0, True), (40.0, False)):
        o = OwnShipEstimator(origin=ORIGIN, max_dr_s=5.0)
        assert o.on_global_position(0.0, *_e7(0.0, 0.0), 500, 0)
        assert o.on_global_position(4.0, *_e7(20.0 + off, 0.0), 500, 0) is ok, off


def test_own_ship_gate_velocity_jump_north_or_east():
    """|v - v0| <= max_accel dt + vel_noise: 5 m/s north becoming 9 m/s north (or 5 m/s north + 4 m/s
    east) in 1 s is rejected, whichever component jumps."""
    for vn2, ve2 in ((900, 0), (500, 400), (100, 0)):
        o = OwnShipEstimator(origin=ORIGIN)
        assert o.on_global_position(0.0, *_e7(0.0, 0.0), 500, 0)
        assert not o.on_global_position(1.0, *_e7(5.0, 0.0), vn2, ve2), (vn2, ve2)
        assert o.stats.rejected_innovation == 1
    o = OwnShipEstimator(origin=ORIGIN)
    assert o.on_global_position(0.0, *_e7(0.0, 0.0), 500, 0)
    assert o.on_global_position(1.0, *_e7(5.0, 0.0), 750, 0)      # 2.5 m/s in 1 s: within 2 + 1


def test_own_ship_every_reacquisition_is_counted():
    o = OwnShipEstimator(origin=ORIGIN, reacquire_fixes=3)
    assert o.on_global_position(0.0, *_e7(0.0, 0.0), 500, 0)
    t = 0.0
    for jump in (300.0, 600.0):
        for i in range(3):
            t += 0.1
            o.on_global_position(t, *_e7(jump + 0.5 * i, 0.0), 500, 0)
    assert o.stats.reacquired == 2 and o.state_at(t).north_m == pytest.approx(601.0, abs=0.05)


def test_a_sped_up_reboot_is_believed_though_its_boot_time_passes_half_the_old_one_first():
    """At 25x the rebooted autopilot's boot time runs past half its old one (10 s -> 5 s) before the
    0.25 s of wall time have passed: it is still that reboot (the candidate's stream), believed once."""
    c = AutopilotClock()
    w = _stream(c, 0, 101, 0.0, dt_ms=100, dw=0.004)      # 10 s of boot time at 25x
    t = c.now_s
    flags = []
    for i in range(200):                                   # 50 ms of boot time per 2 ms of wall
        flags.append(c.observe_boot_ms(50 * i, w + 0.002 * i))
    assert flags.count(True) == 1 and c.stats.reboots == 1 and c.stats.reboots_refused == 0
    k = flags.index(True)
    # believed 0.25 s of wall time after the last old stamp (at w - 0.004), past 5 s of boot time
    assert 0.25 <= 0.002 * k + 0.004 < 0.252 and 50 * k > 5_000
    assert c.now_s == pytest.approx(t + (50 * 199 - 50 * k) / 1000.0)   # continuous from there


def test_own_ship_a_fix_at_the_end_of_the_coast_is_taken_at_once():
    """issue 12, seed-24 triage: the coast is bounded by max_dr_s inclusive (the own ship is still
    produced exactly max_dr_s after the last good fix), so a consistent fix arriving then continues
    the track directly - not counted as a rejected innovation, no re-acquisition needed; later
    than that it must re-acquire."""
    o = OwnShipEstimator(origin=ORIGIN, max_dr_s=5.0, reacquire_fixes=3)
    for i in range(3):
        assert o.on_global_position(i * 0.5, *_e7(2.5 * i, 0.0), 500, 0)
    assert o.state_at(1.0 + 5.0) is not None
    assert o.on_global_position(6.0, *_e7(5.0 + 25.0, 0.0), 500, 0)            # 5 m/s for 5 s: where predicted
    assert o.stats.rejected_innovation == 0 and o.state_at(6.0).north_m == pytest.approx(30.0, abs=0.05)
    assert not o.on_global_position(11.5, *_e7(30.0 + 27.5, 0.0), 500, 0)      # 5.5 s later: re-acquire
    assert o.stats.rejected_innovation == 1


def test_own_ship_gate_judges_the_gap_between_fixes_at_any_autopilot_time():
    """issue 12, seed-25 triage: an hour into the mission (autopilot time 3600 s), a fix 46 m ahead of
    the prediction 0.1 s after the last is still a jump (the gate is over the 0.1 s between them, not
    over the clock's value); an ordinary next fix passes."""
    o = OwnShipEstimator(origin=ORIGIN, max_speed_mps=20.0)
    for i in range(10):
        assert o.on_global_position(3600.0 + i * 0.1, *_e7(0.5 * i, 0.0), 500, 0)
    assert not o.on_global_position(3601.0, *_e7(0.5 * 10 + 46.3, 0.0), 500, 0)
    assert o.stats.rejected_innovation == 1
    assert o.on_global_position(3601.1, *_e7(0.5 * 11, 0.0), 500, 0)


def test_own_ship_a_reboot_forgets_the_fix_and_is_counted_once():
    """issue 12, seed-26: ``reset`` (an autopilot reboot) - no own ship until the next fix, one reset
    counted per reboot."""
    o = OwnShipEstimator(origin=ORIGIN)
    assert o.on_global_position(0.0, *_e7(0.0, 0.0), 500, 0)
    o.reset()
    assert o.state_at(0.1) is None and o.stats.resets == 1
    o.reset()
    assert o.stats.resets == 2
