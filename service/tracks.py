"""The service's track table (pure; the clock is injected: the autopilot's time in seconds).

Sources feeding it:

* ``ais_vessel`` — MAVLink AIS_VESSEL (id 301) from the autopilot:
  :meth:`TrackTable.update_ais_vessel_msg` (duck-typed over the pymavlink message) or
  :meth:`TrackTable.update_ais_vessel` (plain values);
* ``nmea`` — :class:`protocols.nmea.AisPosition` / :class:`protocols.nmea.AisStatic` events
  from the NMEA 0183 UDP feed: :meth:`TrackTable.feed`;
* ``zenoh`` — external fused tracks (:class:`protocols.schemas.ExternalTrack`):
  :meth:`TrackTable.update_external`.

Policy (see docs/tracks.md):

* **one entry per vessel**: AIS reports are keyed ``mmsi:<MMSI>`` whatever the source; an
  external track carrying an ``mmsi`` joins that entry, otherwise it is ``ext:<id>``;
* **provenance and priority**: each entry keeps the latest kinematic report **per source**; the
  track used is the live report of the **highest-priority** source (``source_priority``, default
  ais_vessel > nmea > zenoh): a fresher report from a lower-priority source does not replace it.
  When a lower-priority live report disagrees with it by more than ``fusion_gate_m`` (position,
  both dead-reckoned to now) or ``fusion_gate_mps`` (velocity), it is kept as a **separate
  threat** ``<id>:<source>`` (conservative; counted ``disagreements``);
* static data (name, callsign, type, dimensions) merge by MMSI from AIS types 5/19/24 and
  AIS_VESSEL; a field that is not available never overwrites a known one.  length = bow + stern,
  beam = port + starboard (ITU-R M.1371 dimension fields); external length/beam are used only
  when AIS gives none.  Static data also live in a bounded cache, so an evicted vessel that comes
  back keeps its dimensions;
* positions go to local NED with ``protocols.geo.LocalFrame`` when the targets are asked for
  (the frame may be set after the first reports arrive); an AIS position is the GNSS antenna,
  so with known dimensions it is shifted to the hull centre along the heading (or course);
* ``targets(now_s)`` dead-reckons at constant velocity from the report time to ``now_s``:
  ``p(t) = p0 + v * (now_s - t0)`` with ``v = speed * (cos course, sin course)`` in NED; the
  target's safety region grows by ``uncertainty_growth_mps`` per second of age beyond
  ``uncertainty_grace_s`` (``TrackView.uncertainty_m``, passed to decide() as a larger hull);
* a report older than ``stale_after_s[source]`` is ignored (and pruned) - **except** a track
  that is a threat (:meth:`note_assessments`): it is held as **lost** (dead-reckoned, its
  uncertainty still growing) until decide() sees it past its CPA and clear, or
  ``lost_hold_max_s`` passes; :meth:`pop_notices` says when a threat is lost / released;
* **own ship**: the table is told the autopilot's own-ship state (:meth:`set_own_ship`).  A
  ``!xxVDO`` report is own-ship data only when it agrees with it (``own_ship_gate_m`` /
  ``_mps``): then its MMSI is learnt (``learn_own_mmsi``); otherwise it is rejected.  A report
  of an own MMSI that does not agree with the own ship is a vessel moving independently of us
  and stays a target (counted ``own_mmsi_elsewhere``); learning an MMSI never deletes such a track;
* **admission and capacity**: a report farther than ``admit_range_m`` from the own ship updates
  nothing (``out_of_range``; it removes that source's report of the vessel); the table holds
  ``max_tracks`` entries; when full, an entry without live kinematics goes first, then the
  farthest one - but only if it is farther than the newcomer and not a threat; otherwise the
  newcomer is refused (``table_full``).  Per source: at most ``new_tracks_per_s`` new
  identities per second (token bucket, burst ``rate_burst_s``) and one report per identity per
  ``min_report_interval_s`` (``rate_limited``);
* **plausibility**: a report above ``max_target_speed_mps`` is rejected (``implausible_speed``);
  an external stamp more than ``future_tolerance_s`` ahead of the wall clock is rejected
  (``future_stamp``);
* **navigational status** (types 1-3): at anchor (1) a stationary obstacle with its swing
  circle (``anchor_swing_m`` added to its region), moored (5) / aground (6) stationary; a vessel
  that leaves its swing circle is taken as moving (``status_contradicted``);
* not-available AIS values: no position -> the report is dropped (counted); no SOG, or no COG
  and no heading -> uncertain motion, never extrapolated from an older value: the velocity between
  its last two positions (2-60 s apart, ``motion_from_positions``), else held where it was reported
  with its region growing at its SOG or the speed ceiling; either way the uncertainty grows from the
  report time;
* shape (paper §3.1-3.2: circles, or ellipses for obstacles "with a large aspect ratio"; the
  paper gives no threshold, ours is ``ellipse_min_ratio``, default 3): ellipse (``length_m`` /
  ``beam_m`` passed to the decision core, which orients it along the target's course as the
  paper's elliptic frame does) when both are known and ``length / beam >= ellipse_min_ratio``;
  otherwise a circle (``length_m = beam_m = 0``, the decision core then uses its safety radius).

The implementation is split by responsibility (each module < 500 lines), this module composing
them and keeping the public API:

* :mod:`service.tracktable.model` — constants, counters, reports and entries, :class:`TrackView`;
* :mod:`service.tracktable.store` — configuration, entries, frame, own ship, admission, eviction,
  rate limits and the own-ship check;
* :mod:`service.tracktable.ais` — NMEA and AIS_VESSEL ingest;
* :mod:`service.tracktable.external` — Zenoh ``tracks_in`` ingest;
* :mod:`service.tracktable.views` — dead reckoning, uncertainty, disagreement, targets, messages;
* :mod:`service.tracktable.lost` — threats, lost tracks, pruning and notices.
"""

from __future__ import annotations

from protocols.nmea import KNOT_MPS
from service.tracktable.ais import AisIngestMixin
from service.tracktable.external import ExternalIngestMixin
from service.tracktable.lost import ThreatsMixin
from service.tracktable.model import (  # noqa: F401  (public names and helpers the tests use)
    DEFAULT_MIN_REPORT_INTERVAL_S, DEFAULT_NEW_TRACKS_PER_S, DEFAULT_STALE_AFTER_S, KNOTS_50_MPS,
    NAV_AGROUND, NAV_AT_ANCHOR, NAV_MOORED, REJECT_KEYS, SOURCES, STAT_KEYS, STATUS_DRIFT_M, TWO_PI,
    TrackView, _Bucket, _deg360, _Entry, _fill_velocity, _Kin, _text,
)
from service.tracktable.store import TableStore
from service.tracktable.views import ViewsMixin, within_range


class TrackTable(AisIngestMixin, ExternalIngestMixin, ThreatsMixin, ViewsMixin, TableStore):
    """Track table merging AIS (MAVLink and NMEA) and external tracks; see the module doc.

    Parameters
    ----------
    frame:
        Local NED frame; may be set later with :meth:`set_frame` (no targets without one).
    stale_after_s:
        One value for all sources or a mapping per source (``ais_vessel``, ``nmea``,
        ``zenoh``); missing sources take the defaults of :data:`DEFAULT_STALE_AFTER_S`.
    own_mmsi:
        MMSIs of the own ship (never targets while they agree with the own ship).
    learn_own_mmsi:
        Add the MMSI of a ``!xxVDO`` report that agrees with the own ship to ``own_mmsi``.
    ellipse_min_ratio:
        ``length / beam`` from which a target is an ellipse.
    max_tracks:
        Bound on entries; eviction far and stale first (see the module doc).
    static_keep_s:
        How long static data of a vessel with no current kinematics are kept in its entry.
    max_range_m:
        Tracks farther than this from the frame origin are not targets (flat-earth frame);
        ``None`` = no limit.
    antenna_offset:
        Shift AIS positions from the antenna to the hull centre when dimensions are known.
    future_tolerance_s:
        A report dated more than this after ``now_s`` is ignored (the clock went backwards,
        e.g. an autopilot reboot: call :meth:`reset`); an external stamp more than this ahead
        of the wall clock is rejected.
    source_priority:
        The sources, highest priority first.
    fusion_gate_m, fusion_gate_mps:
        Disagreement gates between two sources of one identity.
    own_ship_gate_m, own_ship_gate_mps:
        Agreement gates of an own-ship report with the autopilot's own-ship state.
    admit_range_m:
        Reports farther than this from the own ship (else the frame origin) are not admitted;
        ``None`` = no limit.  :meth:`admits` is the same test as a position gate for
        :class:`protocols.nmea.AisIngest` (a far report is then not even decoded).
    new_tracks_per_s, min_report_interval_s, rate_burst_s:
        Per-source rate limits (mappings per source, defaults in this module).
    max_target_speed_mps:
        Reports faster than this are implausible (default 50 kn).
    anchor_swing_m:
        Radius added to a vessel at anchor (its swing circle).
    uncertainty_growth_mps, uncertainty_grace_s, uncertainty_max_m:
        Growth of a track's safety region with its age.
    lost_hold_max_s:
        A lost threat is held at most this long after its last report.
    stale_by_class:
        An AIS report of a class B vessel (every 30 s) is used up to 3 min, one at anchor /
        moored at <= 3 kn or of a class B vessel at <= 2 kn (every 3 min) up to 18 min (IEC 62388
        lost-target times) when that is longer than ``stale_after_s``; its uncertainty grows
        after its reporting interval instead of ``uncertainty_grace_s``.
    manoeuvre_turn_deg:
        An AIS vessel whose recent reports show her altering course or speed may alter by this
        much more: her region grows from the report time (:mod:`service.tracktable.manoeuvre`);
        0 = off.
    """


__all__ = ["TrackTable", "TrackView", "within_range", "DEFAULT_STALE_AFTER_S", "SOURCES", "KNOT_MPS", "REJECT_KEYS"]
