"""Routing between the plant's links and per-link stream rates (sans-I/O), as ArduPilot's
MAVLink_routing.cpp and GCS_MAVLINK stream code do them: a GCS on one link sees the companion
computer on another; one link's REQUEST_DATA_STREAM does not change another link's rates."""

from __future__ import annotations

import math

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant

GPI = mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
SVC, GCS = 0, 1


def _setup(mk_scenario):
    v = MavlinkVehicle(Plant(mk_scenario()), banner=False, links=(SVC, GCS))
    svc, gcs = MavCodec(1, 191), MavCodec(255, 190)
    return v, svc, gcs


def _hb(codec: MavCodec, mav_type: int) -> bytes:
    return codec.encode(codec.mav.heartbeat_encode(mav_type, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4))


def _got(v: MavlinkVehicle, link) -> list:
    return MavCodec(9, 9).feed(v.drain(link))


def test_companion_heartbeat_and_statustext_reach_the_gcs(mk_scenario):
    v, svc, gcs = _setup(mk_scenario)
    v.receive(_hb(svc, mav.MAV_TYPE_ONBOARD_CONTROLLER), "svc", link=SVC)
    assert _got(v, GCS) == []                    # the GCS link is not active yet: nothing to route to
    v.receive(_hb(gcs, mav.MAV_TYPE_GCS), "gcs", link=GCS)
    to_svc = _got(v, SVC)
    assert [(m.get_type(), m.get_srcSystem(), m.get_srcComponent()) for m in to_svc] == [("HEARTBEAT", 255, 190)]
    v.receive(_hb(svc, mav.MAV_TYPE_ONBOARD_CONTROLLER), "svc", link=SVC)
    v.receive(svc.encode(svc.mav.statustext_encode(mav.MAV_SEVERITY_WARNING, b"COLAV: test")), "svc", link=SVC)
    to_gcs = _got(v, GCS)
    assert [(m.get_type(), m.get_srcComponent()) for m in to_gcs] == [("HEARTBEAT", 191), ("STATUSTEXT", 191)]
    assert to_gcs[1].text == "COLAV: test"
    assert _got(v, SVC) == []                    # never back on the incoming link
    assert v.stats.forwarded == 3


def test_targeted_messages_go_where_their_target_was_heard(mk_scenario):
    v, svc, gcs = _setup(mk_scenario)
    v.receive(_hb(svc, mav.MAV_TYPE_ONBOARD_CONTROLLER), "svc", link=SVC)
    v.receive(_hb(gcs, mav.MAV_TYPE_GCS), "gcs", link=GCS)
    v.drain(SVC), v.drain(GCS)
    # a command for the companion: routed to its link, not acted on by the autopilot
    v.receive(gcs.encode(gcs.mav.command_long_encode(1, 191, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                     1, 0, 0, 0, 0, 0, 0)), "gcs", link=GCS)
    assert [m.get_type() for m in _got(v, SVC)] == ["COMMAND_LONG"]
    assert not v.plant.autopilot.armed and _got(v, GCS) == []
    # a command for the autopilot: acted on, acked on the asking link only
    v.receive(gcs.encode(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                     1, 0, 0, 0, 0, 0, 0)), "gcs", link=GCS)
    assert v.plant.autopilot.armed
    assert [m.get_type() for m in _got(v, GCS)] == ["COMMAND_ACK", "HEARTBEAT"]
    assert [m.get_type() for m in _got(v, SVC)] == []
    # the autopilot's broadcasts (STATUSTEXT) go to every link
    v.send_statustext(mav.MAV_SEVERITY_INFO, "hello")
    assert [m.text for m in _got(v, SVC)] == [m.text for m in _got(v, GCS)] == ["hello"]


def test_request_data_stream_changes_only_its_own_link(mk_scenario):
    v, svc, gcs = _setup(mk_scenario)
    v.receive(_hb(gcs, mav.MAV_TYPE_GCS), "gcs", link=GCS)
    # MAVProxy's default: every stream at 4 Hz
    v.receive(gcs.encode(gcs.mav.request_data_stream_encode(1, 1, mav.MAV_DATA_STREAM_ALL, 4, 1)), "gcs", link=GCS)
    assert v.streams(GCS).intervals_s[GPI] == 0.25
    assert v.streams(SVC).intervals_s[GPI] == 0.2
    v.drain(SVC), v.drain(GCS)
    counts = {SVC: [], GCS: []}
    for _ in range(200):                     # 10 s of plant time in 0.05 s steps
        v.plant.step(v.plant.step_s)
        v.update()
        for link in counts:
            counts[link] += [m.time_boot_ms for m in _got(v, link) if m.get_type() == "GLOBAL_POSITION_INT"]
    assert len(counts[SVC]) == 50 and len(counts[GCS]) == 40
    gaps = {b - a for a, b in zip(counts[SVC], counts[SVC][1:])}
    assert gaps == {200}                     # every 0.2 s, none skipped


def test_each_link_has_its_own_sequence_numbers(mk_scenario):
    v, svc, gcs = _setup(mk_scenario)
    v.receive(gcs.encode(gcs.mav.request_data_stream_encode(1, 1, mav.MAV_DATA_STREAM_ALL, 1, 1)), "gcs", link=GCS)
    for _ in range(40):
        v.plant.step(v.plant.step_s)
        v.update()
    for link in (SVC, GCS):
        seqs = [m.get_seq() for m in _got(v, link)]
        assert len(seqs) > 5
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))


def test_a_single_link_caller_needs_no_link(mk_scenario, mk_target):
    """The in-process contract (campaign/ drives the plant without sockets): receive(data, peer),
    update(), drain_frames(), push_ais(plant.ais_due(t)), register_param(); _nmea_lines_of."""
    from sim.runner import _nmea_lines_of

    plant = Plant(mk_scenario(targets=[mk_target()]))
    v = MavlinkVehicle(plant)
    v.register_param("SIM_TEST", lambda: 4.5)
    gcs = MavCodec(255, 190)
    v.receive(gcs.encode(gcs.mav.command_long_encode(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                     mav.MAVLINK_MSG_ID_AIS_VESSEL, 1e6, 0, 0, 0, 0, 0)), "peer")
    v.receive(gcs.encode(gcs.mav.param_request_read_encode(1, 1, b"SIM_TEST", -1)), "peer")
    lines, frames = [], []
    for _ in range(600):                       # 30 s: a class A report comes every 2-10 s
        plant.step(plant.step_s)
        reports = plant.ais_due(plant.t_s)
        if reports:
            lines += [ln for r in reports for ln in _nmea_lines_of(r)]
            v.push_ais(reports)
        v.update()
        frames += v.drain_frames()
    msgs = MavCodec(9, 9).feed(b"".join(frames))
    types = {m.get_type() for m in msgs}
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "COMMAND_ACK", "PARAM_VALUE", "AIS_VESSEL"} <= types, types
    assert next(m for m in msgs if m.get_type() == "PARAM_VALUE").param_value == 4.5
    assert lines and all(ln.startswith("!AIVDM") for ln in lines)


def _due_reference(st, now):
    """``LinkStreams.due`` as it was written before it was tightened (the reference)."""
    if now + 1e-9 < st._earliest_due:
        return []
    out, earliest = [], math.inf
    for mid, interval in st.intervals_s.items():
        if interval <= 0.0:
            continue
        due = st._next_due.get(mid, now)
        if now + 1e-9 >= due:
            out.append(mid)
            due += interval
            if due <= now:
                due = now + interval
        st._next_due[mid] = due
        earliest = min(earliest, due)
    st._earliest_due = earliest
    return out


def test_stream_schedule_is_the_reference_schedule():
    """Random rates, rate changes, steps (regular, jittered, big jumps, repeats) and a NaN clock: the
    same ids, next-due times and earliest time as the reference."""
    import random

    from sim.mav_routing import LinkStreams

    rng = random.Random(5)
    for trial in range(40):
        a, b = LinkStreams(), LinkStreams()
        now = rng.uniform(0.0, 100.0)
        for k in range(400):
            if rng.random() < 0.03:
                mid = rng.choice(list(a.intervals_s) + [999])
                iv = rng.choice([0.0, 0.05, 0.1, 0.2, 1.0 / 3.0, 1.0, 5.0, -1.0])
                a.set_interval(mid, iv)
                b.set_interval(mid, iv)
            r = rng.random()
            now = now + (0.05 if r < 0.6 else rng.uniform(0.0, 0.3) if r < 0.9 else 0.0 if r < 0.95
                         else rng.uniform(1.0, 20.0))
            t = math.nan if (trial == 0 and k == 200) else now
            assert a.due(t) == _due_reference(b, t)
            assert a._next_due == b._next_due or (math.isnan(t) and repr(a._next_due) == repr(b._next_due))
            assert a._earliest_due == b._earliest_due
