"""Finding 7 of issue 10 through the loop: what the operator is told, as a GCS on the plant's MAVLink
port hears it.  Where nobody can steer (the autopilot rebooted, GUIDED refused, the link gone), the
operator is told once and clearly - not "operator took ...", not every 5 s - and the service sends no
setpoint it should not.  Head-on scenario (radius 50 m), plant and service over loopback, sped up."""

from __future__ import annotations

import asyncio

import pytest

from e2e_harness import ROVER_GUIDED, ROVER_HOLD, SCENARIOS, Gcs, run_closed_loop, wait_until

pytestmark = pytest.mark.e2e


def _texts(gcs: Gcs) -> list[tuple[int, str]]:
    """The service's STATUSTEXTs as the GCS heard them (on the plant's second link)."""
    return [(int(m.severity), m.text) for m in gcs.received if m.get_type() == "STATUSTEXT"
            and m.get_srcComponent() != 1]       # the service's (1:191, routed by the plant), not the autopilot's


async def test_finding7_plant_reboot_mid_avoidance_is_told_as_a_reboot(tmp_path):
    """The autopilot reboots mid-avoidance (boot time back to 0, disarmed, HOLD): the GCS hears
    ``COLAV: autopilot rebooted, standing down`` once, never "operator took"; the service sends no
    setpoint and no mode command to the rebooted autopilot."""
    seen: dict = {}

    async def during(ctx):
        svc, plant = ctx.svc, ctx.plant
        gcs = await Gcs.connect(f"tcp:127.0.0.1:{plant.ports[1]}")
        seen["gcs"] = gcs
        try:
            # well into the avoidance (a reboot is believed once the old stream has been silent
            # 0.25 s of wall time, 6 s of plant time at 25x: the boot time must not catch up first)
            assert await wait_until(lambda: svc.guidance.state.value == "avoid" and plant.t_s > 30.0, 30)
            assert svc.stats.setpoints > 10
            plant.vehicle.reboot()
            seen["t_reboot"] = plant.t_s
            assert await wait_until(lambda: svc.stats.reboots == 1, 10), svc.clock.stats
            assert await wait_until(lambda: svc.guidance.state.value == "override", 5), svc.guidance.state
            await asyncio.sleep(0.3)                       # a setpoint already in flight
            seen["setpoints"], seen["reason"] = svc.stats.setpoints, svc.guidance.reason
            seen["mode_requests"] = svc.guidance.stats.mode_requests
            t0 = plant.t_s
            assert await wait_until(lambda: plant.t_s > t0 + 60.0, 20)
            seen["setpoints_later"] = svc.stats.setpoints
            seen["mode_requests_later"] = svc.guidance.stats.mode_requests
        finally:
            await gcs.close()

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during, gcs_link=True)
    texts = [t for _, t in _texts(seen["gcs"])]
    assert texts.count("COLAV: autopilot rebooted, standing down") == 1, texts
    assert not any("operator took" in t or t.startswith("COLAV: disarmed") for t in texts), texts
    assert (4, "COLAV: autopilot rebooted, standing down") in _texts(seen["gcs"])      # WARNING
    assert run.service.stats.reboots == 1 and seen["reason"] == "autopilot rebooted"
    assert seen["setpoints_later"] == seen["setpoints"]
    assert seen["mode_requests_later"] == seen["mode_requests"]
    after = [m for t, m in run.modes if t >= seen["t_reboot"]]
    assert after == [ROVER_HOLD], run.modes              # nobody took GUIDED back
    assert run.summary["final_mode"] == "HOLD"


async def test_finding7_guided_refused_is_told_once_a_minute_through_the_loop(tmp_path):
    """The autopilot refuses GUIDED for the whole encounter: the service retries (every
    engage_backoff_s of autopilot time) and the GCS hears one CRITICAL ``COLAV: GUIDED refused, avoid
    manually!`` per minute of it, not one per retry."""
    seen: dict = {}

    async def during(ctx):
        plant = ctx.plant
        ap = plant.plant.autopilot
        real = ap.set_mode

        def refuse_guided(mode):
            if mode in (ROVER_GUIDED, "GUIDED"):
                return False, "refused (test)"
            return real(mode)

        ap.set_mode = refuse_guided
        gcs = await Gcs.connect(f"tcp:127.0.0.1:{plant.ports[1]}")
        seen["gcs"] = gcs
        try:
            assert await wait_until(lambda: ctx.svc.guidance.stats.mode_failures >= 1, 40)
            seen["t0"] = plant.t_s
            assert await wait_until(lambda: plant.t_s > seen["t0"] + 150.0, 30)
            seen["t1"] = plant.t_s
            seen["failures"] = ctx.svc.guidance.stats.mode_failures
            await asyncio.sleep(0.3)
        finally:
            await gcs.close()

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during, gcs_link=True)
    refused = [(sev, t) for sev, t in _texts(seen["gcs"]) if "GUIDED refused" in t]
    span_s = seen["t1"] - seen["t0"]
    assert seen["failures"] >= 10, seen                   # retried all along
    assert 2 <= len(refused) <= 1 + int(span_s // 60.0) + 1, (refused, span_s)
    assert all(sev == 2 and t == "COLAV: GUIDED refused, avoid manually!" for sev, t in refused), refused
    assert ROVER_GUIDED not in [m for _, m in run.modes]
    assert run.service.stats.setpoints == 0               # nothing to steer with


async def test_finding7_link_lost_and_back_are_told_through_the_loop(tmp_path):
    """The telemetry link goes silent for ~4 s of wall time mid-run and comes back: the service says
    ``COLAV: autopilot link back after N s`` (NOTICE), once, and the GCS hears it; the encounter is
    still avoided and the mission completed."""
    from e2e_harness import assert_safe_and_completed

    seen: dict = {}

    async def during(ctx):
        svc, plant, tap = ctx.svc, ctx.plant, ctx.tap
        gcs = await Gcs.connect(f"tcp:127.0.0.1:{plant.ports[1]}")
        seen["gcs"] = gcs
        try:
            assert await wait_until(lambda: svc.link.alive and plant.t_s > 5.0, 20)
            tap.paused = True
            assert await wait_until(lambda: not svc.link.alive, 10), "the service did not notice"
            await asyncio.sleep(1.0)
            tap.paused = False
            assert await wait_until(lambda: svc.link.alive, 10)
            assert await wait_until(lambda: any("link back" in t for _, t in _texts(gcs)), 10)
            await asyncio.wait_for(plant.done.wait(), 60)
        finally:
            await gcs.close()

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, tap=True, during=during,
                                speedup=10.0, gcs_link=True)
    texts = [(sev, t) for sev, t in _texts(seen["gcs"]) if "link" in t]
    back = [x for x in texts if x[1].startswith("COLAV: autopilot link back after")]
    assert len(back) == 1 and back[0][0] == 5, texts      # NOTICE, once
    assert run.service.link.stats.link_lost == 1
    assert_safe_and_completed(run)
