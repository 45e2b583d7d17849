"""The service's side of the track policy (issue 10): the table built from configuration, its
rejection counters for the status, and its lost/released notices as STATUSTEXTs.

Kept out of ``service.app`` so the wiring there stays a few lines."""

from __future__ import annotations

from service.guidance import SEVERITY_NOTICE, SEVERITY_WARNING, StatusText, _clip, _target_label
from service.tracks import TrackTable


def table_from_config(cfg, frame) -> TrackTable:
    """A :class:`TrackTable` for ``cfg`` (a ``ColavConfig``) in ``frame``."""
    t = cfg.tracks
    age = t.max_age_s   # AIS sources; fused Zenoh tracks keep the table's own default
    return TrackTable(
        frame, stale_after_s={"ais_vessel": age, "nmea": age},
        own_mmsi=[cfg.vessel.mmsi] if cfg.vessel.mmsi else (), max_range_m=None,
        max_tracks=t.max_tracks, admit_range_m=t.max_range_m + t.admit_margin_m, source_priority=tuple(t.source_priority),
        fusion_gate_m=t.fusion_gate_m, fusion_gate_mps=t.fusion_gate_mps,
        own_ship_gate_m=t.own_ship_gate_m, own_ship_gate_mps=t.own_ship_gate_mps,
        future_tolerance_s=t.future_tolerance_s, max_target_speed_mps=t.max_target_speed_mps,
        new_tracks_per_s={k: (v if v > 0 else 1e9) for k, v in t.new_tracks_per_s.items()},  # 0 = no limit
        min_report_interval_s=t.min_report_interval_s, rate_burst_s=t.rate_burst_s,
        anchor_swing_m=t.anchor_swing_m, uncertainty_growth_mps=t.uncertainty_growth_mps,
        uncertainty_grace_s=t.uncertainty_grace_s, uncertainty_max_m=t.uncertainty_max_m,
        lost_hold_max_s=t.lost_hold_max_s, stale_by_class=t.stale_by_class,
        manoeuvre_turn_deg=t.manoeuvre_turn_deg)


_NOTICE = {
    "lost": ("COLAV: track lost {who}, holding", SEVERITY_WARNING),
    "found": ("COLAV: track {who} reports again", SEVERITY_NOTICE),
    "released": ("COLAV: lost {who} past and clear", SEVERITY_NOTICE),
    "expired": ("COLAV: lost {who} given up", SEVERITY_WARNING),
}


def notice_texts(notices) -> list[StatusText]:
    """STATUSTEXTs for :meth:`TrackTable.pop_notices` (one per event)."""
    out = []
    for event, tid in notices:
        fmt, sev = _NOTICE.get(event, (None, None))
        if fmt is not None:
            out.append(StatusText(_clip(fmt.format(who=_target_label(tid))), sev))
    return out


def rejection_counters(table: TrackTable) -> dict[str, int]:
    """Track-table counters for the Zenoh status beside its refusals (those are in
    ``service.plausibility.status_counters`` as ``rej.tracks.<reason>``)."""
    return {f"tracks_{k}": int(table.stats.get(k, 0))
            for k in ("disagreements", "evicted", "lost", "lost_released", "own_mmsi_elsewhere")}
