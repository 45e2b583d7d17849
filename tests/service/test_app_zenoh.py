"""service.publish inside the app over Zenoh on loopback (scouting off, explicit endpoints)."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import FakeAutopilot  # noqa: E402
from test_app_loop import ScriptedDecide, make_cfg, until  # noqa: E402

import zenoh  # noqa: E402

from protocols.schemas import DecisionMsg, StatusMsg, TrackTableMsg  # noqa: E402
from protocols.zenoh_cfg import free_tcp_port, make_config  # noqa: E402
from service.app import ColavService  # noqa: E402
from service.config import load_config  # noqa: E402
from service.guidance import State  # noqa: E402
from service.publish import ZenohPublisher  # noqa: E402


async def test_publishes_and_ingests_over_zenoh(tmp_path):
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    ap = FakeAutopilot(time_scale=10.0)
    url = await ap.start()
    base = make_cfg(url, tmp_path)
    cfg = load_config(None, **{**base.model_dump(), "zenoh": {"enabled": True, "listen": [ep]}})
    fake = ScriptedDecide()
    svc = ColavService(cfg, decide_fn=fake, warm_up=False)
    task = asyncio.create_task(svc.run())
    got: dict[str, list] = {"decision": [], "status": [], "tracks": []}
    lock = threading.Lock()

    def on_sample(sample):
        leaf = str(sample.key_expr).rsplit("/", 1)[1]
        with lock:
            got.setdefault(leaf, []).append(sample.payload.to_bytes())

    session = None
    try:
        assert await until(lambda: svc.publisher.session_up, 5.0)
        session = await asyncio.to_thread(zenoh.open, make_config(connect=[ep]))
        sub = session.declare_subscriber("usv/t1/colav/*", on_sample)
        ap.targets.append({"mmsi": 257000123, "north_m": 800.0, "east_m": 0.0, "course_deg": 180.0,
                           "speed_mps": 3.0})
        assert await until(lambda: all(len(got[k]) >= 1 for k in ("decision", "status", "tracks")) and
                           any(json.loads(t)["tracks"] for t in got["tracks"]), 8.0)
        with lock:
            d = DecisionMsg.model_validate_json(got["decision"][-1])
            st = StatusMsg.model_validate_json(got["status"][-1])
            tt = TrackTableMsg.model_validate_json(got["tracks"][-1])
        assert d.vessel == "t1" and d.action == "keep"
        assert st.state in ("transit", "standby") and st.link_up
        # since when: the autopilot time the guidance entered its state (none before the first change)
        assert await until(lambda: any(StatusMsg.model_validate_json(x).state == "transit" for x in list(got["status"])),
                           8.0)
        with lock:
            sts = [StatusMsg.model_validate_json(x) for x in got["status"]]
        assert all((s.state_since_s is None) == (s.state == "standby" or s.autopilot_time_s is None) for s in sts)
        tr = [s for s in sts if s.state == "transit" and s.autopilot_time_s is not None][-1]
        assert tr.state_since_s <= tr.autopilot_time_s
        assert tt.origin_lat_deg == pytest.approx(59.9, abs=0.01)
        # liveliness token
        alive = await asyncio.to_thread(lambda: [r.ok for r in session.liveliness().get("usv/t1/colav/alive")])
        assert alive and str(alive[0].key_expr) == "usv/t1/colav/alive"
        # external tracks in; bad payloads rejected and counted
        n, e = 300.0, -100.0
        good = {"schema_version": 1, "id": "radar7", "stamp_unix_s": time.time(), "north_m": n, "east_m": e,
                "course_deg": 90.0, "speed_mps": 2.0}
        session.put("usv/t1/colav/tracks_in", json.dumps(good))
        session.put("usv/t1/colav/tracks_in", b"{not json")
        session.put("usv/t1/colav/tracks_in", json.dumps({"id": "x"}))
        assert await until(lambda: "ext:radar7" in {v.target_id for v in svc.tracks.tracks(svc.now_s())}, 5.0)
        assert await until(lambda: svc.publisher.stats.rejected_in == 2, 5.0)
        assert svc.publisher.stats.rejected_by_reason == {"invalid_json": 1, "invalid_schema": 1}
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        svc.request_stop()
        rc = await asyncio.wait_for(task, 10)
        await ap.close()
    assert rc == 0
    assert svc.publisher.stats.published >= 3 and svc.publisher.stats.put_errors == 0


async def test_zenoh_failure_never_stops_avoidance(tmp_path):
    ap = FakeAutopilot(time_scale=10.0)
    url = await ap.start()
    cfg = make_cfg(url, tmp_path)
    opens = []

    def broken_session():
        opens.append(1)
        raise RuntimeError("zenoh is down")

    pub = ZenohPublisher(load_config(None, zenoh={"listen": ["tcp/127.0.0.1:1"]}).zenoh, "t1",
                         session_factory=broken_session, retry_s=(0.05, 0.1))
    fake = ScriptedDecide()
    svc = ColavService(cfg, decide_fn=fake, publisher=pub, warm_up=False)
    task = asyncio.create_task(svc.run())
    try:
        assert await until(lambda: svc.guidance.state is State.TRANSIT, 5.0)
        fake.threat = True
        assert await until(lambda: svc.guidance.state is State.AVOID and len(ap.setpoints) > 3, 5.0)
        assert len(opens) >= 2 and pub.stats.session_failures >= 2
        assert pub.stats.dropped > 0 or pub.stats.queued > 0     # queued, bounded, never blocking
    finally:
        svc.request_stop()
        rc = await asyncio.wait_for(task, 10)
        await ap.close()
    assert rc == 0


async def test_publisher_queue_is_bounded():
    cfg = load_config(None, zenoh={"queue_size": 4})
    pub = ZenohPublisher(cfg.zenoh, "t1", session_factory=lambda: (_ for _ in ()).throw(RuntimeError()))
    for i in range(10):
        pub.put("status", b"x%d" % i)
    assert len(pub._q) == 4 and pub.stats.dropped == 6
    assert [p for _, p in pub._q] == [b"x6", b"x7", b"x8", b"x9"]


async def test_publisher_close_tells_the_operator_what_it_published(caplog):
    """At close the publisher logs its own counts (queued, published, dropped), so an operator can
    tell a subscriber's missing messages dropped here (a full queue) from ones lost on the way."""
    cfg = load_config(None, zenoh={"queue_size": 4})
    sent = []

    class _Pub:
        def put(self, payload):
            sent.append(payload)

        def undeclare(self):
            pass

    class _Session:
        def declare_publisher(self, key, **kw):
            return _Pub()

        def liveliness(self):
            return self

        def declare_token(self, key):
            return _Pub()

        def declare_subscriber(self, key, cb):
            return _Pub()

        def close(self):
            pass

    pub = ZenohPublisher(cfg.zenoh, "t1", session_factory=_Session)
    for i in range(6):                      # before the worker runs: 2 of 6 dropped by the bounded queue
        pub.put("status", b"x%d" % i)
    caplog.set_level(logging.INFO, logger="usv_colav.publish")
    await pub.start()
    for _ in range(200):
        if len(sent) == 4:
            break
        await asyncio.sleep(0.01)
    pub.put("decision", b"last")
    await pub.close(3.0)
    assert sent[-1] == b"last" and len(sent) == 5
    line = [r.getMessage() for r in caplog.records if "event=zenoh_closed" in r.getMessage()]
    assert line == ["event=zenoh_closed queued=7 published=5 dropped=2 put_errors=0 session_opens=1 "
                    "tracks_in=0 tracks_in_accepted=0"]


def _heard_only_a_heartbeat():
    """The service, not started, its statuses captured, after one autopilot heartbeat and no stamped
    message: (service, statuses sent, the autopilot)."""
    from tests.service.test_fuzz_ingest import Autopilot, make_service

    svc = make_service()
    sent = []
    svc.publisher.put_status = sent.append
    ap = Autopilot(svc)
    ap.heartbeat()
    return svc, sent, ap


def test_the_status_gives_no_since_while_the_autopilot_time_is_unknown():
    """A heartbeat (no time_boot_ms) moves the guidance to TRANSIT before the first stamped message:
    the status then has no autopilot time, and no "since" either (it said 0.0, a time the autopilot
    never gave; the loopback test above caught it under load); once a stamp has come, both."""
    svc, sent, ap = _heard_only_a_heartbeat()
    assert svc.guidance.state.value == "transit" and svc.clock.now_s is None
    svc._publish_status()
    assert sent[-1].state == "transit" and sent[-1].autopilot_time_s is None and sent[-1].state_since_s is None
    ap.fix()
    svc._publish_status()
    assert sent[-1].autopilot_time_s == 0.0 and sent[-1].state_since_s == svc.guidance.last_change_s == 0.0


def test_the_embedders_status_dict_agrees_with_the_status():
    """``ColavService.status_dict()`` (docs/service.md, embedding): the same vessel, time, state and
    "since" as the published status, before and after the first stamped message."""
    svc, sent, ap = _heard_only_a_heartbeat()
    for step in range(2):
        svc._publish_status()
        d, m = svc.status_dict(), sent[-1]
        assert d["vessel"] == m.vessel and d["autopilot_time_s"] == m.autopilot_time_s
        assert d["guidance"]["state"] == m.state == "transit"
        assert d["guidance"]["state_since_s"] == m.state_since_s == (None if step == 0 else 0.0)
        assert d["link_up"] is m.link_up is True and d["tracks"] == m.n_tracks == 0
        ap.fix()
