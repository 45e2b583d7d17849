"""Every rejection at every edge, counted by reason, in one place (issue 10, build 3), and the
own-ship command gate: no setpoints from a rejected or stale own-ship state.

* :func:`rejections` gathers the counters of the MAVLink link (bad bytes, refused PARAM_VALUE), the
  autopilot clock (implausible jumps, invalid stamps), the own-ship estimator (invalid, too fast,
  innovation), the NMEA ingests (framing, checksum, payload), the Zenoh ``tracks_in`` subscription
  and the track table (``service.tracks.REJECT_KEYS``) as ``{"edge.reason": count}``.  The service
  publishes them in its Zenoh status (``rej.<edge>.<reason>``) and writes them to
  ``<records.dir>/rejections.json`` at shutdown, which ``usv-colav report`` shows.
* :class:`OwnShipGate` withholds velocity setpoints while there is no plausible own-ship state (the
  estimator's bounded coast has run out) and says so once, and once more when it is back.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from service.guidance import SEVERITY_CRITICAL, SEVERITY_NOTICE, StatusText
from service.tracks import REJECT_KEYS

log = logging.getLogger("usv_colav.plausibility")

REJECTIONS_FILE = "rejections.json"

NMEA_ACCEPTED = frozenset({"lines", "sentences", "messages", "positions", "statics", "blank_line", "comment",
                           "not_ais", "fragments", "fragments_out_of_order", "sog_not_available",
                           "cog_not_available", "heading_not_available", "position_not_available"})
"""NMEA ingest counters that are not rejections (accepted, ignored by design, or a not-available value)."""


def rejections(svc) -> dict[str, int]:
    """``{"edge.reason": count}`` for the service ``svc`` (zero counters left out)."""
    out: dict[str, int] = {}

    def put(key: str, v) -> None:
        v = int(v or 0)
        if v:
            out[key] = out.get(key, 0) + v

    ls = svc.link.stats
    put("mavlink.bad_bytes", getattr(ls, "bad_bytes", 0))
    put("mavlink.param_value", getattr(ls, "params_rejected", 0))
    put("mavlink.foreign_component", getattr(ls, "foreign_component", 0))
    sg = getattr(svc.link, "signer", None)
    for k, v in (sg.stats.rejected.items() if sg is not None else ()):
        put(f"mavlink.{k}", v)          # unsigned, bad_signature, replay, stale (MAVLink 2 signing)
    cs = svc.clock.stats
    put("clock.jump", cs.jumps_rejected)
    put("clock.invalid", cs.invalid)
    put("clock.reboot_unconfirmed", cs.reboots_refused)
    for k, v in svc.ownship.stats.rejections().items():
        put(f"own_ship.{k}", v)
    for k, v in svc.nmea_stats().items():
        if k not in NMEA_ACCEPTED:
            put(f"nmea.{k}", v)
    ps = getattr(svc.publisher, "stats", None)
    for k, v in (getattr(ps, "rejected_by_reason", None) or {}).items():
        put(f"zenoh.{k}", v)
    for k in REJECT_KEYS:
        put(f"tracks.{k}", svc.tracks.stats.get(k, 0))
    return out


def status_counters(svc) -> dict[str, int]:
    """The rejections as Zenoh status counters (``rej.<edge>.<reason>``) plus their total."""
    r = rejections(svc)
    return {"rejected_total": sum(r.values()), **{f"rej.{k}": v for k, v in r.items()}}


def write_rejections(run_dir: Path | None, svc) -> Path | None:
    """``<run_dir>/rejections.json``: the counters by edge and reason (for the run report)."""
    if run_dir is None:
        return None
    p = Path(run_dir) / REJECTIONS_FILE
    try:
        p.write_text(json.dumps({"kind": "usv-colav rejections", "rejections": rejections(svc)}, indent=1,
                                sort_keys=True))
        return p
    except OSError as exc:
        log.warning("event=rejections_write_failed path=%s error=%r", p, exc)
        return None


class OwnShipGate:
    """Setpoints only with a plausible own-ship state; a STATUSTEXT when that changes."""

    def __init__(self) -> None:
        self.blocked = False
        self.withheld = 0

    def check(self, own_ok: bool, commanding: bool) -> list[StatusText]:
        if not own_ok and commanding and not self.blocked:
            self.blocked = True
            return [StatusText("COLAV: own position rejected, not commanding", SEVERITY_CRITICAL)]
        if own_ok and self.blocked:
            self.blocked = False
            return [StatusText("COLAV: own position good again", SEVERITY_NOTICE)]
        return []
