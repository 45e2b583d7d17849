"""MAVLink 2 signing of the plant as ArduPilot does it (sim.mav_signing): with a key, unsigned or
badly signed SET_MODE / DO_SET_MODE and GUIDED setpoints change nothing (counted by reason), what it
sends is signed; SETUP_SIGNING installs and removes the key.  The peer is pymavlink's own generated
``MAVLink`` with its own signing (``signing.secret_key`` / ``sign_outgoing``), not our Signer."""

from __future__ import annotations

import hashlib
import time

from protocols.mavlink import mav
from protocols.mavlink.signing import EPOCH_2015_UNIX_S
from sim.mavlink_vehicle import MavlinkVehicle
from sim.plant import Plant

KEY = hashlib.sha256(b"correct-horse").digest()
OTHER = hashlib.sha256(b"wrong-horse").digest()
GUIDED = 15


def peer(key: bytes | None, link_id: int = 7):
    """An independent pymavlink peer (GCS 255:190), signing with ``key`` (None: unsigned)."""
    m = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    m.robust_parsing = True
    if key is not None:
        m.signing.secret_key = key
        m.signing.link_id = link_id
        m.signing.timestamp = int((time.time() - EPOCH_2015_UNIX_S) * 100_000)
        m.signing.sign_outgoing = True
    return m


def do_set_mode(m, mode: int) -> bytes:
    return m.command_long_encode(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                 mode, 0, 0, 0, 0, 0).pack(m)


def set_mode_msg(m, mode: int) -> bytes:
    return m.set_mode_encode(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode).pack(m)


def setpoint(m) -> bytes:
    return m.set_position_target_global_int_encode(0, 1, 1, mav.MAV_FRAME_GLOBAL_INT, 3527, 0, 0, 0.0,
                                                   0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(m)


def replies(v, m) -> list:
    out = []
    for frame in v.drain_frames():
        out.extend(x for x in (m.parse_buffer(frame) or []) if x.get_type() != "BAD_DATA")
    return out


def vehicle(mk_scenario, **kw):
    v = MavlinkVehicle(Plant(mk_scenario(mode="HOLD", armed=True)), banner=False, **kw)
    v.drain_frames()
    return v


def test_unsigned_and_badly_signed_commands_and_setpoints_change_nothing(mk_scenario):
    v = vehicle(mk_scenario, signing_key=KEY)
    for m in (peer(None), peer(OTHER)):
        v.receive(do_set_mode(m, GUIDED), "gcs")
        v.receive(set_mode_msg(m, GUIDED), "gcs")
        assert v.ap.mode == "HOLD"
    good = peer(KEY)
    v.receive(do_set_mode(good, GUIDED), "gcs")
    assert v.ap.mode == "GUIDED"
    for m in (peer(None), peer(OTHER)):
        v.receive(setpoint(m), "gcs")
    assert v.ap.position_target.kind == "stop"     # GUIDED entered stopped; nothing set it
    v.receive(setpoint(good), "gcs")
    assert v.ap.position_target is not None and v.ap.position_target.kind == "velocity"
    rej = v.signing.stats.rejected
    assert rej == {"unsigned": 3, "bad_signature": 3}, rej


def test_a_replayed_signed_frame_is_dropped(mk_scenario):
    v = vehicle(mk_scenario, signing_key=KEY)
    good = peer(KEY)
    frame = do_set_mode(good, GUIDED)
    v.receive(frame, "gcs")
    assert v.ap.mode == "GUIDED"
    v.receive(do_set_mode(good, 4), "gcs")          # HOLD, genuinely
    assert v.ap.mode == "HOLD"
    v.receive(frame, "gcs")                         # the captured GUIDED frame again
    assert v.ap.mode == "HOLD" and v.signing.stats.rejected == {"replay": 1}


def test_what_the_plant_sends_is_signed_and_checks_with_pymavlink(mk_scenario):
    v = vehicle(mk_scenario, signing_key=KEY)
    good = peer(KEY)
    v.receive(do_set_mode(good, GUIDED), "gcs")
    msgs = replies(v, good)
    ack = [x for x in msgs if x.get_type() == "COMMAND_ACK"]
    assert ack and ack[0].result == mav.MAV_RESULT_ACCEPTED and ack[0].get_signed()
    assert good.signing.goodsig_count >= 1 and good.signing.badsig_count == 0
    v.update()                                      # telemetry: signed too, and pymavlink accepts it
    strict = peer(KEY)
    strict.signing.allow_unsigned_callback = lambda *_: False
    tele = replies(v, strict)
    assert tele and all(x.get_signed() for x in tele)
    wrong = peer(OTHER)
    wrong.signing.allow_unsigned_callback = lambda *_: False
    v.update()
    v.plant.step(1.0)
    v.update()
    assert not replies(v, wrong)                    # someone with another key cannot read it as valid


def test_setup_signing_installs_and_removes_the_key(mk_scenario):
    v = vehicle(mk_scenario)
    assert not v.signing.enabled
    gcs = peer(None)
    ts = int((time.time() - EPOCH_2015_UNIX_S) * 100_000)
    v.receive(gcs.setup_signing_encode(1, 1, list(KEY), ts).pack(gcs), "gcs")
    assert v.signing.enabled and v.signing.key == KEY
    v.receive(do_set_mode(gcs, GUIDED), "gcs")      # unsigned now: refused
    assert v.ap.mode == "HOLD"
    good = peer(KEY)
    v.receive(do_set_mode(good, GUIDED), "gcs")
    assert v.ap.mode == "GUIDED"
    v.receive(gcs.setup_signing_encode(1, 1, [0] * 32, 0).pack(gcs), "gcs")   # unsigned: no effect
    assert v.signing.enabled
    v.receive(good.setup_signing_encode(1, 1, [0] * 32, 0).pack(good), "gcs")  # signed: off
    assert not v.signing.enabled
    v.receive(do_set_mode(gcs, 4), "gcs")
    assert v.ap.mode == "HOLD"


def test_allow_unsigned_accepts_and_counts(mk_scenario):
    v = vehicle(mk_scenario, signing_key=KEY, signing_allow_unsigned=True)
    v.receive(do_set_mode(peer(None), GUIDED), "gcs")
    assert v.ap.mode == "GUIDED" and v.signing.stats.accepted_unsigned == 1
