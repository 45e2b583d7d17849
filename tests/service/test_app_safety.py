"""service.app: the configured own MMSI reaches the track table; a stale own-ship fix while avoiding
(issue 12).  Fake autopilot on loopback, sped up."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import GUIDED  # noqa: E402
from test_app_loop import ScriptedDecide, start_rig, until  # noqa: E402

from service.app import ColavService  # noqa: E402
from service.config import load_config  # noqa: E402
from service.guidance import State  # noqa: E402

OWN = 244000001


def test_configured_own_mmsi_is_never_a_target(tmp_path):
    """vessel.mmsi in the configuration: the own transponder heard over AIS_VESSEL, NMEA or a fused
    Zenoh track is not a target of the service's track table."""
    from protocols.schemas import ExternalTrack

    cfg = load_config(None, vessel={"name": "t1", "mmsi": OWN, "origin_lat_deg": 54.0, "origin_lon_deg": 10.0},
                      mavlink={"url": "tcp:127.0.0.1:9"}, zenoh={"enabled": False},
                      records={"dir": str(tmp_path / "run")})
    svc = ColavService(cfg, decide_fn=ScriptedDecide(), warm_up=False)
    assert svc.tracks.frame is not None
    lat, lon = svc.tracks.frame.to_geodetic(100.0, 0.0)
    kw = dict(lat_deg=lat, lon_deg=lon, cog_rad=0.0, sog_mps=3.0, heading_rad=None, report_s=1.0)
    assert not svc.tracks.update_ais_vessel(mmsi=OWN, **kw)
    me = ExternalTrack(id="radar-1", stamp_unix_s=1.0, north_m=0.0, east_m=0.0, vn_mps=0.0, ve_mps=3.0, mmsi=OWN)
    assert not svc.tracks.update_external(me, report_s=1.0)
    assert svc.tracks.update_ais_vessel(mmsi=OWN + 1, **kw)
    assert [t.target_id for t in svc.tracks.targets(1.0)] == [f"mmsi:{OWN + 1}"]


async def test_stale_own_fix_while_avoiding_holds_the_manoeuvre_without_new_decisions(tmp_path):
    """AVOID, then the own-ship fix goes stale (GPS lost): no decision is made on a position that is
    not known (counted), the service does not hand back on it, it stops commanding and says so
    (no setpoints from an unknown position); when the fix returns, it says so, decisions go on and
    it hands back once clear."""
    rig = await start_rig(tmp_path)
    ap, svc, fake = rig.ap, rig.svc, rig.fake
    try:
        fake.threat = True
        assert await until(lambda: ap.mode == GUIDED and svc.guidance.state is State.AVOID)
        fake.threat = False          # were a decision made, it would say "clear" and resume
        keep = svc.ownship.max_dr_s
        svc.ownship.max_dr_s = -1.0  # every fix is now too old to dead-reckon from
        calls, skipped = fake.calls, svc.stats.no_own_ship
        assert await until(lambda: svc.stats.no_own_ship >= skipped + 20)
        assert fake.calls == calls
        assert svc.guidance.state is State.AVOID and ap.mode == GUIDED
        assert await until(lambda: "COLAV: own position rejected, not commanding" in ap.statustexts)
        sps = len(ap.setpoints)
        assert await until(lambda: svc.stats.no_own_ship >= skipped + 40)
        assert len(ap.setpoints) <= sps + 1          # (one may have been on the wire)
        svc.ownship.max_dr_s = keep
        assert await until(lambda: fake.calls > calls + 5)
        assert await until(lambda: "COLAV: own position good again" in ap.statustexts)
        assert await until(lambda: svc.guidance.state is State.TRANSIT, 10.0)   # clear: resumed
    finally:
        if not rig.task.done():
            svc.request_stop()
            await rig.task
        await ap.close()
