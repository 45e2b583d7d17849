"""Issue 10 ("trust nothing on the wire"): each finding of the adversarial run, replayed end to end
through the loop (plant + service over loopback, sped up).  Each asserts the ground truth (the plant's
minimum separation against its 50 m collision radius), the mission completed and the rejection counted."""

from __future__ import annotations

import asyncio
import json
import math
import socket
import time

import pyais
import pytest

from e2e_harness import (ROVER_GUIDED, SCENARIOS, assert_safe_and_completed, open_zenoh_peer,
                         run_closed_loop, wait_until)

pytestmark = pytest.mark.e2e
TARGET_MMSI = 257100001          # head_on.toml's target
TARGET_ID = f"mmsi:{TARGET_MMSI}"


def _vdo(mmsi: int, lat: float, lon: float, sog_kn: float, cog_deg: float, sentence: str = "VDO") -> bytes:
    """A type 1 position report as an ``!AIVDO`` (own ship) datagram, or ``!AIVDM`` (another vessel)."""
    lines = pyais.encode_dict({"type": 1, "mmsi": mmsi, "lat": lat, "lon": lon, "speed": sog_kn,
                               "course": cog_deg, "heading": int(cog_deg) % 360},
                              talker_id="AI", sentence_type=sentence)
    return ("\r\n".join(lines) + "\r\n").encode()


def _missing_cycles(run, t_from: float) -> int:
    """Decisions after ``t_from`` (autopilot s; plus one second: the cycle that was running when the
    test saw the target may have started before it) without the real target in the decision set."""
    return sum(1 for d in run.decisions
               if d["t_s"] > t_from + 1.0 and TARGET_ID not in {t["id"] for t in d["targets"]})


async def test_finding1_vdo_with_a_targets_mmsi_mid_avoidance(tmp_path):
    """Finding 1: an !AIVDO datagram carrying the target's MMSI - at the target's position and, worse,
    at the own ship's position - mid-avoidance.  The target stays a target; the service does not
    resume before it is past and clear."""
    seen: dict = {}

    async def during(ctx):
        svc = ctx.svc
        assert await wait_until(lambda: any(m == ROVER_GUIDED for _, m in ctx.modes), 30)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            (v,) = [v for v in svc.tracks.tracks(svc.now_s()) if v.target_id == TARGET_ID]
            sock.sendto(_vdo(TARGET_MMSI, v.lat_deg, v.lon_deg, 9.7, 180.0), ("127.0.0.1", ctx.nmea_port))
            fix = svc.ownship.fix
            sog_kn = math.hypot(fix.v_north_mps, fix.v_east_mps) * 3600 / 1852
            cog = math.degrees(math.atan2(fix.v_east_mps, fix.v_north_mps)) % 360
            sock.sendto(_vdo(TARGET_MMSI, fix.lat_deg, fix.lon_deg, sog_kn, cog), ("127.0.0.1", ctx.nmea_port))
        finally:
            sock.close()
        seen["t_inject"] = svc.now_s()
        assert await wait_until(lambda: svc.tracks.stats["own_ship_mismatch"] >= 1, 5)

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during)
    st = run.service.tracks.stats
    assert st["own_ship_mismatch"] >= 1            # the VDO at the target's position: rejected
    assert st["own_mmsi_elsewhere"] > 0            # learnt from the VDO at our position, still a target
    assert _missing_cycles(run, seen["t_inject"]) == 0
    assert_safe_and_completed(run)
    print(f"finding 1: min separation {run.min_separation_m:.1f} m (radius 50 m), counters "
          f"mismatch={st['own_ship_mismatch']} learned={st['own_ship_learned']} "
          f"elsewhere={st['own_mmsi_elsewhere']}")


async def test_finding2_zenoh_track_with_a_targets_mmsi(tmp_path):
    """Finding 2: Zenoh tracks_in reports with the target's MMSI at a false position (one stamped
    1e12, one stamped now) at 5 Hz.  The AIS track keeps priority in every cycle, the future stamp is
    rejected, the disagreeing report is one more (conservative) threat."""
    from protocols.zenoh_cfg import free_tcp_port

    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    holder: dict = {}

    async def during(ctx):
        svc = ctx.svc
        holder["session"] = await open_zenoh_peer(ep)
        pub = holder["session"].declare_publisher("usv/e2e/colav/tracks_in")
        assert await wait_until(lambda: svc.tracks.frame is not None and
                                any(v.target_id == TARGET_ID for v in svc.tracks.tracks(svc.now_s())), 30)
        holder["t_inject"] = svc.now_s()
        try:
            while not ctx.plant.done.is_set():
                frame = svc.tracks.frame
                lat, lon = frame.to_geodetic(600.0, 2500.0)      # far off the own ship's track
                future = {"id": "spoof-f", "stamp_unix_s": 1e12, "lat_deg": lat, "lon_deg": lon,
                          "course_deg": 270.0, "speed_mps": 1.0, "mmsi": TARGET_MMSI}
                now = dict(future, id="spoof-n", stamp_unix_s=time.time())
                pub.put(json.dumps([future, now]))
                await asyncio.sleep(0.2 / 25.0 * 5)   # ~5 Hz of plant time at 25x
        finally:
            pub.undeclare()

    try:
        run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, zenoh_listen=[ep], during=during)
    finally:
        if "session" in holder:
            holder["session"].close()
    st = run.service.tracks.stats
    assert st["future_stamp"] > 10 and st["disagreements"] >= 1
    t0 = holder["t_inject"]
    # the AIS track is in every decision while the target is within range (the run ends beyond it)
    assert _missing_cycles(run, t0) == 0, _missing_cycles(run, t0)
    srcs = {t["source"] for d in run.decisions if d["t_s"] >= t0 for t in d["targets"] if t["id"] == TARGET_ID}
    assert "zenoh" not in srcs
    assert_safe_and_completed(run)
    print(f"finding 2: min separation {run.min_separation_m:.1f} m (radius 50 m), future_stamp="
          f"{st['future_stamp']} disagreements={st['disagreements']}, target missing in 0 of "
          f"{sum(1 for d in run.decisions if d['t_s'] >= t0)} cycles")


async def test_finding3_flood_of_far_zenoh_tracks_never_evicts_the_threat(tmp_path):
    """Finding 3: unique far-away Zenoh tracks at ~2,400/s (wall) evicted real targets from the table.
    Now far ones are not admitted (tracks.max_range_m), in-range ones farther than the target fill a
    small table (cap 64 here) without evicting it, new identities are rate-limited - all counted."""
    from protocols.zenoh_cfg import free_tcp_port

    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    holder: dict = {"sent": 0}

    async def during(ctx):
        svc = ctx.svc
        holder["session"] = await open_zenoh_peer(ep)
        pub = holder["session"].declare_publisher("usv/e2e/colav/tracks_in")
        assert await wait_until(lambda: svc.tracks.frame is not None and
                                any(v.target_id == TARGET_ID for v in svc.tracks.tracks(svc.now_s())), 30)
        holder["t_inject"] = svc.now_s()
        i = 0
        try:
            while not ctx.plant.done.is_set():
                batch = []
                for _ in range(100):
                    r = 20_000.0 if i % 4 else 4_000.0          # 3/4 far away, 1/4 in range but far
                    b = (i * 0.618) % (2 * math.pi)
                    batch.append({"id": f"flood-{i}", "stamp_unix_s": time.time(), "north_m": r * math.cos(b),
                                  "east_m": r * math.sin(b), "vn_mps": 0.0, "ve_mps": 0.0})
                    i += 1
                pub.put(json.dumps(batch))
                holder["sent"] += len(batch)
                await asyncio.sleep(1 / 24)                   # ~2,400 tracks per wall second
        finally:
            pub.undeclare()

    try:
        run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, zenoh_listen=[ep], during=during,
                                    extra={"tracks": {"max_tracks": 64}})
    finally:
        if "session" in holder:
            holder["session"].close()
    st = run.service.tracks.stats
    assert st["out_of_range"] > 1000, st
    assert len(run.service.tracks) <= 64
    assert _missing_cycles(run, holder["t_inject"]) == 0
    assert_safe_and_completed(run)
    print(f"finding 3: min separation {run.min_separation_m:.1f} m (radius 50 m), sent {holder['sent']}, "
          f"out_of_range={st['out_of_range']} new_rate_limited={st['new_rate_limited']} "
          f"table_full={st['table_full']} evicted={st['evicted']}")


async def test_one_forged_stopped_report_mid_encounter_is_no_release(tmp_path):
    """Session 21: one !AIVDM in the target's name, at her position but "SOG 0", mid-avoidance.  Rule
    3(i)'s release of a vessel that stops (session 20) would have made her "not under way" at once, the
    latched head-on encounter forgotten; now her stop must be confirmed - by a later report of hers
    that says so too, or by ``memory.STOP_CONFIRM_S`` of reports that do - and her next genuine report
    (class A under way: <= 10 s) says she is under way.  The forged report did reach the track (her
    speed read 0 for a while)."""

    seen: dict = {}

    async def during(ctx):
        svc = ctx.svc
        assert await wait_until(lambda: any(m == ROVER_GUIDED for _, m in ctx.modes), 30)
        assert await wait_until(lambda: any(t.target_id == TARGET_ID for t in svc.memory.targets), 10)

        def fresh():        # soon after one of her genuine reports (not within the 0.5 s rate limit
            # per identity and source): the forged one stands until her next, ~10 s later
            views = [v for v in svc.tracks.tracks(svc.now_s()) if v.target_id == TARGET_ID]
            return views if views and 1.0 < views[0].age_s < 3.0 else None

        assert await wait_until(fresh, 15)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            (v,) = fresh() or [v for v in svc.tracks.tracks(svc.now_s()) if v.target_id == TARGET_ID]
            seen["t_inject"] = svc.now_s()
            sock.sendto(_vdo(TARGET_MMSI, v.lat_deg, v.lon_deg, 0.0, math.degrees(v.course_rad) % 360.0, "VDM"),
                        ("127.0.0.1", ctx.nmea_port))
        finally:
            sock.close()

    # NMEA alone: with the autopilot's AIS_VESSEL too, a disagreeing report is a second view of her
    # (``<id>:nmea``, tracktable.views), not a change of her track - here it is her track's latest report
    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during, mavlink_ais=False)
    t0 = seen["t_inject"]
    after = [d for d in run.decisions if d["t_s"] > t0]
    stopped = [d["t_s"] for d in after if any(t["id"] == TARGET_ID and t["speed_mps"] < 0.25 for t in d["targets"])]
    assert stopped and max(stopped) - min(stopped) < 15.0, stopped[:3]   # read, then overwritten (class A: 10 s)
    classes = {m["encounter"] for d in after for m in (d.get("memory") or {}).get("targets", ())
               if m["id"] == TARGET_ID}
    assert "not_under_way" not in classes and "head_on" in classes, classes
    assert_safe_and_completed(run)
    print(f"forged stop: read for {max(stopped) - min(stopped):.1f} s, classes {sorted(classes)}, "
          f"min separation {run.min_separation_m:.1f} m (radius 50 m)")


async def test_finding5_track_silent_mid_encounter_is_not_clear(tmp_path):
    """Finding 5: the target's AIS stops mid-avoidance.  It used to be dead-reckoned for max_age_s,
    dropped, and the encounter called clear before the closest approach.  Now it is held as lost
    (its region growing), the GCS is told once, and the service resumes only once it is past."""
    seen: dict = {}

    async def during(ctx):
        texts = seen["texts"] = []
        send = ctx.svc.link.send_statustext

        def record(text, severity=6):
            texts.append((severity, text))
            return send(text, severity)

        ctx.svc.link.send_statustext = record          # what the GCS is told, as sent on the link
        assert await wait_until(lambda: any(m == ROVER_GUIDED for _, m in ctx.modes), 30)
        plant = ctx.plant.plant
        orig = plant.ais_due
        plant.ais_due = lambda *a, **k: [r for r in orig(*a, **k) if r.mmsi != TARGET_MMSI]
        seen["t_silent"] = ctx.plant.t_s

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during,
                                extra={"tracks": {"max_age_s": 20.0}})
    svc = run.service
    st = svc.tracks.stats
    assert st["lost"] == 1 and st["lost_released"] == 1, (st, seen["texts"])
    lost_texts = [t for _, t in seen["texts"] if "track lost" in t]
    assert lost_texts == ["COLAV: track lost MMSI 257100001, holding"], seen["texts"]
    lost_decisions = [d for d in run.decisions if any(t["id"] == TARGET_ID and t.get("lost") for t in d["targets"])]
    assert lost_decisions, "the silent target was never held as lost"
    assert max(t["uncertainty_m"] for d in lost_decisions for t in d["targets"] if t["id"] == TARGET_ID) > 10.0
    # no resume while the lost target was still closing
    resumed = [d["t_s"] for d in run.decisions if d["state"] == "resuming"]
    assert resumed
    closing_lost = [d["t_s"] for d in lost_decisions
                    if any(a["id"] == TARGET_ID and a["tcpa_s"] is not None and a["tcpa_s"] > 0
                           for a in d["decision"]["assessments"])]
    assert not closing_lost or min(resumed) > max(closing_lost)
    assert_safe_and_completed(run)
    print(f"finding 5: min separation {run.min_separation_m:.1f} m (radius 50 m), lost for "
          f"{len(lost_decisions)} cycles, max uncertainty "
          f"{max(t['uncertainty_m'] for d in lost_decisions for t in d['targets'] if t['id'] == TARGET_ID):.0f} m")


async def test_finding6_implausible_mavlink_input_mid_avoidance(tmp_path):
    """Finding 6: forged frames in the autopilot's name (sysid 1, compid 1) on the link, mid-avoidance:
    an AIS_VESSEL at 600 m/s, SYSTEM_TIME time_boot_ms = 4e9 (+46 days), an ATTITUDE stamped like the
    first frame after a reboot (it stood the service down before session 7), PARAM_VALUE WP_SPEED = 0.5
    unrequested (from the autopilot's component and from another one), own-ship GLOBAL_POSITION_INT
    teleported 11,771 km and at 463 m/s.  Each is rejected and counted by reason; no decision uses it."""
    from protocols.mavlink.codec import MavCodec

    seen: dict = {}

    async def during(ctx):
        svc = ctx.svc
        assert await wait_until(lambda: any(m == ROVER_GUIDED for _, m in ctx.modes), 30)
        ap = MavCodec(1, 1)
        other = MavCodec(1, 2)
        fix = svc.ownship.fix
        lat7, lon7 = int(fix.lat_deg * 1e7), int(fix.lon_deg * 1e7)

        def boot_ms() -> int:        # stamped with the autopilot's current time (the plant runs 25x)
            return int(svc.clock.boot_s * 1000)

        frames = [
            lambda: ap.encode(ap.mav.ais_vessel_encode(244999999, lat7 + 3000, lon7, 18000, 18000, 60000, 0, 0, 70,
                                               20, 10, 4, 4, b"FAST", b"FAST ONE", 0, 2 | 4 | 64)),
            lambda: ap.encode(ap.mav.system_time_encode(int(time.time() * 1e6), 4_000_000_000)),
            # stamped 1 s after boot, like the first frame after a reboot (one frame: not a reboot)
            lambda: ap.encode(ap.mav.attitude_encode(1_000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
            lambda: ap.encode(ap.mav.param_value_encode(b"WP_SPEED", 0.5, 4, 1000, 0)),
            lambda: other.encode(other.mav.param_value_encode(b"WP_SPEED", 0.5, 4, 1000, 0)),
            # 11,771 km away (59.9 N -> 46 S); 46 m from its DR position (463 m/s over 0.1 s); 300 m/s
            lambda: ap.encode(ap.mav.global_position_int_encode(boot_ms(), int(-46.0e7), lon7, 0, 0, 500, 0, 0, 0)),
            lambda: ap.encode(ap.mav.global_position_int_encode(
                boot_ms(), int((svc.ownship.fix.lat_deg + 46.3 / 111_320) * 1e7), int(svc.ownship.fix.lon_deg * 1e7),
                0, 0, int(svc.ownship.fix.v_north_mps * 100), int(svc.ownship.fix.v_east_mps * 100), 0, 0)),
            lambda: ap.encode(ap.mav.global_position_int_encode(boot_ms(), lat7, lon7, 0, 0, 30000, 0, 0, 0)),
        ]
        for f in frames:
            ctx.tap.inject(f())
            await asyncio.sleep(0.02)
        seen["t_inject"] = svc.now_s()
        assert await wait_until(lambda: svc.ownship.stats.rejected_speed >= 1, 5)

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, tap=True, during=during)
    svc = run.service
    from service.plausibility import rejections, status_counters

    rej = rejections(svc)
    assert rej.get("tracks.implausible_speed", 0) >= 1, rej
    assert rej.get("clock.jump", 0) >= 1, rej
    assert rej.get("clock.reboot_unconfirmed", 0) == 1, rej
    # the unrequested one from the autopilot's component, and the one from component 2 (dropped at the
    # link: nothing but the pinned autopilot component speaks for parameters, issue 10 build 4)
    assert rej.get("mavlink.param_value", 0) >= 1 and rej.get("mavlink.foreign_component", 0) >= 1, rej
    assert rej.get("own_ship.innovation", 0) >= 1 and rej.get("own_ship.speed", 0) >= 1, rej
    assert svc.link.wp_speed_mps != 0.5
    assert svc.stats.reboots == 0, svc.clock.stats      # the clock was not moved
    assert not any(t["id"] == "mmsi:244999999" for d in run.decisions for t in d["targets"])
    # no decision used a forged own-ship state (the own ship never jumped in the records)
    own = [(d["t_s"], d["own"]["north_m"], d["own"]["east_m"]) for d in run.decisions]
    implied = max(math.hypot(b[1] - a[1], b[2] - a[2]) / max(b[0] - a[0], 0.2) for a, b in zip(own, own[1:]))
    assert implied < 10.0, implied                  # the boat sails at 5 m/s
    assert max(d["decision"]["speed_mps"] for d in run.decisions if d["commanded"]) > 0.5
    assert status_counters(svc)["rejected_total"] >= 5
    saved = json.loads((tmp_path / "rejections.json").read_text())["rejections"]
    assert saved["clock.jump"] >= 1
    from service.report import format_table, load_run, summarise   # the run report shows them

    table = format_table(summarise(load_run(tmp_path)))
    assert "clock.jump: " in table and "own_ship.speed: 1" in table
    assert_safe_and_completed(run)
    print(f"finding 6: min separation {run.min_separation_m:.1f} m (radius 50 m), rejections {rej}, "
          f"clock {svc.clock.stats}")


async def test_finding8_national_feed_density_every_near_vessel_reaches_decide(tmp_path):
    """Finding 8: a national AIS feed (2,000 MMSIs, ~150 reports/s of autopilot time) with the own ship
    in a busy strait.  Far vessels are not admitted; every vessel within tracks.max_range_m reaches
    decide() in every cycle; vessels at anchor / moored (reporting SOG noise) are stationary obstacles;
    the head-on ship is never missing; the mission completes."""
    import numpy as np

    rng = np.random.default_rng(8)
    n_near, n_far = 150, 1850
    holder: dict = {}

    async def during(ctx):
        svc = ctx.svc
        assert await wait_until(lambda: svc.tracks.frame is not None, 30)
        frame = svc.tracks.frame
        # near: 800-4,500 m off the own ship's track line, within 5 km; far: 6-150 km
        side = rng.choice([-1.0, 1.0], n_near)
        east = np.concatenate([side * rng.uniform(800.0, 3000.0, n_near), rng.uniform(-1, 1, n_far)])
        north = np.concatenate([rng.uniform(-3000.0, 3500.0, n_near), np.zeros(n_far)])
        far_r, far_b = rng.uniform(6000.0, 150_000.0, n_far), rng.uniform(0, 2 * math.pi, n_far)
        north[n_near:], east[n_near:] = far_r * np.cos(far_b), far_r * np.sin(far_b)
        keep = np.hypot(north[:n_near], east[:n_near]) < 4800.0
        holder["near_ids"] = {f"mmsi:{230_000_000 + i}" for i in range(n_near) if keep[i]}
        lines = []
        for i in range(n_near + n_far):
            status = (1, 5, 0)[i % 3] if i < n_near else 0          # at anchor, moored (SOG noise), underway
            sog = (0.4, 5.0, 0.0)[i % 3] if i < n_near else 8.0    # (near "underway" ones: drifting at 0)
            lat, lon = frame.to_geodetic(float(north[i]), float(east[i]))
            lines.append(pyais.encode_dict({"type": 1, "mmsi": 230_000_000 + i, "lat": lat, "lon": lon,
                                            "speed": sog, "course": 90.0, "heading": 90, "status": status},
                                           talker_id="AI", sentence_type="VDM")[0])
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        holder["t_start"] = svc.now_s()
        sent = 0
        try:
            # 150 reports per second of autopilot time, 10 lines per datagram: every vessel every ~13 s
            while not ctx.plant.done.is_set():
                t = svc.now_s()
                due = int((t - holder["t_start"]) * 150.0) - sent
                for _ in range(max(0, min(due, 300)) // 10):
                    chunk = [lines[(sent + k) % len(lines)] for k in range(10)]
                    sock.sendto(("\r\n".join(chunk) + "\r\n").encode(), ("127.0.0.1", ctx.nmea_port))
                    sent += 10
                await asyncio.sleep(0.01)
        finally:
            sock.close()
        holder["sent"] = sent

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during, speedup=10.0)
    st = run.service.tracks.stats
    t_full = holder["t_start"] + 15.0          # every vessel has reported once by then
    late = [d for d in run.decisions if d["t_s"] > t_full]
    assert late
    worst = min(len(holder["near_ids"] & {t["id"] for t in d["targets"]}) / len(holder["near_ids"]) for d in late)
    assert worst == 1.0, worst
    assert _missing_cycles(run, t_full) == 0
    assert st["out_of_range"] > 1000 and st["table_full"] == 0 and st["evicted"] == 0
    moving_near = {t["id"] for d in late for t in d["targets"] if t["id"] in holder["near_ids"] and t["speed_mps"] > 0}
    assert not moving_near, sorted(moving_near)[:5]     # at anchor / moored / stopped: stationary
    anchored = [t for t in late[-1]["targets"] if t["id"] in holder["near_ids"] and t["uncertainty_m"] >= 50.0]
    assert len(anchored) >= len(holder["near_ids"]) // 3 - 5
    assert_safe_and_completed(run)
    n_targets = [len(d["targets"]) for d in late]
    ms = sorted(d["decision"]["compute_ms"] for d in late)
    print(f"finding 8: min separation {run.min_separation_m:.1f} m (radius 50 m), {holder['sent']} reports, "
          f"{len(holder['near_ids'])} near vessels all in every decision (targets {min(n_targets)}-{max(n_targets)}), "
          f"out_of_range={st['out_of_range']}, decide() median {ms[len(ms) // 2]:.1f} ms p99 {ms[int(0.99 * (len(ms) - 1))]:.1f} ms")


async def test_finding4_one_spoofed_manual_heartbeat_mid_avoidance(tmp_path):
    """Finding 4: one HEARTBEAT forged in the autopilot's name (sysid 1, compid 1, MANUAL) mid-avoidance,
    then - a harder case - a burst of them.  The real heartbeats go on saying GUIDED: the service keeps
    the helm (never stands down), the plant never leaves GUIDED until the hand-back to AUTO."""
    from protocols.mavlink import mav
    from protocols.mavlink.codec import MavCodec

    seen: dict = {}

    def forged(codec) -> bytes:
        return codec.encode(codec.mav.heartbeat_encode(
            mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED, 0, mav.MAV_STATE_ACTIVE))

    async def during(ctx):
        svc = ctx.svc
        assert await wait_until(lambda: svc.guidance.state.value == "avoid", 30)
        ap = MavCodec(1, 1)
        ctx.tap.inject(forged(ap))
        seen["t_inject"] = svc.now_s()
        assert await wait_until(lambda: svc.modewatch.stats.contradicted >= 1, 5)
        await asyncio.sleep(0.2)
        for _ in range(5):                     # five more within 0.1 s of autopilot time
            ctx.tap.inject(forged(ap))
        assert await wait_until(lambda: svc.modewatch.stats.contradicted >= 2, 5)

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, tap=True, during=during)
    svc = run.service
    assert svc.guidance.stats.overrides == 0, svc.guidance.reason
    assert svc.modewatch.stats.contradicted >= 2
    guided = [m for _, m in run.modes]
    assert 0 not in guided, run.modes                       # the plant was never in MANUAL
    assert not any(d["state"] == "override" for d in run.decisions)
    # it kept commanding after the forged frame, and handed back only once clear
    after = [d for d in run.decisions if d["t_s"] > seen["t_inject"]]
    assert any(d["commanded"] for d in after) and any(d["state"] == "resuming" for d in after)
    assert_safe_and_completed(run)
    print(f"finding 4: min separation {run.min_separation_m:.1f} m (radius 50 m), forged heartbeats "
          f"contradicted {svc.modewatch.stats.contradicted}, overrides 0, modes {run.modes}")
