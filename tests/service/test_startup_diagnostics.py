"""What an operator sees at start: a WARNING with the reason when no autopilot answers, a WARNING
when Zenoh cannot be reached, ``--version`` on both CLIs, and the plant announcing itself."""

from __future__ import annotations

import asyncio
import logging
import socket

import pytest

from protocols.netutil import free_port
from service.cli import main as service_main
from service.config import MavlinkConfig, load_config
from service.link import AutopilotLink
from service.publish import ZenohPublisher
from sim.cli import main as sim_main


async def _warnings_after(link: AutopilotLink, caplog, wall_s: float) -> list[str]:
    caplog.set_level(logging.WARNING, logger="usv_colav.link")
    await link.start()
    try:
        await asyncio.sleep(wall_s)
    finally:
        await link.close()
    return [r.getMessage() for r in caplog.records if "event=no_autopilot" in r.getMessage()]


async def test_refused_autopilot_link_warns_with_the_reason(caplog):
    port = free_port(socket.SOCK_STREAM)          # nothing listens there
    link = AutopilotLink(MavlinkConfig(url=f"tcp:127.0.0.1:{port}", heartbeat_timeout_s=0.3,
                                       reopen_after_s=30.0))
    warnings = await _warnings_after(link, caplog, 0.8)
    assert len(warnings) == 1, warnings          # once, then every 30 s while it lasts
    assert f"url=tcp:127.0.0.1:{port}" in warnings[0] and "connection refused" in warnings[0]


async def test_no_autopilot_warning_repeats_while_it_lasts(caplog, monkeypatch):
    """Build item 3's "and again periodically": the same WARNING comes back every
    NO_AUTOPILOT_REPEAT_S (30 s in service; 0.4 s here) while nothing answers."""
    import service.link

    monkeypatch.setattr(service.link, "NO_AUTOPILOT_REPEAT_S", 0.4)
    port = free_port(socket.SOCK_STREAM)
    link = AutopilotLink(MavlinkConfig(url=f"tcp:127.0.0.1:{port}", heartbeat_timeout_s=0.3,
                                       reopen_after_s=30.0))
    warnings = await _warnings_after(link, caplog, 1.6)
    # first at ~0.3 s, then ~0.7, ~1.1, ~1.5 s: a few, not one per supervision tick
    assert 2 <= len(warnings) <= 5, warnings
    assert all("connection refused" in w for w in warnings), warnings


async def test_silent_peer_warns_that_nothing_arrives(caplog):
    server = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)   # accepts, says nothing
    port = server.sockets[0].getsockname()[1]
    try:
        link = AutopilotLink(MavlinkConfig(url=f"tcp:127.0.0.1:{port}", heartbeat_timeout_s=0.3,
                                           reopen_after_s=30.0))
        warnings = await _warnings_after(link, caplog, 0.8)
    finally:
        server.close()
    assert len(warnings) == 1 and "connected, but nothing received" in warnings[0], warnings


async def test_zenoh_with_no_endpoint_warns(caplog):
    caplog.set_level(logging.WARNING)
    z = load_config(None, zenoh={"listen": [], "connect": []}).zenoh
    pub = ZenohPublisher(z, "t1", session_factory=lambda: (_ for _ in ()).throw(RuntimeError("no session")))
    try:
        await pub.start()
    finally:
        await pub.close()
    assert any("event=zenoh_unreachable" in r.getMessage() for r in caplog.records)
    assert load_config(None).zenoh.listen == ["tcp/127.0.0.1:7447"]     # the default is reachable


@pytest.mark.parametrize("main,prog", [(service_main, "usv-colav"), (sim_main, "usv-colav-sim")])
def test_version(main, prog, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith(prog + " ") and out.split()[1][0].isdigit(), out


def test_plant_logs_its_scenario_and_endpoints(caplog):
    caplog.set_level(logging.INFO)
    assert sim_main(["--scenario", "head_on", "--speedup", "max", "--duration", "2",
                     "--mavlink", "tcpin:127.0.0.1:0", "--summary", "/dev/null"]) == 0
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "scenario head_on" in text and "MAVLink link 0: tcpin:127.0.0.1:0 (port " in text, text
    assert "plant stopped at t=2.0 s" in text


@pytest.mark.parametrize("warm_s, cold, compiling", [(0.6, False, True), (0.0, False, False), (0.0, True, True), (0.6, True, True)])
async def test_a_slow_warm_up_says_it_is_compiling(tmp_path, caplog, monkeypatch, warm_s, cold, compiling):
    """Build item 5: a cold numba cache is said (``event=warm_up_compiling``, echoed by the demo), not
    a silent pause; a warm one is not; the link opens only once the kernels are warm, so the first
    decision is not the one that compiles."""
    import os
    import sys
    import time

    import service.app
    import service.decision

    sys.path.insert(0, os.path.dirname(__file__))
    from service_fake_autopilot import FakeAutopilot
    from test_app_loop import ScriptedDecide, make_cfg, until

    from service.app import ColavService
    from service.guidance import State

    def slow_warmup(settings=None):
        time.sleep(warm_s)
        return warm_s

    monkeypatch.setattr(service.app, "WARM_UP_SLOW_S", 0.2)
    monkeypatch.setattr(service.decision, "warmup", slow_warmup)
    monkeypatch.setattr(service.decision, "kernels_cold", lambda: cold)    # a cold cache is said at once
    caplog.set_level(logging.INFO)
    ap = FakeAutopilot(time_scale=10.0, hb_period_s=0.05)
    url = await ap.start()
    svc = ColavService(make_cfg(url, tmp_path), decide_fn=ScriptedDecide(), warm_up=True)
    task = asyncio.create_task(svc.run())
    try:
        assert await until(lambda: svc.guidance.state is State.TRANSIT, 8.0), svc.guidance.reason
    finally:
        svc.request_stop()
        rc = await asyncio.wait_for(task, 10)
        await ap.close()
    assert rc == 0
    events = [m.split()[0] for m in (r.getMessage() for r in caplog.records) if m.startswith("event=")]
    assert ("event=warm_up_compiling" in events) is compiling, events
    order = [e for e in events if e in ("event=warm_up_compiling", "event=warm_up", "event=link_open",
                                        "event=started")]
    assert order.index("event=warm_up") < order.index("event=link_open") < order.index("event=started"), order
    if compiling:
        assert order.index("event=warm_up_compiling") < order.index("event=warm_up"), order
        assert events.count("event=warm_up_compiling") == 1, events
