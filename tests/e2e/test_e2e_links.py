"""Service + plant over real loopback links: AIS by each path, Zenoh out, the operator, a plant restart,
and hostile input on every port.  Each test runs a short scenario sped up; every wait is bounded."""

from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

import pytest

from e2e_harness import (open_zenoh_peer, ROVER_GUIDED, ROVER_HOLD, SCENARIOS, Gcs, run_closed_loop, service_overrides,
                         wait_until)

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]


def _sources(run) -> set[str]:
    return {t["source"] for d in run.decisions for t in d["targets"]}


async def test_ais_by_mavlink_ais_vessel_only(tmp_path):
    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, nmea=False, mavlink_ais=True)
    assert _sources(run) == {"ais_vessel"}
    assert run.service.stats.ais_vessel > 0 and run.service.stats.nmea_datagrams == 0
    assert any(m == ROVER_GUIDED for _, m in run.modes)
    assert run.summary["collisions"] == 0


async def test_ais_by_nmea_only(tmp_path):
    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, nmea=True, mavlink_ais=False)
    assert _sources(run) == {"nmea"}
    assert run.service.stats.nmea_events > 0
    assert any(m == ROVER_GUIDED for _, m in run.modes)
    assert run.summary["collisions"] == 0


async def test_zenoh_subscriber_receives_decisions_that_validate(tmp_path):
    import jsonschema
    from protocols.zenoh_cfg import free_tcp_port

    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    schemas = {leaf: jsonschema.Draft202012Validator(json.loads((ROOT / "docs/schemas" / f).read_text()))
               for leaf, f in (("decision", "decision.schema.json"), ("status", "status.schema.json"),
                               ("tracks", "track_table.schema.json"))}
    got: dict[str, list] = {"decision": [], "status": [], "tracks": []}
    errors: list[str] = []

    def on_sample(sample) -> None:
        leaf = str(sample.key_expr).rsplit("/", 1)[-1]
        if leaf not in got:
            return
        try:
            payload = json.loads(sample.payload.to_bytes())
            schemas[leaf].validate(payload)
            got[leaf].append(payload)
        except Exception as exc:
            errors.append(f"{leaf}: {exc}")

    holder: dict = {}

    async def during(ctx):
        holder["session"] = await open_zenoh_peer(ep)
        holder["sub"] = holder["session"].declare_subscriber("usv/e2e/colav/**", on_sample)

    try:
        run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, zenoh_listen=[ep], during=during)
    finally:
        if "sub" in holder:
            holder["sub"].undeclare()
        if "session" in holder:
            holder["session"].close()
    assert not errors, errors[:3]
    assert len(got["decision"]) > 100
    assert got["status"] and got["tracks"]
    # nothing lost once the subscriber had joined: consecutive seq from the first one received to
    # the service's last decision (BLOCK congestion control, docs/zenoh.md)
    seqs = [d["seq"] for d in got["decision"]]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert seqs[-1] == run.service.seq - 1 and run.service.publisher.stats.dropped == 0
    actions = {d["action"] for d in got["decision"]}
    assert "avoid" in actions
    assert run.summary["collisions"] == 0


async def test_operator_override_is_respected(tmp_path):
    """The operator takes HOLD while the service is avoiding: it stands down at once and never takes
    GUIDED back (it does not fight the operator)."""
    seen: dict = {}

    async def during(ctx):
        gcs = await Gcs.connect(f"tcp:127.0.0.1:{ctx.plant.ports[0]}")
        try:
            # GUIDED taken by the service, and seen by the per-step mode recorder
            assert await wait_until(lambda: any(m == ROVER_GUIDED for _, m in ctx.modes), 30)
            seen["guided_at"] = ctx.plant.t_s
            gcs.set_mode(ROVER_HOLD)
            assert await wait_until(lambda: ctx.plant.plant.autopilot.custom_mode == ROVER_HOLD, 5)
            seen["hold_at"] = ctx.plant.t_s
            t0 = ctx.plant.t_s
            await wait_until(lambda: ctx.plant.t_s > t0 + 30, 10)
            seen["state"] = ctx.svc.guidance.state.value
        finally:
            await gcs.close()

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during)
    # every mode change after the service took GUIDED: the operator's HOLD, and nothing else
    modes = [m for _, m in run.modes]
    assert ROVER_GUIDED in modes, run.modes
    after = modes[modes.index(ROVER_GUIDED) + 1:]
    assert after == [ROVER_HOLD], run.modes
    assert seen["state"] not in ("avoid", "engaging", "transit")
    assert run.summary["final_mode"] == "HOLD"


async def test_plant_restarted_mid_run_service_recovers(tmp_path):
    """The autopilot reboots (the plant process is replaced on the same port, time_boot_ms restarts):
    the service reconnects, notices the reboot, and still avoids in the new run."""
    from service.app import ColavService
    from service.config import load_config
    from sim.runner import start_plant
    from sim.scenario import load_scenario

    sc = load_scenario(SCENARIOS / "head_on.toml")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"tcpin:127.0.0.1:{port}"
    cfg = load_config(None, **service_overrides(sc, mav_url=f"tcp:127.0.0.1:{port}", nmea=None,
                                                records_dir=tmp_path))
    svc = ColavService(cfg)
    task = None
    try:
        async with start_plant(sc, speedup=25.0, mavlink=(url,), wait_for_client_s=30.0) as plant1:
            task = asyncio.create_task(svc.run())
            assert await wait_until(lambda: svc.link.alive and svc.stats.decisions > 20 and plant1.t_s > 20.0,
                                    40), f"first plant: link {svc.link.alive}, {svc.stats.decisions} decisions"
        assert await wait_until(lambda: not svc.link.alive, 20), "the service did not notice the plant went"
        decisions_before = svc.stats.decisions
        async with start_plant(sc, speedup=25.0, mavlink=(url,), wait_for_client_s=30.0) as plant2:
            assert await wait_until(lambda: svc.link.alive and svc.stats.decisions > decisions_before + 20, 60), \
                f"second plant: link {svc.link.alive}, {svc.stats.decisions - decisions_before} new decisions"
            assert svc.stats.reboots >= 1, "time_boot_ms restarted but no reboot was noticed"
            await asyncio.wait_for(plant2.done.wait(), 60)
            summary = plant2.summary
    finally:
        svc.request_stop()
        if task is not None:
            await asyncio.wait_for(task, 15)
    assert any(d for d in summary["targets"]) and summary["collisions"] == 0
    assert summary["final_mode"] == "AUTO" and summary["mission_complete"]


async def test_hostile_input_on_every_port_is_counted_and_survived(tmp_path):
    """Malformed NMEA on the AIS port, MAVLink garbage on the autopilot link and bad Zenoh payloads on
    tracks_in: each is rejected and counted, and the service still avoids."""
    from protocols.zenoh_cfg import free_tcp_port

    zport = free_tcp_port()
    ep = f"tcp/127.0.0.1:{zport}"
    bad_nmea = [ln.strip() for ln in (ROOT / "tests/data/e2e/edge_cases.nmea").read_text().splitlines()
                if ln.strip() and not ln.startswith("#")]
    holder: dict = {}

    async def during(ctx):
        # NMEA: the annotated malformed cases, plus raw junk
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for ln in bad_nmea:
                sock.sendto((ln + "\r\n").encode(), ("127.0.0.1", ctx.nmea_port))
            sock.sendto(b"\xff\xfe\x00 not nmea at all \x01" * 20, ("127.0.0.1", ctx.nmea_port))
        finally:
            sock.close()
        # MAVLink: garbage and corrupt frames interleaved with the autopilot's telemetry
        for i in range(50):
            ctx.tap.inject(bytes([0xFD, 9, 0, 0, i, 1, 1, 0, 0, 0]) + b"\x00" * 11 + b"junk" * 8)
            await asyncio.sleep(0.01)
        # Zenoh: bad payloads on tracks_in
        holder["session"] = await open_zenoh_peer(ep)
        pub = holder["session"].declare_publisher("usv/e2e/colav/tracks_in")
        for payload in (b"not json", b"{}", b'{"tracks": [{"id": 5}]}', b"\xff\xfe", b"[]",
                        json.dumps({"id": "x", "north_m": "far"}).encode()):
            pub.put(payload)
        await wait_until(lambda: ctx.svc.publisher.stats.rejected_in >= 5, 5)
        pub.undeclare()

    try:
        run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, tap=True, zenoh_listen=[ep],
                                    during=during)
    finally:
        if "session" in holder:
            holder["session"].close()
    svc = run.service
    nmea = svc.nmea_stats()
    rejected_nmea = sum(v for k, v in nmea.items() if k not in ("lines", "sentences", "events", "positions",
                                                                 "statics", "accepted", "decoded"))
    assert rejected_nmea >= 20, nmea
    codec = svc.link.stats.as_dict()
    assert codec["bad_bytes"] > 0, codec
    assert svc.publisher.stats.rejected_in >= 5, svc.publisher.stats.as_dict()
    # ... and the service carried on: it avoided, safely, and resumed
    assert svc.stats.decide_errors == 0
    assert any(m == ROVER_GUIDED for _, m in run.modes)
    assert run.summary["collisions"] == 0 and run.summary["final_mode"] == "AUTO"
