"""MAVLink 2 signing of the service (mavlink.signing.key_file): against a fake autopilot that signs and
checks with **pymavlink's own** signing (the generated ``MAVLink.signing``: secret_key, link_id,
timestamp, sign_outgoing, allow_unsigned_callback), not our Signer.  The service signs everything it
sends; unsigned or badly signed own-ship data, modes and ACKs are dropped and counted by reason."""

from __future__ import annotations

import hashlib
import os
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import GUIDED, MANUAL, FakeAutopilot  # noqa: E402
from test_app_loop import ScriptedDecide, make_cfg, until  # noqa: E402

from protocols.mavlink import mav  # noqa: E402
from protocols.mavlink.codec import MavCodec  # noqa: E402
from protocols.mavlink.signing import EPOCH_2015_UNIX_S, load_key_file, passphrase_to_key  # noqa: E402
from service.app import ColavService  # noqa: E402
from service.config import load_config  # noqa: E402
from service.guidance import State  # noqa: E402
from service.plausibility import rejections, status_counters  # noqa: E402

PASSPHRASE = "usv-colav-test-passphrase"


def pymavlink_signing(m, key: bytes, link_id: int) -> None:
    m.signing.secret_key = key
    m.signing.link_id = link_id
    m.signing.timestamp = int((time.time() - EPOCH_2015_UNIX_S) * 100_000)
    m.signing.sign_outgoing = True
    m.signing.allow_unsigned_callback = lambda mav_, msg_id: False


class SigningFakeAutopilot(FakeAutopilot):
    """The fake Rover, its codecs signed with pymavlink's own implementation."""

    def __init__(self, key: bytes, **kw):
        super().__init__(**kw)
        self.key = key
        pymavlink_signing(self.codec.mav, key, link_id=2)
        self.signed_in = self.unsigned_in = 0

    def _on_data(self, data, peer):
        if peer not in self.rx:
            c = self.rx[peer] = MavCodec(self.sysid, self.compid)
            pymavlink_signing(c.mav, self.key, link_id=2)
        codec = self.rx[peer]
        before = codec.mav.signing.goodsig_count
        super()._on_data(data, peer)
        self.signed_in += codec.mav.signing.goodsig_count - before
        self.unsigned_in = codec.mav.signing.reject_count


@pytest.fixture
def key_file(tmp_path):
    p = tmp_path / "signing.key"
    p.write_text(PASSPHRASE + "\n")
    p.chmod(0o600)
    return p


def test_key_file_is_a_mavproxy_passphrase(key_file, tmp_path):
    assert load_key_file(key_file) == hashlib.sha256(PASSPHRASE.encode()).digest() == passphrase_to_key(PASSPHRASE)
    bad = tmp_path / "empty.key"
    bad.write_text("\n")
    with pytest.raises(ValueError, match="empty"):
        load_key_file(bad)
    from service.config import ConfigError

    with pytest.raises(ConfigError, match="mavlink.signing.key_file.*does not exist"):
        load_config(None, mavlink={"signing": {"key_file": str(tmp_path / "nope")}})


async def _rig(tmp_path, key_file, ap_key: bytes):
    ap = SigningFakeAutopilot(ap_key, time_scale=10.0, hb_period_s=0.05)
    url = await ap.start()
    cfg = make_cfg(url, tmp_path)
    cfg.mavlink.signing.key_file = str(key_file)
    cfg.mavlink.signing.link_id = 5
    fake = ScriptedDecide()
    svc = ColavService(cfg, decide_fn=fake, warm_up=False)
    import asyncio

    task = asyncio.create_task(svc.run())
    return ap, svc, task, fake


async def _stop(ap, svc, task):
    if not task.done():
        svc.request_stop()
        await task
    await ap.close()


async def test_signed_loop_with_pymavlink_signing_as_the_peer(tmp_path, key_file):
    ap, svc, task, fake = await _rig(tmp_path, key_file, load_key_file(key_file))
    try:
        assert await until(lambda: svc.guidance.state is State.TRANSIT, 5.0), svc.guidance.reason
        assert await until(lambda: svc.ownship.fix is not None and ap.intervals_us, 5.0)
        fake.threat = True
        assert await until(lambda: ap.mode == GUIDED and svc.guidance.state is State.AVOID, 5.0)
        assert await until(lambda: len(ap.setpoints) >= 5, 5.0)
        # every frame the fake accepted from the service was signed with the key (its parser refuses
        # unsigned ones): heartbeats, stream requests, the mode command, setpoints, STATUSTEXTs
        assert ap.signed_in >= 10 and ap.unsigned_in == 0
        assert {m.get_type() for m in ap.received} >= {"HEARTBEAT", "COMMAND_LONG",
                                                       "SET_POSITION_TARGET_GLOBAL_INT", "STATUSTEXT"}
        assert all(m.get_signed() for m in ap.received)
        assert {m.get_link_id() for m in ap.received} == {5}
        assert svc.link.signer.stats.good > 20 and svc.link.signer.stats.rejected_total == 0
    finally:
        await _stop(ap, svc, task)


async def test_unsigned_own_ship_mode_and_acks_are_rejected(tmp_path, key_file):
    ap, svc, task, fake = await _rig(tmp_path, key_file, load_key_file(key_file))
    try:
        fake.threat = True
        assert await until(lambda: svc.guidance.state is State.AVOID, 5.0)
        forger = MavCodec(1, 1)                       # the autopilot's ids, no key
        frames = [
            forger.encode(forger.mav.heartbeat_encode(
                mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED, MANUAL, 0)),
            forger.encode(forger.mav.global_position_int_encode(ap.time_boot_ms(), int(-46e7), 0, 0, 0, 0, 0, 0, 0)),
            forger.encode(forger.mav.command_ack_encode(mav.MAV_CMD_DO_SET_MODE, 0, 0, 0, 1, 191)),
            forger.encode(forger.mav.param_value_encode(b"WP_SPEED", 0.5, 4, 1000, 0)),
        ]
        wrong = MavCodec(1, 1, signer=None)
        pymavlink_signing(wrong.mav, hashlib.sha256(b"not-the-key").digest(), link_id=2)
        frames.append(wrong.encode(wrong.mav.heartbeat_encode(
            mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, MANUAL, 0)))
        n_msgs = svc.link.stats.messages_in
        own_rej = dict(svc.ownship.stats.rejections())
        for f in frames:
            ap.send_raw(f)
        assert await until(lambda: svc.link.signer.stats.rejected_total >= 5, 3.0)
        rej = svc.link.signer.stats.rejected
        assert rej == {"unsigned": 4, "bad_signature": 1}, rej
        assert await until(lambda: svc.link.stats.messages_in > n_msgs + 5, 3.0)   # the real ones go on
        assert svc.guidance.state is State.AVOID and svc.modewatch.stats.contradicted == 0
        assert svc.link.wp_speed_mps != 0.5
        assert svc.ownship.stats.rejections()["speed"] == own_rej["speed"]      # the forged fix never got in
        assert svc.ownship.fix is None or svc.ownship.fix.lat_deg > 0
        r = rejections(svc)
        assert r["mavlink.unsigned"] == 4 and r["mavlink.bad_signature"] == 1
        assert status_counters(svc)["rej.mavlink.unsigned"] == 4
    finally:
        await _stop(ap, svc, task)


async def test_an_autopilot_with_another_key_is_never_believed(tmp_path, key_file):
    ap, svc, task, _ = await _rig(tmp_path, key_file, hashlib.sha256(b"another passphrase").digest())
    try:
        assert await until(lambda: svc.link.signer.stats.rejected.get("bad_signature", 0) >= 10, 5.0)
        assert not svc.link.alive and svc.guidance.state is State.STANDBY and svc.ownship.fix is None
        assert "not signed with our key" in svc.link.silence_reason()
        assert ap.signed_in == 0 and not ap.received     # ... and it ignores us too (bad signature)
    finally:
        await _stop(ap, svc, task)


def test_signing_timestamp_file_is_configured_with_a_key_only(key_file, tmp_path):
    from protocols.mavlink.signing import signer_from_config
    from service.config import load_config

    ts = tmp_path / "signing.timestamp"
    cfg = load_config(None, mavlink={"signing": {"key_file": str(key_file), "timestamp_file": str(ts)}})
    signer = signer_from_config(cfg.mavlink.signing, clock=lambda: 1_800_000_000.0)
    assert signer.timestamp_file is not None and signer.timestamp_file.path == ts
    signer.before_send()
    assert int(ts.read_text()) == signer.timestamp_file.bound > signer.timestamp
    with pytest.raises(Exception, match="set key_file too"):
        load_config(None, mavlink={"signing": {"timestamp_file": str(ts)}})
