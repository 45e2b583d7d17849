"""A seeded synthetic national AIS feed (issue 10, build 2): NMEA 0183 with NMEA 4.0 tag-block times.

No national AIS log may be redistributed with the project (``tests/data/ais`` holds only small MIT /
Apache-2.0 samples), so this makes one with the density and the quirks of the feed of finding 8:

* ``vessels`` MMSIs (default 2,000) around an own ship sailing ``own_course_deg`` at ``own_speed_mps``
  from the frame origin: ``in_range`` of them (default 40) within ``range_m`` (5 km) of its mid-run
  position, ``ring`` (default 60) 5-8 km away (they cross into and out of the range), the rest
  ``far_min_m``-``far_max_m`` (8-250 km) away, beyond ``tracks.max_range_m``;
* class A (65 %) and class B "CS" (35 %), each at its ITU-R M.1371-5 Table 1 reporting interval
  (``sim.ais_encode.position_interval_s``): class A at anchor / moored 3 min, under way 10 s (0-14 kn, 63 %),
  6 s (14-23 kn), 2 s (> 23 kn); class B 30 s (> 2 kn), 3 min (slower); static data (type 5 for class
  A, 24A + 24B for class B, with the four dimensions) every 6 min, each station at its own phase
  (a receiver coming on air has not yet heard most names);
* at anchor (status 1) / moored (5) with SOG noise (0-0.6 kn, random COG); a few "moored" vessels that
  sail at 3-16 kn (their status was never updated); a few with SOG and/or COG "not available"
  (102.3 kn, 360 deg; heading 511 for some), that still move;
* straight tracks at constant velocity (truth: :meth:`Feed.positions`); reports carry the GNSS
  antenna's position, SOG/COG at the AIS resolution;
* ~150 reports/s in all (``Feed.reports_per_s``); every sentence prefixed with a tag block
  ``\\s:NATFEED,c:<ms>*hh\\`` so ``usv-colav replay`` (``campaign/nmea_replay.py``) paces it.

The sentences come from the plant's encoder (``sim.ais_encode``, pyais); not-available SOG/COG is
encoded by the same call with the M.1371 not-available values.  Randomness from one
``numpy.random.Generator`` (``seed``): the same seed gives the same log.

CLI: ``python -m bench.national_feed OUT.nmea [--seconds 300] [--seed 1] [--lat 57.7 --lon 11.6]``
then ``usv-colav replay OUT.nmea --lat 57.7 --lon 11.6``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pyais import encode_dict

from protocols.geo import LocalFrame
from sim.ais_encode import (
    COG_NA_DEG, HEADING_NA, MPS_TO_KN, SOG_NA_KN, STATIC_INTERVAL_S, _SeqIds, _tenths, position_interval_s,
    position_sentences, static_sentences,
)

KN = 1852.0 / 3600.0
T0_UNIX = 1_765_000_000.0           # the log's first time (December 2025)
MMSI_BASE = 219_000_000              # Danish MID, like a Kattegat feed


def tag_block(t_unix: float, source: str = "NATFEED") -> str:
    """NMEA 4.0 tag block with a millisecond ``c:`` time and its checksum."""
    body = f"s:{source},c:{int(round(t_unix * 1000.0))}"
    x = 0
    for ch in body:
        x ^= ord(ch)
    return f"\\{body}*{x:02X}\\"


@dataclass
class Feed:
    """The generated log (``lines``: ``(t_s, text)`` from the first line, in time order) and the
    vessels' truth (arrays by vessel index; MMSI ``mmsi[i]``)."""

    frame: LocalFrame
    seconds: float
    own_course_rad: float
    own_speed_mps: float
    mmsi: np.ndarray
    north0_m: np.ndarray
    east0_m: np.ndarray
    v_north_mps: np.ndarray
    v_east_mps: np.ndarray
    ais_class: np.ndarray           # "A" / "B"
    nav_status: np.ndarray          # 0 under way, 1 at anchor, 5 moored, 15 not defined
    stationary: np.ndarray          # truly stationary (at anchor / moored, SOG noise only)
    sog_na: np.ndarray
    cog_na: np.ndarray
    interval_s: np.ndarray          # nominal position reporting interval
    lines: list[tuple[float, str]] = field(default_factory=list)
    reports: list[tuple[float, int, str]] = field(default_factory=list)    # (t_s, vessel index, kind)

    @property
    def reports_per_s(self) -> float:
        return len(self.reports) / self.seconds

    def own_at(self, t_s: float) -> tuple[float, float]:
        d = self.own_speed_mps * t_s
        return d * math.cos(self.own_course_rad), d * math.sin(self.own_course_rad)

    def positions(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Truth (the antenna) of every vessel at ``t_s``."""
        return self.north0_m + self.v_north_mps * t_s, self.east0_m + self.v_east_mps * t_s

    def write(self, path: Path) -> None:
        path.write_text("".join(text + "\n" for _, text in self.lines), encoding="ascii")


def _position(frame: LocalFrame, mmsi: int, cls: str, status: int, n: float, e: float, sog_kn: float,
              cog_deg: float, hdg: int, t_unix: float, sog_na: bool, cog_na: bool) -> list[str]:
    if not (sog_na or cog_na):
        st = SimpleNamespace(mmsi=mmsi, ais_class=cls, nav_status=status, turn_rate_rps=0.0, north_m=n,
                             east_m=e, speed_mps=sog_kn * KN, course_rad=math.radians(cog_deg),
                             heading_rad=math.radians(hdg % 360))
        return position_sentences(st, frame, t_unix, heading_available=hdg != HEADING_NA)
    lat, lon = frame.to_geodetic(n, e)
    speed = SOG_NA_KN if sog_na else _tenths(min(sog_kn, 102.2))
    course = COG_NA_DEG if cog_na else _tenths(round(cog_deg % 360.0, 1) % 360.0)
    common = {"mmsi": mmsi, "speed": speed, "accuracy": 0, "lon": lon, "lat": lat, "course": course,
              "heading": hdg, "second": int(t_unix) % 60, "raim": 0, "radio": 0}
    if cls == "B":
        data = {"msg_type": 18, **common, "cs": 1, "display": 0, "dsc": 1, "band": 1, "msg22": 1, "assigned": 0}
    else:
        data = {"msg_type": 1, **common, "status": status, "turn": -128, "maneuver": 0}
    return encode_dict(data, talker_id="AI", sentence_type="VDM", radio_channel="A")


def generate(*, seed: int = 1, vessels: int = 2000, seconds: float = 300.0, in_range: int = 40, ring: int = 60,
             range_m: float = 5000.0, ring_m: float = 8000.0, far_min_m: float = 8000.0,
             far_max_m: float = 250_000.0, lat_deg: float = 57.7, lon_deg: float = 11.6,
             own_course_deg: float = 0.0, own_speed_mps: float = 5.0, t0_unix: float = T0_UNIX) -> Feed:
    """The feed (see the module doc); ``seconds`` of reports."""
    if in_range + ring > vessels:
        raise ValueError("in_range + ring must not exceed vessels")
    rng = np.random.default_rng(seed)
    frame = LocalFrame(lat_deg, lon_deg)
    n = vessels
    cls = np.where(rng.random(n) < 0.65, "A", "B")
    # kinematic kinds: anchored/moored (stationary), slow (0-14 kn), medium (14-23), fast (> 23)
    u = rng.random(n)
    speed_kn = np.where(cls == "A",
                        np.select([u < 0.20, u < 0.83, u < 0.97], [0.0, rng.uniform(1.0, 14.0, n),
                                  rng.uniform(14.5, 22.5, n)], rng.uniform(23.5, 30.0, n)),
                        np.where(u < 0.25, rng.uniform(0.0, 1.8, n), rng.uniform(2.5, 14.0, n)))
    stationary = (cls == "A") & (u < 0.20)
    status = np.where(stationary, np.where(rng.random(n) < 0.5, 1, 5), np.where(cls == "A", 0, 15))
    # "moored" vessels under way (status never updated): 3 % of class A under way
    stale_status = (cls == "A") & ~stationary & (speed_kn < 16.7) & (rng.random(n) < 0.03)
    status = np.where(stale_status, 5, status)
    moving = ~stationary
    sog_na = moving & (rng.random(n) < 0.03)
    cog_na = moving & ~sog_na & (rng.random(n) < 0.02)
    course = rng.uniform(0.0, 2 * math.pi, n)
    # placement around the own ship's mid-run position
    oc = math.radians(own_course_deg)
    mid = own_speed_mps * seconds / 2.0
    mid_n, mid_e = mid * math.cos(oc), mid * math.sin(oc)
    r = np.empty(n)
    k = np.arange(n)
    r[k < in_range] = range_m * np.sqrt(rng.uniform(0.01, 0.95 ** 2, in_range))    # uniform by area
    ring_sel = (k >= in_range) & (k < in_range + ring)
    r[ring_sel] = np.sqrt(rng.uniform(range_m ** 2, ring_m ** 2, ring))
    far = k >= in_range + ring
    r[far] = rng.uniform(far_min_m, far_max_m, int(far.sum()))
    b = rng.uniform(0.0, 2 * math.pi, n)
    north0, east0 = mid_n + r * np.cos(b), mid_e + r * np.sin(b)
    v = speed_kn * KN
    vn, ve = v * np.cos(course), v * np.sin(course)
    # truth at t = 0 (placement was for mid-run)
    north0, east0 = north0 - vn * seconds / 2.0, east0 - ve * seconds / 2.0
    order = rng.permutation(n)          # MMSIs not sorted by distance
    mmsi = MMSI_BASE + 1 + order * 7
    interval = np.array([position_interval_s(SimpleNamespace(
        ais_class=cls[i], speed_mps=(0.3 * KN if stationary[i] else v[i]), nav_status=int(status[i]),
        turn_rate_rps=0.0)) for i in range(n)])
    length = np.where(cls == "A", rng.uniform(40.0, 300.0, n), rng.uniform(8.0, 25.0, n)).round()
    beam = np.maximum(3.0, (length / rng.uniform(5.0, 8.0, n)).round())
    feed = Feed(frame, seconds, oc, own_speed_mps, mmsi, north0, east0, vn, ve, cls, status, stationary,
                sog_na, cog_na, interval)
    events: list[tuple[float, int, int, str]] = []       # (t, order, vessel, kind)
    phase_pos = rng.uniform(0.0, interval)
    phase_static = rng.uniform(0.0, STATIC_INTERVAL_S, n)
    for i in range(n):
        events += [(t, 0, i, "position") for t in np.arange(phase_pos[i], seconds, interval[i])]
        events += [(t, 1, i, "static") for t in np.arange(phase_static[i], seconds, STATIC_INTERVAL_S)]
    events.sort()
    seq = _SeqIds()
    heading_na = rng.random(n) < 0.3
    for t, _, i, kind in events:
        mm, c = int(mmsi[i]), str(cls[i])
        t_unix = t0_unix + t
        tb = tag_block(t_unix)
        if kind == "static":
            st = SimpleNamespace(mmsi=mm, ais_class=c, length_m=float(length[i]), beam_m=float(beam[i]),
                                 name=f"NATFEED {mm % 100000:05d}", callsign=f"OX{mm % 10000:04d}",
                                 ship_type=70 if c == "A" else 37)
            sentences = static_sentences(st, seq=seq)
        else:
            pn, pe = north0[i] + vn[i] * t, east0[i] + ve[i] * t
            if stationary[i]:       # at anchor / moored: SOG noise, any COG
                sog, cog = float(rng.uniform(0.0, 0.6)), float(rng.uniform(0.0, 360.0))
            else:
                sog, cog = speed_kn[i], math.degrees(course[i]) % 360.0
            hdg = HEADING_NA if (heading_na[i] or (cog_na[i] and rng.random() < 0.5)) else \
                int(round(math.degrees(course[i]))) % 360
            sentences = _position(frame, mm, c, int(status[i]), float(pn), float(pe), float(sog), cog, hdg,
                                  t_unix, bool(sog_na[i]), bool(cog_na[i]))
        feed.reports.append((float(t), i, kind))
        feed.lines += [(float(t), tb + s) for s in sentences]
    return feed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="the NMEA log to write")
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--vessels", type=int, default=2000)
    ap.add_argument("--in-range", type=int, default=40)
    ap.add_argument("--lat", type=float, default=57.7)
    ap.add_argument("--lon", type=float, default=11.6)
    a = ap.parse_args(argv)
    feed = generate(seed=a.seed, vessels=a.vessels, seconds=a.seconds, in_range=a.in_range,
                    lat_deg=a.lat, lon_deg=a.lon)
    feed.write(Path(a.out))
    print(f"{a.out}: {len(feed.lines)} lines, {len(feed.reports)} reports ({feed.reports_per_s:.0f}/s) of "
          f"{a.vessels} MMSIs over {a.seconds:.0f} s; replay: usv-colav replay {a.out} --lat {a.lat} --lon {a.lon}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
