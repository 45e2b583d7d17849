"""Fuzz-and-fault suite, closed loop (issue 10, goals): the plant sails the own ship alone on its
mission while every port is fed input that must be rejected - a vessel on a collision course in
NMEA lines with damaged checksums and in junk, the same vessel on Zenoh tracks_in with a stamp in
the future, far-away and malformed Zenoh payloads and a flood beyond the rate limit, MAVLink junk,
spoofed system ids and an AIS_VESSEL of it at an implausible speed.  0 setpoints, 0 engagements, the
mission completes in AUTO, the counters equal what went in.  A control run with the same vessel in
valid NMEA lines shows that this traffic, believed, makes the service avoid.  The in-process half
with the large volumes is tests/service/test_fuzz_ingest.py."""

from __future__ import annotations

import asyncio
import json
import math
import socket
import time
from types import SimpleNamespace

import numpy as np
import pytest

from e2e_harness import ROVER_GUIDED, open_zenoh_peer, run_closed_loop, wait_until

pytestmark = pytest.mark.e2e

SPEEDUP = 10.0   # a burst every 2 s of plant time is 200 ms of wall: room for it on a loaded machine


def _scenario():
    from sim.scenario import parse_scenario

    return parse_scenario({
        "scenario": {"name": "alone", "description": "own ship alone; the traffic is injected", "duration_s": 150.0,
                     "safety_radius_m": 50.0, "origin_lat_deg": 59.9, "origin_lon_deg": 10.7},
        "own_ship": {"north_m": 0.0, "east_m": 0.0, "course_deg": 0.0, "speed_mps": 5.0, "cruise_speed_mps": 5.0,
                     "mode": "AUTO", "waypoints": [{"north_m": 700.0, "east_m": 0.0}]},
    })


def _damage(line: str, rng: np.random.Generator) -> str:
    k = line.rfind("*")
    return line[:k + 1] + f"{(int(line[k + 1:k + 3], 16) + int(rng.integers(1, 256))) % 256:02X}" + line[k + 3:]


class Traffic:
    """The phantom: head-on, 500 m ahead of the own ship when the blast starts, at 5 m/s."""

    def __init__(self, frame, t0_s: float, own_north_m: float) -> None:
        self.frame, self.t0, self.n0 = frame, t0_s, own_north_m + 500.0
        self.state = SimpleNamespace(mmsi=257800001, ais_class="A", nav_status=0, turn_rate_rps=0.0,
                                     course_rad=math.pi, heading_rad=math.pi, speed_mps=5.0, north_m=self.n0,
                                     east_m=0.0)

    def at(self, t_s: float) -> SimpleNamespace:
        self.state.north_m = self.n0 - 5.0 * (t_s - self.t0)
        return self.state

    def nmea(self, t_s: float) -> list[str]:
        from sim.ais_encode import position_sentences

        return position_sentences(self.at(t_s), self.frame, t_s)


async def _blast(ctx, *, valid: bool, seed: int, counts: dict, zenoh_ep: str | None) -> None:
    """Until 110 s of plant time: every 2 s a burst on each port (bounded by plant time and wall);
    the volumes are reached with 30 bursts, so a slow start on a loaded machine still gets there."""
    from protocols.mavlink import mav
    from protocols.mavlink.codec import MavCodec

    rng = np.random.default_rng(seed)
    svc, plant = ctx.svc, ctx.plant
    assert await wait_until(lambda: svc.ownship.frame is not None and svc.link.alive, 20)
    traffic = Traffic(svc.ownship.frame, plant.t_s, plant.plant.own.north_m)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    session = pub = None
    ap, spoof = MavCodec(1, 1), {}
    t_next = plant.t_s
    deadline = asyncio.get_running_loop().time() + 60.0
    try:
        if zenoh_ep is not None:
            import zenoh

            session = await open_zenoh_peer(zenoh_ep)
            pub = session.declare_publisher("usv/e2e/colav/tracks_in", congestion_control=zenoh.CongestionControl.BLOCK)
        while plant.t_s < 110.0 and asyncio.get_running_loop().time() < deadline:
            if plant.t_s < t_next:
                await asyncio.sleep(0.005)
                continue
            t = plant.t_s
            t_next = t + 2.0
            st = traffic.at(t)
            # NMEA: the phantom's report (valid in the control run), then rejects: 360 lines, 20 a datagram
            lines = traffic.nmea(t) if valid else []
            while len(lines) < 360:
                r = rng.random()
                if r < 0.6:
                    lines.append(_damage(traffic.nmea(t)[0], rng))
                elif r < 0.8:
                    junk = rng.integers(33, 127, int(rng.integers(5, 80)), dtype=np.uint8).tobytes().decode()
                    lines.append("!AIVDM," + junk.replace("\\", "/"))
                else:
                    lines.append(traffic.nmea(t)[0].replace(",A,", ",Q,", 1))      # bad channel: malformed
            for k in range(0, len(lines), 20):
                sock.sendto(("\r\n".join(lines[k:k + 20]) + "\r\n").encode(), ("127.0.0.1", ctx.nmea_port))
                counts["datagrams"] += 1
                await asyncio.sleep(0)     # the service reads one datagram per loop turn (same loop here)
            counts["lines"] += len(lines)
            counts["nmea_rejects"] += len(lines) - (1 if valid else 0)
            if valid:
                continue       # the control run: only the phantom, believed
            # MAVLink, through the telemetry radio: junk, spoofed systems, the phantom at 40 m/s
            lat, lon = traffic.frame.to_geodetic(st.north_m, st.east_m)
            for _ in range(90):
                r = rng.random()
                if r < 0.3:
                    ctx.tap.inject(rng.integers(0, 256, int(rng.integers(1, 120)), dtype=np.uint8).tobytes())
                elif r < 0.7:
                    sysid = int(rng.integers(2, 250))
                    c = spoof.setdefault(sysid, MavCodec(sysid, 1))
                    ctx.tap.inject(c.encode(c.mav.heartbeat_encode(mav.MAV_TYPE_SURFACE_BOAT,
                                                                   mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 4)))
                    counts["spoofed"] += 1
                else:
                    ctx.tap.inject(ap.encode(ap.mav.ais_vessel_encode(
                        257800001, int(lat * 1e7), int(lon * 1e7), 18000, 18000, 4000, 0, 0, 70, 20, 10, 4, 4,
                        b"PHANTOM", b"PHANTOM", 0, 2 | 4 | 64)))
                    counts["ais_fast"] += 1
            # Zenoh: the phantom with a future stamp, far tracks, malformed payloads
            if pub is not None:
                batch = []
                for i in range(75):
                    r = rng.random()
                    n = counts["zenoh"] + i
                    if r < 0.4:
                        p = json.dumps({"id": f"ph{n}", "stamp_unix_s": 1e12, "mmsi": 257800001,
                                        "north_m": st.north_m, "east_m": st.east_m, "course_deg": 180.0,
                                        "speed_mps": 5.0}).encode()
                    elif r < 0.7:
                        p = json.dumps({"id": f"far{n}", "stamp_unix_s": time.time(), "north_m": 50_000.0,
                                        "east_m": 0.0, "course_deg": 0.0, "speed_mps": 3.0}).encode()
                    else:
                        p = bytes(rng.integers(0, 256, int(rng.integers(0, 200)), dtype=np.uint8))
                    batch.append(p)
                # off the event loop: a BLOCKing put must not stall the service (same loop in this test)
                await asyncio.to_thread(lambda b=batch: [pub.put(x) for x in b])
                counts["zenoh"] += len(batch)
            await asyncio.sleep(0)
    finally:
        sock.close()
        if pub is not None:
            pub.undeclare()
        if session is not None:
            session.close()


async def test_closed_loop_rejected_input_on_every_port_no_setpoint(tmp_path):
    from protocols.zenoh_cfg import free_tcp_port

    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    counts = dict.fromkeys(("datagrams", "lines", "nmea_rejects", "spoofed", "ais_fast", "zenoh"), 0)

    async def during(ctx):
        await _blast(ctx, valid=False, seed=11, counts=counts, zenoh_ep=ep)
        await wait_until(lambda: ctx.svc.publisher.stats.received_in >= counts["zenoh"], 10)

    run = await run_closed_loop(_scenario(), tmp_path, speedup=SPEEDUP, tap=True, zenoh_listen=[ep], during=during,
                                extra={"ais": {"mavlink_ais": True}})
    svc = run.service
    nmea = svc.nmea_stats()
    ps = svc.publisher.stats
    ts = svc.tracks.stats
    print(f"closed-loop fuzz: datagrams in {svc.stats.nmea_datagrams}, injected {counts}; nmea {dict((k, v) for k, v in nmea.items() if v)}; "
          f"zenoh {ps.as_dict()}; tracks {dict((k, v) for k, v in ts.items() if v)}")
    # volumes
    assert counts["lines"] >= 10_000 and counts["zenoh"] >= 2_000 and counts["spoofed"] + counts["ais_fast"] >= 1_200
    # nothing derived from it: no setpoint, no engagement, no GUIDED; the mission done in AUTO
    assert svc.stats.setpoints == 0 and svc.link.stats.setpoints_out == 0
    assert svc.guidance.stats.engagements == 0
    assert not any(m == ROVER_GUIDED for _, m in run.modes)
    assert run.summary["mission_complete"] and run.summary["final_mode"] == "AUTO"
    assert not any(d["commanded"] for d in run.decisions)
    assert not any(t["id"] in ("mmsi:257800001", "ext:ph0") for d in run.decisions for t in d["targets"])
    # the counters equal what went in (the sender yields after each datagram, so the service's socket
    # buffer never overflows): every datagram, its 20 lines, every line refused
    assert svc.stats.nmea_datagrams == counts["datagrams"]
    assert nmea["lines"] == counts["lines"] == 20 * counts["datagrams"]
    assert nmea["bad_checksum"] + nmea["malformed"] + nmea["missing_checksum"] == counts["nmea_rejects"]
    assert nmea["positions"] == 0 and ts["positions"] == 0
    assert ps.received_in == counts["zenoh"] and ps.accepted_in + ps.rejected_in == ps.received_in
    assert ps.rejected_by_reason.get("rate_limited", 0) > 0
    accepted_tracks = ps.accepted_tracks_in
    assert ts["future_stamp"] + ts["out_of_range"] == accepted_tracks and svc.stats.external_tracks == 0
    # MAVLink shares a stream with the plant's telemetry: junk with a frame start in it swallows the
    # frames after it (exact MAVLink counts: tests/service/test_fuzz_ingest.py)
    assert 0.6 * counts["ais_fast"] <= ts["implausible_speed"] <= counts["ais_fast"]
    assert svc.link.stats.foreign_messages >= 0.6 * counts["spoofed"]
    assert svc.link.stats.handler_errors == 0 and svc.stats.decide_errors == 0


async def test_control_the_same_phantom_believed_makes_the_service_avoid(tmp_path):
    """The positive control: the phantom's reports with good checksums (the rejects still around
    them) - the service takes the helm, so the test above could have seen setpoints."""
    counts = dict.fromkeys(("datagrams", "lines", "nmea_rejects", "spoofed", "ais_fast", "zenoh"), 0)

    async def during(ctx):
        await _blast(ctx, valid=True, seed=12, counts=counts, zenoh_ep=None)

    run = await run_closed_loop(_scenario(), tmp_path, speedup=SPEEDUP, during=during)
    svc = run.service
    assert svc.tracks.stats["positions"] >= 10
    assert svc.stats.setpoints > 0 and svc.guidance.stats.engagements >= 1
    assert any(m == ROVER_GUIDED for _, m in run.modes)
    assert svc.stats.nmea_datagrams == counts["datagrams"]
