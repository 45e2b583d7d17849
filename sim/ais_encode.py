"""AIS output of the plant (pure): NMEA 0183 !AIVDM sentences and MAVLink AIS_VESSEL field dicts.

* Class A targets: message 1 (or 3) position reports and message 5 static/voyage data (two-part,
  with a sequential message id 0-9 per talker).
* Class B targets: message 18 position reports and message 24 part A (name) / part B (type,
  callsign, dimensions) static data.
* "Not available" values per ITU-R M.1371-5: ROT -128, SOG 102.3 kn, COG 360, heading 511, time stamp
  60, longitude 181, latitude 91, IMO 0, ETA month 0 / day 0 / hour 24 / minute 60, draught 0,
  ship type 0, empty text.  Our targets always have position, SOG and COG; the true heading is
  reported as the course (kinematic targets have no sideslip) unless ``heading_available=False``.
* :func:`ais_vessel_fields` builds the MAVLink ``AIS_VESSEL`` message's fields (MMSI, lat/lon degE7,
  COG/heading cdeg, velocity cm/s, turn rate cdeg/s, dimensions, type, callsign, name, tslc, and the
  ``AIS_FLAGS_*`` bits), ready for ``MAVLink_ais_vessel_message(**fields)``.
* :class:`AisSchedule` decides which reports are due at sim time ``t`` with ITU-R M.1371-5 Table 1
  reporting intervals: class A under way 10 s (0-14 kn), 6 s (14-23 kn), 2 s (> 23 kn), a third
  of that (2 s above 14 kn) while changing course (simplified to |ROT| > 0.5 deg/s), 3 min at anchor / moored
  when slower than 3 kn; static data every 6 min.  Class B "CS": 30 s above 2 kn, 3 min below;
  static (24A + 24B) every 6 min.  The first static report goes out with the first position report
  (a station coming on air), each station's phase is staggered deterministically from its MMSI.
  Optional Gaussian position noise (metres, from a seeded ``numpy.random.Generator``) and dropped
  reports (probability per report, same generator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pyais import encode_dict

from protocols.geo import LocalFrame, deg_to_e7

MPS_TO_KN = 3600.0 / 1852.0

# AIS "not available" values (ITU-R M.1371-5)
ROT_NA = -128
SOG_NA_KN = 102.3
COG_NA_DEG = 360.0
HEADING_NA = 511
SECOND_NA = 60
LON_NA = 181.0
LAT_NA = 91.0

# MAVLink AIS_FLAGS (common.xml)
AIS_FLAGS_POSITION_ACCURACY = 1
AIS_FLAGS_VALID_COG = 2
AIS_FLAGS_VALID_VELOCITY = 4
AIS_FLAGS_HIGH_VELOCITY = 8
AIS_FLAGS_VALID_TURN_RATE = 16
AIS_FLAGS_TURN_RATE_SIGN_ONLY = 32
AIS_FLAGS_VALID_DIMENSIONS = 64
AIS_FLAGS_LARGE_BOW_DIMENSION = 128
AIS_FLAGS_LARGE_STERN_DIMENSION = 256
AIS_FLAGS_LARGE_PORT_DIMENSION = 512
AIS_FLAGS_LARGE_STARBOARD_DIMENSION = 1024
AIS_FLAGS_VALID_CALLSIGN = 2048
AIS_FLAGS_VALID_NAME = 4096

MAV_COG_NA_CDEG = 36000
MAV_HEADING_NA_CDEG = 36000
MAV_VELOCITY_NA_CMS = 65535


def dimensions_m(length_m: float, beam_m: float) -> tuple[int, int, int, int]:
    """(to_bow, to_stern, to_port, to_starboard) in whole metres, antenna amidships (assumed),
    clipped to the AIS field ranges (511, 511, 63, 63); 0 = not available."""
    if not (length_m > 0.0 and beam_m > 0.0):
        return 0, 0, 0, 0
    bow = max(1, int(round(length_m / 2.0)))
    stern = max(1, int(round(length_m)) - bow)
    port = max(1, int(round(beam_m / 2.0)))
    stbd = max(1, int(round(beam_m)) - port)
    return min(bow, 511), min(stern, 511), min(port, 63), min(stbd, 63)


def _rot_deg_per_min(turn_rate_rps: float | None) -> float:
    if turn_rate_rps is None:
        return ROT_NA
    v = math.degrees(turn_rate_rps) * 60.0
    return max(-708.0, min(708.0, v))


def _tenths(x: float) -> float:
    """Round to the 0.1 resolution of the SOG/COG fields (pyais truncates ``int(x * 10)``: pass a value
    just above the rounded tenth so truncation yields the rounded integer)."""
    return (round(x * 10.0) + 1e-6) / 10.0


def _clean_text(s: str, n: int) -> str:
    allowed = set(" !\"#$%&'()*+,-./0123456789:;<=>?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_")
    return "".join(ch for ch in s.upper() if ch in allowed)[:n]


@dataclass(frozen=True, slots=True)
class AisReport:
    """One due report: its NMEA sentences and (for position reports) the AIS_VESSEL fields."""

    t_s: float
    mmsi: int
    kind: str               # "position" | "static"
    msg_type: int           # 1, 3, 5, 18 or 24
    sentences: tuple[str, ...]
    mavlink: dict[str, Any] | None = None


class _SeqIds:
    """Sequential message identifiers 0-9 for multi-sentence messages."""

    def __init__(self) -> None:
        self._n = 0

    def next(self) -> int:
        v = self._n
        self._n = (self._n + 1) % 10
        return v


_DEFAULT_SEQ = _SeqIds()


def _latlon(state: Any, frame: LocalFrame, noise_ne_m: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
    return frame.to_geodetic(state.north_m + noise_ne_m[0], state.east_m + noise_ne_m[1])


def position_sentences(state: Any, frame: LocalFrame, t_s: float = 0.0, *, msg_type: int | None = None,
                       noise_ne_m: tuple[float, float] = (0.0, 0.0), heading_available: bool = True,
                       talker_id: str = "AI", channel: str = "A") -> list[str]:
    """Position report of ``state`` (a :class:`sim.traffic.TargetState`-like object): type 1/3 for
    class A (default 1), type 18 for class B."""
    lat, lon = _latlon(state, frame, noise_ne_m)
    sog_kn = _tenths(min(state.speed_mps * MPS_TO_KN, 102.2))
    cog = round(math.degrees(state.course_rad) % 360.0, 1) % 360.0
    cog = _tenths(cog) if cog < 359.95 else 0.0
    hdg = int(round(math.degrees(state.heading_rad))) % 360 if heading_available else HEADING_NA
    second = int(t_s) % 60 if t_s >= 0 else SECOND_NA
    if state.ais_class == "B":
        data = {"msg_type": 18, "mmsi": state.mmsi, "speed": sog_kn, "accuracy": 0, "lon": lon, "lat": lat,
                "course": cog, "heading": hdg, "second": second, "cs": 1, "display": 0, "dsc": 1, "band": 1,
                "msg22": 1, "assigned": 0, "raim": 0, "radio": 0}
    else:
        mt = msg_type or 1
        if mt not in (1, 2, 3):
            raise ValueError("class A position reports are message types 1, 2 or 3")
        data = {"msg_type": mt, "mmsi": state.mmsi, "status": getattr(state, "nav_status", 0),
                "turn": _rot_deg_per_min(getattr(state, "turn_rate_rps", None)), "speed": sog_kn,
                "accuracy": 0, "lon": lon, "lat": lat, "course": cog, "heading": hdg, "second": second,
                "maneuver": 0, "raim": 0, "radio": 0}
    return encode_dict(data, talker_id=talker_id, sentence_type="VDM", radio_channel=channel)


def static_sentences(state: Any, *, seq: _SeqIds | None = None, talker_id: str = "AI",
                     channel: str = "A") -> list[str]:
    """Static data: type 5 (two sentences, sequential id) for class A; 24A + 24B for class B."""
    seq = seq or _DEFAULT_SEQ
    bow, stern, port, stbd = dimensions_m(state.length_m, state.beam_m)
    name = _clean_text(state.name, 20)
    callsign = _clean_text(getattr(state, "callsign", ""), 7)
    ship_type = int(getattr(state, "ship_type", 0))
    if state.ais_class == "B":
        a = encode_dict({"msg_type": 24, "mmsi": state.mmsi, "partno": 0, "shipname": name},
                        talker_id=talker_id, sentence_type="VDM", radio_channel=channel)
        b = encode_dict({"msg_type": 24, "mmsi": state.mmsi, "partno": 1, "ship_type": ship_type,
                         "vendorid": "USVSIM", "callsign": callsign, "to_bow": bow, "to_stern": stern,
                         "to_port": port, "to_starboard": stbd},
                        talker_id=talker_id, sentence_type="VDM", radio_channel=channel)
        return a + b
    data = {"msg_type": 5, "mmsi": state.mmsi, "ais_version": 0, "imo": 0, "callsign": callsign,
            "shipname": name, "ship_type": ship_type, "to_bow": bow, "to_stern": stern, "to_port": port,
            "to_starboard": stbd, "epfd": 1, "month": 0, "day": 0, "hour": 24, "minute": 60,
            "draught": 0, "destination": "", "dte": 0}
    return encode_dict(data, talker_id=talker_id, sentence_type="VDM", radio_channel=channel, seq_id=seq.next())


def ais_vessel_fields(state: Any, frame: LocalFrame, *, tslc_s: float = 0.0,
                      noise_ne_m: tuple[float, float] = (0.0, 0.0)) -> dict[str, Any]:
    """Fields of MAVLink AIS_VESSEL (#301) for ``state`` (units per the MAVLink spec)."""
    lat, lon = _latlon(state, frame, noise_ne_m)
    flags = AIS_FLAGS_VALID_COG | AIS_FLAGS_VALID_VELOCITY | AIS_FLAGS_VALID_TURN_RATE
    vel_cms = int(round(state.speed_mps * 100.0))
    if state.speed_mps > 52.5765:
        flags |= AIS_FLAGS_HIGH_VELOCITY
    vel_cms = min(vel_cms, 65534)
    rot_cdegs = math.degrees(getattr(state, "turn_rate_rps", 0.0)) * 100.0
    if abs(rot_cdegs) > 127.0:
        flags |= AIS_FLAGS_TURN_RATE_SIGN_ONLY
    rot = int(max(-127, min(127, round(rot_cdegs))))
    bow, stern, port, stbd = dimensions_m(state.length_m, state.beam_m)
    if state.length_m > 0 and state.beam_m > 0:
        flags |= AIS_FLAGS_VALID_DIMENSIONS
        lb = state.length_m / 2.0
        if lb > 511:
            flags |= AIS_FLAGS_LARGE_BOW_DIMENSION | AIS_FLAGS_LARGE_STERN_DIMENSION
        if state.beam_m / 2.0 > 63:
            flags |= AIS_FLAGS_LARGE_PORT_DIMENSION | AIS_FLAGS_LARGE_STARBOARD_DIMENSION
    callsign = _clean_text(getattr(state, "callsign", ""), 7)
    name = _clean_text(state.name, 20)
    if callsign:
        flags |= AIS_FLAGS_VALID_CALLSIGN
    if name:
        flags |= AIS_FLAGS_VALID_NAME
    return {
        "MMSI": int(state.mmsi),
        "lat": deg_to_e7(lat),
        "lon": deg_to_e7(lon),
        "COG": int(round(math.degrees(state.course_rad) * 100.0)) % 36000,
        "heading": int(round(math.degrees(state.heading_rad) * 100.0)) % 36000,
        "velocity": vel_cms,
        "turn_rate": rot,
        "navigational_status": int(getattr(state, "nav_status", 0)),
        "type": int(getattr(state, "ship_type", 0)),
        "dimension_bow": bow,
        "dimension_stern": stern,
        "dimension_port": port,
        "dimension_starboard": stbd,
        "callsign": callsign.encode("ascii"),
        "name": name.encode("ascii"),
        "tslc": int(max(0, min(65535, round(tslc_s)))),
        "flags": flags,
    }


def position_interval_s(state: Any) -> float:
    """ITU-R M.1371-5 Table 1 reporting interval for ``state``'s class, speed and turn rate."""
    sog_kn = state.speed_mps * MPS_TO_KN
    turning = abs(math.degrees(getattr(state, "turn_rate_rps", 0.0))) > 0.5
    if state.ais_class == "B":
        return 30.0 if sog_kn > 2.0 else 180.0
    if getattr(state, "nav_status", 0) in (1, 5) and sog_kn <= 3.0:   # at anchor / moored
        return 180.0
    if sog_kn > 23.0:
        return 2.0
    if sog_kn > 14.0:
        return 2.0 if turning else 6.0
    return 10.0 / 3.0 if turning else 10.0


STATIC_INTERVAL_S = 360.0


@dataclass(slots=True)
class _Station:
    next_pos_s: float
    next_static_s: float
    last_pos_s: float | None = None


class AisSchedule:
    """Which AIS reports are due at sim time ``t`` (pure; deterministic for a seeded generator).

    ``due(t_s, states)`` returns the :class:`AisReport` list due since the last call, each position
    report carrying both its NMEA sentences and its AIS_VESSEL fields.  ``noise_m`` is the standard
    deviation of Gaussian position noise per axis; ``drop_prob`` the probability that a due report is
    lost (its slot passes)."""

    def __init__(self, frame: LocalFrame, *, rng: np.random.Generator | None = None, noise_m: float = 0.0,
                 drop_prob: float = 0.0, class_a_msg_type: int = 1) -> None:
        if not (0.0 <= drop_prob <= 1.0):
            raise ValueError("drop_prob must be in [0, 1]")
        if noise_m < 0.0:
            raise ValueError("noise_m must be >= 0")
        self.frame = frame
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.noise_m = float(noise_m)
        self.drop_prob = float(drop_prob)
        self.class_a_msg_type = class_a_msg_type
        self._stations: dict[int, _Station] = {}
        self._seq = _SeqIds()
        self.sent = 0
        self.dropped = 0
        self.next_due_s = -math.inf  # earliest time anything can be due (for cheap polling)

    @property
    def station_count(self) -> int:
        """Number of stations (MMSIs) the schedule has seen."""
        return len(self._stations)

    def _noise(self) -> tuple[float, float]:
        if self.noise_m <= 0.0:
            return (0.0, 0.0)
        d = self.rng.normal(0.0, self.noise_m, 2)
        return (float(d[0]), float(d[1]))

    def _lost(self) -> bool:
        if self.drop_prob <= 0.0:
            return False
        if self.rng.random() < self.drop_prob:
            self.dropped += 1
            return True
        return False

    def due(self, t_s: float, states: list[Any]) -> list[AisReport]:
        out: list[AisReport] = []
        for s in states:
            st = self._stations.get(s.mmsi)
            if st is None:
                phase = (s.mmsi % 997) / 997.0 * min(position_interval_s(s), 10.0)
                st = _Station(next_pos_s=t_s + phase, next_static_s=t_s + phase)
                self._stations[s.mmsi] = st
            if t_s + 1e-9 >= st.next_pos_s:
                st.next_pos_s = max(st.next_pos_s + position_interval_s(s), t_s)
                if not self._lost():
                    nz = self._noise()
                    tslc = 0.0 if st.last_pos_s is None else t_s - st.last_pos_s
                    st.last_pos_s = t_s
                    sent = position_sentences(s, self.frame, t_s, msg_type=self.class_a_msg_type, noise_ne_m=nz)
                    out.append(AisReport(t_s, s.mmsi, "position", 18 if s.ais_class == "B" else self.class_a_msg_type,
                                         tuple(sent), ais_vessel_fields(s, self.frame, tslc_s=0.0, noise_ne_m=nz)))
                    self.sent += 1
            if t_s + 1e-9 >= st.next_static_s:
                st.next_static_s = st.next_static_s + STATIC_INTERVAL_S
                if not self._lost():
                    sent = static_sentences(s, seq=self._seq)
                    out.append(AisReport(t_s, s.mmsi, "static", 24 if s.ais_class == "B" else 5, tuple(sent)))
                    self.sent += 1
        self.next_due_s = min((min(st.next_pos_s, st.next_static_s) for st in self._stations.values()),
                              default=math.inf)
        return out
