"""Fuzz the sans-I/O MAVLink vehicle (no sockets, so it is fast): every message type of the dialect,
addressed to us, with random and extreme field values (NaN, inf, huge ints, bad enums, bad lat/lon),
interleaved with byte-level corruption.  Nothing a peer sends may raise, stop the plant or leave a
handler error; the vehicle must keep answering afterwards."""

from __future__ import annotations

import math
import random

from protocols.mavlink import mav
from protocols.mavlink.codec import MavCodec
from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant

_INT_RANGES = {
    "int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
    "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
_FLOATS = [float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e38, -1e38, 1e-38, 1.0, -1.0, 3527.0,
           21196.0, 301.0, 15.0, 10.0]


def _value(rng: random.Random, ftype: str, n: int):
    if ftype == "char":
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(0, n or 1)))
    if ftype in ("float", "double"):
        one = (lambda: rng.choice(_FLOATS)) if rng.random() < 0.5 else (lambda: rng.uniform(-1e6, 1e6))
    else:
        lo, hi = _INT_RANGES[ftype]
        one = (lambda: rng.choice((lo, hi, 0, 1))) if rng.random() < 0.3 else (lambda: rng.randint(lo, hi))
    if n:
        return [one() for _ in range(n)]
    return one()


def _random_message(rng: random.Random, cls):
    args = []
    for i, (name, ftype) in enumerate(zip(cls.fieldnames, cls.fieldtypes)):
        n = cls.array_lengths[cls.orders[i]]
        if name == "target_system":
            args.append(rng.choice((1, 1, 1, 0, 2)))
        elif name == "target_component":
            args.append(rng.choice((1, 1, 0, 190)))
        elif name == "command" and ftype == "uint16_t":
            args.append(rng.choice(list(mav.enums["MAV_CMD"].keys()) + [0, 65535]))
        else:
            args.append(_value(rng, ftype, n))
    return cls(*args)


def _new_vehicle(mk_scenario, mk_target):
    sc = mk_scenario(targets=[mk_target()], mode="GUIDED", armed=True)
    plant = Plant(sc)
    return plant, MavlinkVehicle(plant)


def test_every_message_type_with_wild_fields_is_survived(mk_scenario, mk_target):
    rng = random.Random(20261214)
    plant, veh = _new_vehicle(mk_scenario, mk_target)
    tx = MavCodec(255, 190)
    # SETUP_SIGNING with a random key would turn signing on, as in ArduPilot, and every later unsigned
    # frame would be dropped before its handler (tests/sim/test_sim_mavlink_signing.py covers it)
    classes = sorted((c for c in mav.mavlink_map.values() if c.id != mav.MAVLINK_MSG_ID_SETUP_SIGNING),
                     key=lambda c: c.id)
    sent = 0
    for rnd in range(4):
        for cls in classes:
            try:
                msg = _random_message(rng, cls)
                frame = tx.encode(msg)
            except Exception:
                continue      # the encoder itself refuses some values (struct range): not our input
            if rng.random() < 0.1:   # corrupt a byte now and then
                b = bytearray(frame)
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
                frame = bytes(b)
            veh.receive(frame, f"peer{rnd % 2}")
            sent += 1
            if sent % 25 == 0:
                plant.step(plant.step_s)
                veh.update()
                veh.drain()
    assert sent > 600
    assert veh.stats.handler_errors == 0, veh.stats
    assert veh.stats.messages_in > 500
    # still alive and answering
    t0 = plant.t_s
    for _ in range(40):
        plant.step(plant.step_s)
        veh.update()
    assert plant.t_s > t0 and math.isfinite(plant.own.north_m) and math.isfinite(plant.own.east_m)
    veh.drain()
    veh.receive(tx.encode(tx.mav.command_long_encode(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                     mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)), "x")
    out = MavCodec(9, 9).feed(veh.drain())
    assert any(m.get_type() == "COMMAND_ACK" and m.result == mav.MAV_RESULT_ACCEPTED for m in out)
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in out)


def test_random_byte_streams_only_count(mk_scenario, mk_target):
    rng = random.Random(99)
    plant, veh = _new_vehicle(mk_scenario, mk_target)
    for i in range(300):
        veh.receive(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 600))), f"p{i % 3}")
    cs = veh.codec_stats
    assert cs["bytes_in"] > 50_000 and cs["bad_data"] > 0
    assert veh.stats.handler_errors == 0
    plant.step(1.0)
    veh.update()
    assert MavCodec(9, 9).feed(veh.drain())       # telemetry still comes out


def test_guided_targets_with_random_masks_and_values(mk_scenario, mk_target):
    rng = random.Random(7)
    plant, veh = _new_vehicle(mk_scenario, mk_target)
    tx = MavCodec(255, 190)
    kinds = [mav.MAVLink_set_position_target_global_int_message, mav.MAVLink_set_position_target_local_ned_message,
             mav.MAVLink_set_attitude_target_message]
    masks = [3527, 3559, 2535, 1479, 3580, 0, 0xFFFF, 7, 56, 448, 1024, 2048]
    for i in range(1500):
        if i % 50 == 0:
            veh.receive(tx.encode(tx.mav.command_long_encode(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 15,
                                                             0, 0, 0, 0, 0)), "p")
        cls = kinds[i % 3]
        msg = _random_message(rng, cls)
        msg.target_system, msg.target_component = 1, 1
        if rng.random() < 0.7:
            msg.type_mask = rng.choice(masks) & (0xFF if cls is kinds[2] else 0xFFFF)
        veh.receive(tx.encode(msg), "p")
        if i % 10 == 0:
            plant.step(plant.step_s)
            veh.update()
            veh.drain()
    assert veh.stats.handler_errors == 0, veh.stats
    assert plant.autopilot.mode == "GUIDED"
    own = plant.own
    assert all(math.isfinite(x) for x in (own.north_m, own.east_m, own.heading_rad, own.sog_mps))
    assert own.sog_mps <= plant.vessel.speed_max_mps + 0.5
    pt = plant.autopilot.position_target
    assert pt is not None
    for v in (pt.course_rad, pt.speed_mps, pt.north_m, pt.east_m, pt.yaw_rate_rps):
        assert v is None or math.isfinite(v)
