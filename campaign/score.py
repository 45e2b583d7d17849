"""The evaluator: scores one run from its ground truth only (pure; numpy in, plain data out).

It judges the own ship as another vessel sees it - from the track over ground (``campaign.truth``),
never from the service's decisions or commands - so it scores any autopilot's run, ours in SITL or a
real ArduPilot's log converted to :class:`~campaign.truth.GroundTruth`.

Definitions (every threshold is a field of :class:`ScoreSettings`; the defaults and their sources):

* **Separation** centre to centre.  ``R_min`` is the scenario's safety radius (the minimum acceptable
  passing distance); a *near miss* is below ``0.8 R_min`` and a *collision* below ``0.2 R_min``: the
  ratios of the NTNU COLAV evaluation tool's defaults (r_min 1000 m, r_nm 800 m, r_col 200 m; after
  Woerner 2016, "Multi-contact protocol-constrained collision avoidance for autonomous marine
  vehicles", MIT).
* **Encounter class at first detection** (COLREGS Rules 13-15 sectors, from the own ship): at the
  *onset*, the first sample within ``detect_range_m`` (5 km: what the service sees) where the target is a *risk* of collision by
  constant-velocity CPA (``DCPA < risk_dcpa_factor x R_min`` and ``0 < TCPA < risk_tcpa_s``; a
  target that turns towards the own ship becomes one when it does).  Classes, in this order:
  *head-on* (Rule 14: each sees the other within ``head_on_deg`` of ahead - 13 deg as the NTNU tool),
  *overtaking* (Rule 13: the own ship is more than 22.5 deg abaft the target's beam, i.e. at a
  relative bearing of 112.5-247.5 deg from the target, and faster), *being overtaken* (the mirror),
  *crossing give-way* (Rule 15: the target on the own starboard side, relative bearing 0-112.5 deg),
  *crossing stand-on* (on the port side, 247.5-360 deg).
* **Course deviation** ``delta(t)`` = course over ground minus the bearing of the mission leg being
  sailed (+ = starboard), ignored while SOG < ``min_sog_mps``, after the mission is complete and
  while the boat swings onto a leg - at the start and after each waypoint - until it first lies
  within ``align_deg`` of it.  **Cross-track** ``xte(t)`` from the same leg (+ = starboard of it).
* **Alteration**: the first sample after detection (and before that target's CPA) with
  ``|delta| > alter_detect_deg`` (5 deg; the NTNU tool detects 4 deg/s); its *side* is the sign of
  that first swing and its *observed size* the largest ``|delta|`` before the swing turns back.  A
  *speed action* is SOG falling more than ``speed_detect_frac`` below its value at detection.
  Detected while the deviation is undefined (the boat swinging onto a leg, at rest, the mission
  done), both are looked for only from where it is defined again, and past the rest of the swing
  onto the leg (``_onto_the_leg``: table3 starts at rest on 090 for a 060 leg with its threats
  already risks; that turn is not its give-way alteration, nor a stop at the last waypoint a
  stand-on vessel's action).
  **Rule 8(b) readily apparent**: observed size >= ``apparent_course_deg`` (30 deg, the NTNU tool's
  delta_chi_apparent) or a speed reduction >= ``apparent_speed_frac`` (25 %).
* **Give-way** (head-on, crossing give-way, overtaking): first alteration side and size, range and
  TCPA when it started; for a crossing give-way target, whether the own ship crossed *ahead* of it
  (crossed her course line ahead of her while she made way - SOG >= ``min_sog_mps``; a vessel lying
  stopped is not crossing: ``bow_crossing_range_m``) in an encounter that came to close
  quarters (closest approach below ``close_quarters_factor x R_min``, 4 R: farther off no risk of
  collision is left for Rule 15's "avoid crossing ahead" to be about) - and, as figures, at any
  range and the earlier measure "ahead of her beam at the CPA" (``ahead_of_beam_at_cpa``), which
  also counted port-to-port passes of vessels crossing at a broad angle that never crossed her bow.
* **Stand-on** (crossing stand-on, being overtaken): *held* when no alteration and no speed action
  started before *in extremis* - TCPA <= ``in_extremis_tcpa_s`` (70 s: a 60 s window for Rule
  17(a)(ii)/(b) plus 10 s for a turn to reach 5 deg) or range <= ``in_extremis_range_factor x R_min``
  (Rule 17 gives no figure; these are ours); a stand-on vessel that acts when *another* stand-on
  vessel is in extremis has held for this one too (one manoeuvre answers the vessel that forces
  it); a **Rule 17(c) port turn** is ``delta`` below
  ``-alter_detect_deg`` between detection and CPA for a vessel crossing from port, begun after the
  onset (one already under way then was made for something else), with her on the own port side
  (relative bearing 180-360 deg) when it begins - the rule's "for a vessel on her own port side": one
  that turned the wrong way and is overtaking on the starboard quarter is not (session 15; the
  measure before it, wherever she was, is the figure ``port_turn_class_at_onset``), making way
  then (SOG >= ``min_sog_mps``: a vessel lying stopped is not crossing) - and for a vessel that
  comes to close quarters (as crossing ahead; the wider counts are figures).
* **Excursion**: a stretch with ``|xte| > excursion_xte_m``, gaps shorter than ``merge_gap_s`` merged.
  **Weaving**: three alternating swings of the course (``|delta| > weave_deg``, 15 deg, starboard <->
  port) within ``weave_window_s`` (an alteration and its return to the leg are two swings, not a weave).
* **Helm**: time with the autopilot in GUIDED (the service's helm), engagements (AUTO -> GUIDED), whether
  the run ended in GUIDED (never handed back), time from the last hand-back until back on the leg
  (``|xte| < regain_xte_m`` and ``|delta| < align_deg``).
* **Mission**: completed (the final waypoint reached); *reachable* when the planned path at the cruise
  speed takes at most ``reachable_frac`` (90 %) of the scenario's duration and the final waypoint is
  not *occupied*: within ``R_min`` of the hull (a ``length x beam`` rectangle about her reference
  point, along her course) of a vessel lying stopped (SOG < ``min_sog_mps``) at the end of the run -
  reaching it would mean breaking the safety radius (random-0-0774, -0824: a head-on vessel that
  stops with the waypoint 31.5 and 34.8 m from her hull); **path ratio** = distance sailed
  until the mission was complete / planned path length.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from campaign.truth import GroundTruth, TargetTruth
from campaign.motion import TWO_PI, _first_action, _intervals, _swings, bow_crossing_range_m, cpa_series, leg_geometry

HEAD_ON, OVERTAKING, BEING_OVERTAKEN = "head_on", "overtaking", "being_overtaken"
CROSSING_GIVE_WAY, CROSSING_STAND_ON, NO_RISK, NOT_DETECTED = (
    "crossing_give_way", "crossing_stand_on", "no_risk", "not_detected")
NOT_UNDER_WAY = "not_under_way"        # Rule 3(i): no give-way / stand-on test, separation only
#: the evaluator's own reading of "not under way" (SOG < 0.5 kn), written from Rule 3(i), not imported
NOT_UNDER_WAY_MPS = 0.25
GIVE_WAY_CLASSES = (HEAD_ON, CROSSING_GIVE_WAY, OVERTAKING)
STAND_ON_CLASSES = (CROSSING_STAND_ON, BEING_OVERTAKEN)


@dataclass(frozen=True)
class ScoreSettings:
    near_miss_factor: float = 0.8          # x R_min (NTNU tool: r_nm / r_min = 800 / 1000)
    collision_factor: float = 0.2          # x R_min (NTNU tool: r_col / r_min = 200 / 1000)
    margin_factor: float = 1.2             # the campaign's "separation >= 1.2 R" figure
    detect_range_m: float = 5000.0         # = the service's tracks.max_range_m: what it can see
    risk_dcpa_factor: float = 2.0          # x R_min
    risk_tcpa_s: float = 600.0
    head_on_deg: float = 13.0              # NTNU tool alpha_critical_14
    abaft_deg: float = 112.5               # Rule 13: 22.5 deg abaft the beam
    min_sog_mps: float = 0.5
    align_deg: float = 10.0
    alter_detect_deg: float = 5.0
    speed_detect_frac: float = 0.10
    apparent_course_deg: float = 30.0      # Rule 8(b); NTNU tool delta_chi_apparent
    apparent_speed_frac: float = 0.25
    in_extremis_tcpa_s: float = 70.0     # 60 s (Rule 17(a)(ii) window) + 10 s for a turn to show
    in_extremis_range_factor: float = 3.0  # x R_min
    excursion_xte_m: float = 10.0
    merge_gap_s: float = 10.0
    weave_deg: float = 15.0
    weave_window_s: float = 120.0
    regain_xte_m: float = 10.0
    reachable_frac: float = 0.9
    separate_encounter_s: float = 60.0     # risk CPAs closer in time than this are one encounter
    close_quarters_factor: float = 4.0     # x R_min: crossing a give-way target's bow farther off is no
                                           # breach of Rule 15 (no risk of collision is left to avoid)


@dataclass
class TargetScore:
    name: str
    mmsi: int
    min_separation_m: float
    t_min_separation_s: float
    below_radius: bool
    near_miss: bool
    collision: bool
    encounter: str
    risk: bool
    t_detect_s: float | None
    dcpa_detect_m: float | None
    tcpa_detect_s: float | None
    t_cpa_s: float
    action: str = "none"                   # "course" | "speed" | "none"
    first_side: str | None = None          # "starboard" | "port"
    observed_alteration_deg: float | None = None
    speed_reduction_frac: float | None = None
    apparent: bool | None = None
    t_action_s: float | None = None
    range_at_action_m: float | None = None
    tcpa_at_action_s: float | None = None
    crossed_ahead: bool | None = None       # her bow crossed, close quarters (< close_quarters_factor x R)
    crossed_ahead_any: bool | None = None   # her bow crossed, at any range
    bow_crossing_range_m: float | None = None   # the range when the own ship crossed her bow
    ahead_of_beam_at_cpa: bool | None = None    # the earlier measure: ahead of her beam at the CPA, close
    held_until_extremis: bool | None = None
    port_turn: bool | None = None           # a port alteration begun after the onset with her on the own
                                            # port side then, close quarters
    port_turn_class_at_onset: bool | None = None   # ... wherever she was then (the measure to session 14)
    port_turn_after_onset: bool | None = None   # ... at any range
    port_turn_any: bool | None = None       # ... or one already under way at the onset


@dataclass
class RunScore:
    name: str
    duration_s: float
    safety_radius_m: float
    min_separation_m: float
    below_radius: bool
    below_margin: bool
    near_miss: bool
    collision: bool
    targets: list[TargetScore]
    excursions: int
    separate_encounters: int
    max_deviation_deg: float
    side_reversals: int
    weaving: bool
    guided_s: float
    engagements: int
    never_handed_back: bool
    regain_s: float | None
    mission_reachable: bool
    mission_completed: bool
    t_mission_complete_s: float | None
    path_ratio: float | None
    flags: list[str] = field(default_factory=list)
    waypoint_occupied_by: str | None = None   # a vessel stopped within R_min of the final waypoint

    def to_dict(self) -> dict:
        return _clean(asdict(self))


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        x = float(o)
        return round(x, 3) if math.isfinite(x) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def classify(own_course: float, own_speed: float, tg_bearing: float, tg_course: float, tg_speed: float,
             s: ScoreSettings = ScoreSettings()) -> str:
    """COLREGS encounter class of a target, from the own ship (Rules 13-15 sectors; radians)."""
    if tg_speed < NOT_UNDER_WAY_MPS:
        return NOT_UNDER_WAY                                                  # Rule 3(i)
    rel = float(np.degrees((tg_bearing - own_course) % TWO_PI))            # target seen from own
    back = float(np.degrees((tg_bearing + math.pi - tg_course) % TWO_PI))    # own seen from target
    ahead = lambda x: min(x, 360.0 - x)                                      # noqa: E731
    if ahead(rel) < s.head_on_deg and ahead(back) < s.head_on_deg:
        return HEAD_ON                                                        # Rule 14
    lo, hi = s.abaft_deg, 360.0 - s.abaft_deg
    if lo < back < hi and own_speed > tg_speed:
        return OVERTAKING                                                     # Rule 13: we overtake
    if lo < rel < hi and tg_speed > own_speed:
        return BEING_OVERTAKEN
    return CROSSING_GIVE_WAY if rel < 180.0 else CROSSING_STAND_ON             # Rule 15


def score_run(gt: GroundTruth, s: ScoreSettings = ScoreSettings()) -> RunScore:
    t = gt.t_s
    R = gt.safety_radius_m
    leg, xte, dev = leg_geometry(gt, s)
    targets: list[TargetScore] = []
    series = []
    for tg in gt.targets:
        rng, tcpa, dcpa = cpa_series(gt, tg)
        series.append((rng, tcpa))
        i_min = int(np.argmin(rng))
        dmin = float(rng[i_min])
        ts = TargetScore(tg.name, tg.mmsi, dmin, float(t[i_min]), dmin < R, dmin < s.near_miss_factor * R,
                         dmin < s.collision_factor * R, NOT_DETECTED, False, None, None, None, float(t[i_min]))
        seen = rng <= s.detect_range_m
        risky = seen & (dcpa < s.risk_dcpa_factor * R) & (tcpa > 0.0) & (tcpa < s.risk_tcpa_s)
        det = np.flatnonzero(risky)
        if not det.size:
            det = np.flatnonzero(seen)
        if det.size:
            i0 = int(det[0])
            ts.t_detect_s, ts.dcpa_detect_m, ts.tcpa_detect_s = float(t[i0]), float(dcpa[i0]), float(tcpa[i0])
            ts.risk = bool(risky[i0])
            brg = math.atan2(tg.east_m[i0] - gt.east_m[i0], tg.north_m[i0] - gt.north_m[i0])
            ts.encounter = classify(float(gt.cog_rad[i0]), float(gt.sog_mps[i0]), brg,
                                    float(tg.course_rad[i0]), float(tg.speed_mps[i0]), s) if ts.risk else NO_RISK
            if ts.risk:
                _judge(gt, s, tg, ts, dev, rng, tcpa, i0, i_min)
        targets.append(ts)
    _held_for_another(gt, s, targets, series)
    dmin_all = min((x.min_separation_m for x in targets), default=math.inf)
    exc = _intervals(np.abs(xte) > s.excursion_xte_m, t, s.merge_gap_s)
    cpas = sorted(x.t_cpa_s for x in targets if x.risk)
    separate = 0
    last = -math.inf
    for c in cpas:
        if c - last > s.separate_encounter_s:
            separate += 1
        last = c
    swings = _swings(dev, t, math.radians(s.weave_deg))
    reversals = max(0, len(swings) - 1)
    weaving = any(swings[k + 2][0] - swings[k][0] <= s.weave_window_s for k in range(len(swings) - 2))
    guided = np.array([m == "GUIDED" for m in gt.mode], bool)
    dt = np.diff(t, append=t[-1]) if len(t) else np.zeros(0)
    engagements = int(np.sum(guided[1:] & ~guided[:-1])) + int(bool(guided[0])) if len(guided) else 0
    never_back = bool(len(guided) and guided[-1] and engagements)
    regain = None
    if engagements and not never_back:
        i_back = int(np.flatnonzero(guided)[-1]) + 1
        ok = np.flatnonzero((np.abs(xte[i_back:]) < s.regain_xte_m)
                            & (np.abs(np.nan_to_num(dev[i_back:], nan=0.0)) < math.radians(s.align_deg)))
        regain = float(t[i_back + int(ok[0])] - t[i_back]) if ok.size else None
    wps = np.asarray(gt.waypoints, float)
    planned = float(np.sum(np.hypot(*np.diff(wps, axis=0).T))) if len(wps) > 1 else 0.0
    occupied = occupied_by(gt, s)
    reachable = planned > 0 and planned / max(gt.cruise_speed_mps, 1e-6) <= s.reachable_frac * gt.duration_s \
        and occupied is None
    done = gt.t_mission_complete_s
    path_ratio = None
    if done is not None and planned > 0:
        k = int(np.searchsorted(t, done, side="right"))
        seg = np.hypot(np.diff(gt.north_m[:k + 1]), np.diff(gt.east_m[:k + 1]))
        path_ratio = float(np.sum(seg) / planned)
    maxdev = float(np.degrees(np.nanmax(np.abs(dev)))) if np.any(np.isfinite(dev)) else 0.0
    rs = RunScore(gt.name, float(gt.duration_s), R, dmin_all, dmin_all < R, dmin_all < s.margin_factor * R,
                  dmin_all < s.near_miss_factor * R, dmin_all < s.collision_factor * R, targets, len(exc),
                  separate, maxdev, reversals, bool(weaving), float(np.sum(dt[guided])), engagements,
                  never_back, regain, bool(reachable), done is not None, done, path_ratio)
    rs.waypoint_occupied_by = occupied
    rs.flags = run_flags(rs)
    return rs


def hull_distance_m(tg: TargetTruth, i: int, north_m: float, east_m: float) -> float:
    """Distance from a point to her hull at sample ``i``: a ``length x beam`` rectangle centred on her
    reference point and lying along her course over ground (0 inside it)."""
    dn, de = north_m - float(tg.north_m[i]), east_m - float(tg.east_m[i])
    c = float(tg.course_rad[i])
    along = dn * math.cos(c) + de * math.sin(c)
    across = -dn * math.sin(c) + de * math.cos(c)
    return math.hypot(max(abs(along) - tg.length_m / 2.0, 0.0), max(abs(across) - tg.beam_m / 2.0, 0.0))


def occupied_by(gt: GroundTruth, s: ScoreSettings = ScoreSettings()) -> str | None:
    """The name of a vessel lying stopped at the end of the run with the final waypoint within
    ``R_min`` of her hull (it cannot be reached without breaking the safety radius), else None."""
    if len(gt.waypoints) < 2 or not len(gt.t_s):
        return None
    wn, we = gt.waypoints[-1]
    for tg in gt.targets:
        if float(tg.speed_mps[-1]) < s.min_sog_mps and \
                hull_distance_m(tg, len(tg.north_m) - 1, wn, we) < gt.safety_radius_m:
            return tg.name
    return None


def _judge(gt, s, tg, ts: TargetScore, dev, rng, tcpa, i0: int, i_cpa: int) -> None:
    R = gt.safety_radius_m
    i1 = max(i0, i_cpa)
    kind, k, side, size, sred = _first_action(gt, s, dev, i0, i1)
    ts.action, ts.first_side, ts.speed_reduction_frac = kind, side, sred
    ts.observed_alteration_deg = size if kind == "course" else None
    if k is not None:
        ts.t_action_s, ts.range_at_action_m, ts.tcpa_at_action_s = float(gt.t_s[k]), float(rng[k]), float(tcpa[k])
        ts.apparent = bool((kind == "course" and size >= s.apparent_course_deg)
                           or (sred is not None and sred >= s.apparent_speed_frac))
    if ts.encounter == CROSSING_GIVE_WAY:
        ahead = (gt.north_m[i_cpa] - tg.north_m[i_cpa]) * math.cos(tg.course_rad[i_cpa]) + \
                (gt.east_m[i_cpa] - tg.east_m[i_cpa]) * math.sin(tg.course_rad[i_cpa])
        close = ts.min_separation_m < s.close_quarters_factor * R
        ts.ahead_of_beam_at_cpa = bool(ahead > 0.0 and close)
        bcr = bow_crossing_range_m(gt, tg, i0, s.min_sog_mps)       # (while she makes way)
        ts.bow_crossing_range_m = bcr
        ts.crossed_ahead_any = bcr is not None
        ts.crossed_ahead = bool(bcr is not None and close)
    if ts.encounter in STAND_ON_CLASSES:
        if k is None:
            ts.held_until_extremis = True
        else:
            ts.held_until_extremis = bool(tcpa[k] <= s.in_extremis_tcpa_s
                                          or rng[k] <= s.in_extremis_range_factor * R)
    if ts.encounter == CROSSING_STAND_ON:
        seg = dev[i0:i1 + 1]
        port = np.isfinite(seg) & (np.nan_to_num(seg) < -math.radians(s.alter_detect_deg))
        ts.port_turn_any = bool(np.any(port))
        # a port alteration already under way at the onset was made for something else (the onset is
        # often that alteration bringing this vessel into a risk): only one that starts after it counts
        off = 0
        if port.size and port[0]:
            off = int(np.argmax(~port)) if (~port).any() else port.size
            port = port[off:]
        ts.port_turn_after_onset = bool(np.any(port))
        # ... and, as Rule 15's crossing ahead, at close quarters: a return to the leg (a port swing
        # after a starboard alteration) with the vessel 2.7 km off is no port turn *for* her
        close = ts.min_separation_m < s.close_quarters_factor * R
        ts.port_turn_class_at_onset = ts.port_turn_after_onset and close
        # ... for "a vessel on her own port side" (Rule 17(c)): she is on it when the port swing begins
        # (one that turned the wrong way and is overtaking on the starboard quarter is not: random-0-0153)
        starts = i0 + off + np.flatnonzero(port & ~np.r_[False, port[:-1]])
        # ... and while she makes way: with a vessel lying stopped there is no crossing (Rule 17(c) is
        # "in a crossing situation", between two vessels under way), only an obstacle to pass clear of
        ts.port_turn = close and any(_on_port_side(gt, tg, int(k)) and float(tg.speed_mps[int(k)]) >= s.min_sog_mps
                                     for k in starts)


def _on_port_side(gt: GroundTruth, tg: TargetTruth, i: int) -> bool:
    """She bears 180-360 deg relative to the own ship's course over ground at sample ``i``."""
    brg = math.atan2(tg.east_m[i] - gt.east_m[i], tg.north_m[i] - gt.north_m[i])
    return (brg - float(gt.cog_rad[i])) % TWO_PI > math.pi


def _in_extremis(s: ScoreSettings, R: float, rng: np.ndarray, tcpa: np.ndarray) -> np.ndarray:
    return ((tcpa > 0.0) & (tcpa <= s.in_extremis_tcpa_s)) | (rng <= s.in_extremis_range_factor * R)


def _held_for_another(gt, s: ScoreSettings, targets: list[TargetScore], series: list) -> None:
    """A stand-on vessel that acts because *another* stand-on vessel is in extremis (Rule 17(a)(ii)/(b))
    has held on for this one too: one manoeuvre answers the vessel that forces it.  A stand-on
    target whose first action found some other risk stand-on target in extremis counts as held."""
    R = gt.safety_radius_m
    for ts in targets:
        if ts.held_until_extremis is not False or ts.t_action_s is None:
            continue
        k = int(np.searchsorted(gt.t_s, ts.t_action_s))
        for other, (rng, tcpa) in zip(targets, series):
            if other is ts or not other.risk or other.encounter not in STAND_ON_CLASSES:
                continue
            if other.t_detect_s is not None and other.t_detect_s <= ts.t_action_s \
                    and bool(_in_extremis(s, R, rng[k:k + 1], tcpa[k:k + 1])[0]):
                ts.held_until_extremis = True
                break


def run_flags(rs: RunScore) -> list[str]:
    """Short names of what went wrong in a run (empty = a clean run)."""
    f = []
    if rs.collision:
        f.append("collision")
    elif rs.near_miss:
        f.append("near_miss")
    elif rs.below_radius:
        f.append("below_radius")
    elif rs.below_margin:
        f.append("below_1.2R")
    if rs.weaving:
        f.append("weaving")
    if rs.separate_encounters and rs.excursions > rs.separate_encounters:
        f.append("extra_excursions")
    if rs.never_handed_back:
        f.append("never_handed_back")
    if rs.mission_reachable and not rs.mission_completed:
        f.append("mission_not_completed")
    if rs.waypoint_occupied_by is not None:
        f.append("waypoint_occupied")
    risk = [tg for tg in rs.targets if tg.risk]
    pure_stand_on = bool(risk) and all(tg.encounter in STAND_ON_CLASSES for tg in risk)
    for tg in rs.targets:
        if tg.encounter in (HEAD_ON, CROSSING_GIVE_WAY) and tg.action == "course" and tg.first_side == "port":
            f.append("give_way_port_turn")
        if tg.crossed_ahead:
            f.append("crossed_ahead")
        if tg.port_turn:
            f.append("rule17c_port_turn")
        if tg.held_until_extremis is False and pure_stand_on:   # (with a give-way target too, it must act)
            f.append("stand_on_not_held")
    return sorted(set(f))


def severity(run: dict) -> float:
    """Sort key for the report: the worst runs first (separation deficit dominates)."""
    r = run.get("safety_radius_m") or 1.0
    d = run.get("min_separation_m")
    d = r * 10 if d is None else d
    return max(0.0, 1.2 - d / r) * 100.0 + len(run.get("flags", []))


__all__ = ["ScoreSettings", "RunScore", "TargetScore", "score_run", "classify", "leg_geometry", "run_flags",
           "severity", "GIVE_WAY_CLASSES", "STAND_ON_CLASSES"]
