"""The plant's telemetry packed from field values (``mav_telemetry.fields`` ->
``MavlinkVehicle.send_fields`` -> ``MavCodec.encode_fields``) puts the same bytes on the wire as
the message objects (``mav_telemetry.build`` -> ``send``): two vehicles on twin plants, every
telemetry stream at 20 Hz, through HOLD, AUTO, GUIDED (velocity, position, yaw rate) and RTL."""

from __future__ import annotations

import math

import numpy as np

from sim import mav_telemetry
from sim.mav_common import ID_AIS_VESSEL
from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant


def _objects(self, f, link=None):
    self.send(mav_telemetry._message(f), link)      # the message-object route


def _pair(mk_scenario, monkeypatch):
    from tests.sim.conftest import target

    sc = mk_scenario(mode="AUTO", armed=True, speed_mps=3.0,
                     targets=[target(), target("T2", 412000002, 300.0, 400.0, 270.0)])
    vs = []
    for _ in range(2):
        v = MavlinkVehicle(Plant(sc, rng=np.random.default_rng(3)), unix_epoch_s=1.8e9)
        st = v.streams()
        for mid in list(st.intervals_s) + sorted(mav_telemetry._SPECIAL):
            if mid != ID_AIS_VESSEL:
                st.set_interval(mid, 0.05)
        vs.append(v)
    return vs


def test_fields_route_puts_the_message_route_bytes_on_the_wire(mk_scenario, monkeypatch):
    a, b = _pair(mk_scenario, monkeypatch)
    b.send_fields = _objects.__get__(b)
    frames = 0
    for k in range(1200):
        for v in (a, b):
            v.plant.step(v.plant.step_s)
            ap, t = v.plant.autopilot, v.now_s
            if k == 200:
                ap.set_mode("GUIDED")
                ap.guided_velocity(1.0, 4.0, t)
            elif k == 400:
                ap.guided_position(300.0, -200.0, t)
            elif k == 600:
                ap.guided_yaw_rate(-0.1, 2.0, t)
            elif k == 800:
                ap.set_mode("RTL")
            elif k == 1000:
                ap.set_mode("HOLD")
            v.update()
        fa, fb = a.drain_frames(), b.drain_frames()
        assert fa == fb, k
        frames += len(fa)
    assert frames > 10000
    assert a.stats == b.stats and a.codec_stats == b.codec_stats


def test_a_value_it_cannot_pack_is_counted_as_before(mk_scenario, monkeypatch):
    a, b = _pair(mk_scenario, monkeypatch)
    b.send_fields = _objects.__get__(b)
    for v in (a, b):
        v.drain_frames()                                 # (the banner)
        v.send_fields((mav_telemetry.mav.MAVLink_attitude_message, (-1, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)))
        v.send_fields(None)
    assert a.drain_frames() == b.drain_frames() == []
    assert a.stats.handler_errors == b.stats.handler_errors == 1
