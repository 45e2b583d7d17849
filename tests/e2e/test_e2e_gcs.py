"""A ground station beside the service: MAVProxy on a second plant endpoint sees the service's
``COLAV:`` STATUSTEXTs and HEARTBEAT (the plant routes between its links as ArduPilot does), and the
GCS's own stream-rate request (REQUEST_DATA_STREAM, all streams at 4 Hz) leaves the service's link at
its 5 Hz: the service's cycle skips no period."""

from __future__ import annotations

import asyncio
import contextlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from e2e_harness import SCENARIOS, service_overrides, wait_until
from service.app import ColavService
from service.config import load_config
from sim.runner import start_plant
from sim.scenario import load_scenario

pytestmark = pytest.mark.e2e
# 10x by default; E2E_GCS_SPEEDUP=1 measures it in real time (about 2-3 minutes)
SPEEDUP = float(os.environ.get("E2E_GCS_SPEEDUP", "10"))
SLOW = 10.0 / SPEEDUP          # wall-time bounds scale with the speed-up


def _mavproxy() -> list[str]:
    exe = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
    if exe is None:
        pytest.skip("MAVProxy is not installed (make venv installs it, without its map and camera dependencies)")
    return [sys.executable, exe]


async def test_mavproxy_sees_the_service_and_does_not_slow_it(tmp_path):
    cmd = _mavproxy()
    scenario = load_scenario(SCENARIOS / "head_on.toml")
    lines: list[str] = []
    async with start_plant(scenario, speedup=SPEEDUP, mavlink=("tcpin:127.0.0.1:0", "tcpin:127.0.0.1:0"),
                           wait_for_client_s=30.0) as plant:
        svc_url, gcs_url = plant.client_urls
        # the GCS first, as an operator would have it: it asks every stream at 4 Hz on its link
        proc = await asyncio.create_subprocess_exec(
            # MAVProxy prints STATUSTEXT only from the component it targets: component 0 = all of
            # system 1 (the autopilot 1:1 and the service 1:191), as an operator would set it
            *cmd, f"--master={gcs_url}", "--daemon", "--non-interactive", "--streamrate=4",
            "--target-system=1", "--target-component=0",
            f"--state-basedir={tmp_path}", "--logfile", str(tmp_path / "gcs.tlog"),
            stdin=subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE, stderr=subprocess.STDOUT,
            cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"})

        async def read() -> None:
            assert proc.stdout is not None
            while line := await proc.stdout.readline():
                lines.append(line.decode(errors="replace").rstrip())

        reader = asyncio.create_task(read())
        svc = None
        task = None
        try:
            assert await wait_until(lambda: plant.vehicle.streams(1).intervals_s[33] == 0.25, 30), \
                "MAVProxy never asked for its streams:\n" + "\n".join(lines)
            cfg = load_config(None, **service_overrides(scenario, mav_url=svc_url, nmea=None,
                                                         records_dir=tmp_path))
            svc = ColavService(cfg)
            task = asyncio.create_task(svc.run())
            await asyncio.wait_for(svc.started.wait(), 30)
            t0, ticks0, skipped0 = plant.t_s, svc.scheduler.stats.ticks, svc.scheduler.stats.skipped
            assert await wait_until(lambda: any("AP: COLAV:" in ln for ln in lines), 30 * SLOW), "\n".join(lines)
            await plant.wait_sim_time(t0 + 60.0, timeout_s=30 * SLOW)
            t1 = plant.t_s
            skipped = svc.scheduler.stats.skipped - skipped0
            ticks = svc.scheduler.stats.ticks - ticks0
            busy = svc.stats.busy_skips
        finally:
            if svc is not None:
                svc.request_stop()
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(task, 15)
            with contextlib.suppress(ProcessLookupError):
                proc.terminate()
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(proc.wait(), 10)
            if proc.returncode is None:
                proc.kill()
                await proc.wait()
            reader.cancel()
            with contextlib.suppress(BaseException):
                await reader
    out = "\n".join(lines)
    assert "Detected vehicle 1:191" in out, out          # the service's HEARTBEAT, routed
    colav = [ln for ln in lines if "AP: COLAV:" in ln]
    assert colav, out
    # the service's link kept the rate the service asked for (SET_MESSAGE_INTERVAL), the GCS's
    # link has its 4 Hz, and no cycle period was skipped
    assert plant.vehicle.streams(0).intervals_s[33] < 0.2 + 1e-9
    assert plant.vehicle.streams(1).intervals_s[33] == pytest.approx(0.25)
    print(f"sim {t0:.1f}-{t1:.1f} s: periods={ticks} skipped={skipped} busy={busy} colav_texts={len(colav)}")
    # 5 Hz on autopilot time: one period per 0.2 s of the plant's clock, none skipped (a decide()
    # still running when the next period comes, on a loaded machine, is counted apart as busy)
    assert skipped == 0
    assert ticks >= 0.97 * 5 * (t1 - t0)      # (a 4 Hz link would give 240 and 60 skipped)
