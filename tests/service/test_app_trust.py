"""service.app with a fake autopilot on loopback: MAVLink trust (issue 10, build 4).  A forged
HEARTBEAT in the autopilot's name does not stand the service down; the operator's real switch
still does, and fast; a reboot is reported as a reboot; the autopilot is pinned by sysid *and*
compid (own ship, modes, ACKs from another component are ignored)."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import GUIDED, HOLD, MANUAL  # noqa: E402
from test_app_loop import start_rig, until  # noqa: E402

from protocols.mavlink import mav  # noqa: E402
from protocols.mavlink.codec import MavCodec  # noqa: E402
from service.guidance import State  # noqa: E402


def _forged_heartbeat(codec: MavCodec, mode: int, armed: bool = True) -> bytes:
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return codec.encode(codec.mav.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   base, mode, mav.MAV_STATE_ACTIVE))


async def _avoiding(tmp_path):
    rig = await start_rig(tmp_path)
    rig.fake.threat = True
    assert await until(lambda: rig.ap.mode == GUIDED and rig.svc.guidance.state is State.AVOID)
    return rig


async def _stop(rig):
    if not rig.task.done():
        rig.svc.request_stop()
        await rig.task
    await rig.ap.close()


async def test_one_forged_manual_heartbeat_does_not_stand_the_service_down(tmp_path):
    rig = await _avoiding(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        forger = MavCodec(1, 1)                   # the autopilot's own ids
        n_sp = len(ap.setpoints)
        ap.send_raw(_forged_heartbeat(forger, MANUAL))
        assert await until(lambda: svc.modewatch.stats.contradicted >= 1, 3.0)
        assert await until(lambda: len(ap.setpoints) >= n_sp + 10, 3.0)     # still steering
        assert svc.guidance.state is State.AVOID and svc.guidance.stats.overrides == 0
        assert not any("standing down" in t for t in ap.statustexts), ap.statustexts
        # a burst of them (20, faster than the real 2 Hz heartbeats here) neither
        for _ in range(20):
            ap.send_raw(_forged_heartbeat(forger, MANUAL, armed=False))
        assert await until(lambda: svc.modewatch.stats.contradicted >= 2, 3.0)
        assert svc.guidance.state is State.AVOID and ap.mode == GUIDED
        # the operator's real switch still wins, within mode_confirm_s (1.5 s) of autopilot time
        t0 = ap.boot_s
        ap.mode = HOLD
        assert await until(lambda: svc.guidance.state is State.OVERRIDE, 3.0)
        # the fake's next heartbeat (0.5 s period; ArduPilot sends one at once) + 1.5 s + polling
        assert ap.boot_s - t0 <= 0.5 + 1.5 + 0.4, ap.boot_s - t0
        assert "COLAV: operator took HOLD, standing down" in ap.statustexts
        n_cmd = len(ap.commands)
        assert await until(lambda: ap.boot_s > t0 + 5.0, 3.0)
        assert not [c for c in ap.commands[n_cmd:] if c.command == mav.MAV_CMD_DO_SET_MODE]
        # back in GUIDED (the operator's choice, or a stand-down that was wrong): nobody steers - the
        # service does not take the helm back, but says so once
        n_sp = len(ap.setpoints)
        ap.mode = GUIDED
        assert await until(lambda: "COLAV: GUIDED but not steering, take control" in ap.statustexts, 5.0)
        assert await until(lambda: ap.boot_s > t0 + 10.0, 3.0)
        assert len(ap.setpoints) == n_sp and svc.guidance.state is State.OVERRIDE
        assert ap.statustexts.count("COLAV: GUIDED but not steering, take control") == 1
    finally:
        await _stop(rig)


async def test_no_mode_command_while_a_change_is_unconfirmed(tmp_path):
    """RESUMING, the hand-back unanswered (retried every 0.2 s), and the operator switches to MANUAL:
    from the heartbeat that shows it, the service never sends its mode over the operator's."""
    rig = await start_rig(tmp_path, mode_confirm_s=20.0, mode_timeout_s=0.2, mode_retries=50)
    ap, svc = rig.ap, rig.svc
    try:
        rig.fake.threat = True
        assert await until(lambda: ap.mode == GUIDED and svc.guidance.state is State.AVOID)
        ap.ignore_modes.add(10)                   # ACK accepted, but AUTO never comes: retries
        rig.fake.threat = False
        assert await until(lambda: svc.guidance.state is State.RESUMING, 10.0)
        assert await until(lambda: svc.guidance.stats.mode_retries >= 2, 3.0)
        ap.mode = MANUAL
        ap._heartbeat()                           # ArduPilot: a heartbeat at once on a mode change
        n_cmd = len(ap.commands)
        assert await until(lambda: svc.modewatch.stats.commands_withheld >= 3, 5.0)
        sent = [c for c in ap.commands[n_cmd:] if c.command == mav.MAV_CMD_DO_SET_MODE]
        assert len(sent) <= 1, len(sent)          # at most one already on the wire
        assert await until(lambda: svc.guidance.state is State.OVERRIDE, 5.0)
        assert "COLAV: operator took MANUAL, standing down" in ap.statustexts
    finally:
        await _stop(rig)


async def test_a_reboot_is_reported_as_a_reboot(tmp_path):
    rig = await _avoiding(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        ap.armed, ap.mode = False, HOLD           # ArduPilot boots disarmed in its initial mode
        ap.reboot()
        assert await until(lambda: svc.guidance.state is State.OVERRIDE, 5.0)
        assert await until(lambda: svc.stats.reboots == 1, 3.0)
        assert "COLAV: autopilot rebooted, standing down" in ap.statustexts
        assert not any("operator took" in t or t.startswith("COLAV: disarmed") for t in ap.statustexts), \
            ap.statustexts
        assert svc.guidance.reason == "autopilot rebooted"
    finally:
        await _stop(rig)


async def test_one_frame_stamped_like_a_fresh_boot_does_not_stand_the_service_down(tmp_path):
    """Mid-avoidance, single ATTITUDE / SYSTEM_TIME frames in the autopilot's name stamped 1 s after
    boot (what a reboot looks like), then a burst of 20 rising ones: no reboot, no stand-down, still
    steering; each "reboot" refused and counted."""
    rig = await _avoiding(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        forger = MavCodec(1, 1)
        for k in range(3):
            n_sp = len(ap.setpoints)
            if k % 2:
                ap.send_raw(forger.encode(forger.mav.system_time_encode(0, 1_000 + k)))
            else:
                ap.send_raw(forger.encode(forger.mav.attitude_encode(1_000 + k, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
            assert await until(lambda: len(ap.setpoints) >= n_sp + 10, 3.0)     # still steering
        # a burst of 20 rising ones (ATTITUDE, as the autopilot streams them) between its real frames
        n_sp = len(ap.setpoints)
        for i in range(20):
            ap.send_raw(forger.encode(forger.mav.attitude_encode(2_000 + 20 * i, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
        assert await until(lambda: len(ap.setpoints) >= n_sp + 10, 3.0)
        assert svc.stats.reboots == 0 and svc.clock.stats.reboots_refused == 4
        assert svc.guidance.state is State.AVOID and ap.mode == GUIDED
        assert not any("rebooted" in t or "standing down" in t for t in ap.statustexts), ap.statustexts
        from service.plausibility import status_counters
        assert status_counters(svc)["rej.clock.reboot_unconfirmed"] == 4
    finally:
        await _stop(rig)


async def test_own_ship_and_modes_only_from_the_pinned_component(tmp_path):
    rig = await start_rig(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        other = MavCodec(1, 2)                    # same system, another component
        n = svc.link.stats.foreign_component
        ap.send_raw(_forged_heartbeat(other, MANUAL))
        ap.send_raw(other.encode(other.mav.global_position_int_encode(
            int(ap.boot_s * 1000), int(-46e7), 0, 0, 0, 0, 0, 0, 0)))
        assert await until(lambda: svc.link.stats.foreign_component >= n + 2, 3.0)
        assert svc.guidance.state is State.TRANSIT and svc.modewatch.stats.contradicted == 0
        assert svc.ownship.stats.rejections().get("innovation", 0) == 0
        assert (svc.link.target_system, svc.link.target_component) == (1, 1)
    finally:
        await _stop(rig)


async def test_guided_refused_is_retried_but_told_once_a_minute(tmp_path):
    """The autopilot refuses GUIDED while the threat lasts: the service keeps retrying every
    engage_backoff_s (5 s of autopilot time) but the CRITICAL text goes out once a minute."""
    rig = await start_rig(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        ap.deny_modes.add(GUIDED)
        rig.fake.threat = True
        t0 = ap.boot_s
        assert await until(lambda: svc.guidance.stats.mode_failures >= 4, 10.0)
        refused = [t for t in ap.statustexts if t == "COLAV: GUIDED refused, avoid manually!"]
        assert ap.boot_s - t0 < 60.0 and len(refused) == 1, (ap.boot_s - t0, refused)
        assert await until(lambda: ap.boot_s - t0 > 62.0, 15.0)
        assert await until(lambda: len([t for t in ap.statustexts if "GUIDED refused" in t]) == 2, 5.0)
    finally:
        await _stop(rig)


async def test_link_lost_and_back_and_a_burst_of_rejections_are_told(tmp_path):
    rig = await start_rig(tmp_path)
    ap, svc = rig.ap, rig.svc
    try:
        ap.silent = True                          # no heartbeat, no telemetry (it still listens)
        assert await until(lambda: "COLAV: autopilot link lost" in ap.statustexts, 5.0)
        ap.silent = False
        assert await until(lambda: any(t.startswith("COLAV: autopilot link back after ") for t in ap.statustexts), 5.0)
        forger = MavCodec(1, 1)
        for _ in range(15):                       # unrequested PARAM_VALUEs: refused and counted
            ap.send_raw(forger.encode(forger.mav.param_value_encode(b"WP_SPEED", 0.5, 4, 1000, 0)))
        assert await until(lambda: any("rejected: mavlink.param_value" in t for t in ap.statustexts), 5.0)
        (t,) = [t for t in ap.statustexts if "rejected:" in t]
        assert t.startswith("COLAV: ") and int(t.split()[1]) >= 15
    finally:
        await _stop(rig)
