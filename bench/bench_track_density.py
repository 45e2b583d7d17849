"""Per-cycle track work at national-feed density (issue 10, finding 8): prints figures.

The feed is :mod:`bench.national_feed` (seeded: 2,000 MMSIs, class A/B at their ITU-R M.1371
intervals, statics, anchored/moored vessels with SOG noise, SOG/COG not available, ~150 reports/s),
its NMEA lines going through the service's own path: ``protocols.nmea.AisIngest`` and the track table
built from the default configuration (``service.trackpolicy.table_from_config``), each line at its
time, the own ship's fix given to the table every cycle.  Every decision cycle (``decision.rate_hz``,
5 Hz) it times

* **ingest**: decoding the cycle's lines and updating the table (in the service this is spread over
  the datagrams' arrivals, between cycles);
* **views**: what ``ColavService._cycle`` does before ``decide()`` - ``maybe_prune``, ``pop_notices``,
  ``tracks()`` dead-reckoned, the range filter from the own ship, ``to_target``;

(wall time, and the thread's CPU time, which a loaded host does not inflate by descheduling), and
checks against the truth which vessels should be in ``decide()``'s input:

* **fresh**: the vessel is within ``tracks.max_range_m`` of the own ship and its latest position
  report is at most ``tracks.max_age_s`` old (goal: 100 % of those vessel-cycles reach ``decide()``);
* **on air**: as fresh, but the age limit is the IEC 62388 "lost target" time of its class and
  status (class A 30-60 s by speed, at anchor / moored 18 min; class B 3 min, 18 min below 2 kn):
  what a chart plotter still shows.

A miss is classified: *not in table* (never admitted, refused, or dropped), *stale* (in the table, its
report too old to be used), *outside* (in the table, dead-reckoned beyond the range).

Run: ``python -m bench.bench_track_density [--seconds 300] [--seed 1] [--max-tracks N] [--before]``.  The figures
depend on the host's load: ``uptime`` is printed.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from bench.national_feed import KN, Feed, generate
from protocols.nmea import AisIngest
from service.config import load_config
from service.trackpolicy import notice_texts, table_from_config
from service.tracks import within_range


def lost_target_s(feed: Feed) -> np.ndarray:
    """IEC 62388 lost-target time of each vessel (by class, status and speed)."""
    sog_kn = np.hypot(feed.v_north_mps, feed.v_east_mps) / KN
    a = np.select([feed.stationary | ((np.isin(feed.nav_status, (1, 5))) & (sog_kn <= 3.0)), sog_kn <= 14.0,
                   sog_kn <= 23.0], [1080.0, 60.0, 36.0], 30.0)
    b = np.where(sog_kn <= 2.0, 1080.0, 180.0)
    return np.where(feed.ais_class == "A", a, b)


def run(feed: Feed, *, max_tracks: int | None = None, rate_hz: float | None = None, before: bool = False) -> dict:
    """One pass over ``feed``; ``before=True``: as before the national-density work (every report
    decoded, 60 s for every AIS vessel, admission at max_range_m, the range filter on the point)."""
    over: dict = {"tracks": {} if max_tracks is None else {"max_tracks": max_tracks}}
    if before:
        over["tracks"].update(stale_by_class=False, admit_margin_m=0.0)
    cfg = load_config(None, **over)
    table = table_from_config(cfg, feed.frame)
    ingest = AisIngest(position_gate=None if before else table.admits)
    dt = 1.0 / (rate_hz or cfg.decision.rate_hz)
    rng_m, max_age = cfg.tracks.max_range_m, cfg.tracks.max_age_s
    radius_m = cfg.decision_settings().safety_radius_m       # the service's (the own hull in it)
    lost_s = lost_target_s(feed)
    ids = np.array([f"mmsi:{m}" for m in feed.mmsi])
    index = {x: i for i, x in enumerate(ids)}
    swing_m = cfg.tracks.anchor_swing_m
    quirks = {"stationary_views": 0, "stationary_moving": 0, "anchored_without_swing": 0,
              "sog_na_views": 0, "sog_na_outside": 0}
    last_pos = np.full(len(feed.mmsi), -np.inf)
    rep_i = 0
    line_i = 0
    own_vn = feed.own_speed_mps * math.cos(feed.own_course_rad)
    own_ve = feed.own_speed_mps * math.sin(feed.own_course_rad)
    ingest_ms, views_ms, cpu_ms, sizes, in_set = [], [], [], [], []
    fresh = fresh_hit = air = air_hit = 0
    misses = {"not_in_table": 0, "stale": 0, "outside": 0}
    air_misses = dict(misses)
    evicted_in_range = []
    make_room = table._make_room

    def watched_make_room(now_s, range_m):      # which entry goes, and where its vessel truly is
        before_keys = set(table._entries)
        ok = make_room(now_s, range_m)
        for key in before_keys - set(table._entries):
            i = index.get(key)
            if i is not None:
                n_i, e_i = feed.positions(now_s)
                o_n, o_e = feed.own_at(now_s)
                evicted_in_range.append(math.hypot(n_i[i] - o_n, e_i[i] - o_e) <= rng_m)
        return ok

    table._make_room = watched_make_room
    t = 0.0
    n_cycles = int(feed.seconds / dt)
    for c in range(1, n_cycles + 1):
        t = c * dt
        on, oe = feed.own_at(t)
        table.set_own_ship(t, on, oe, own_vn, own_ve)
        c0, t0 = time.thread_time(), time.perf_counter()
        while line_i < len(feed.lines) and feed.lines[line_i][0] <= t:
            tl, text = feed.lines[line_i]
            table.feed(ingest.feed(text + "\r\n", tl), "nmea")
            line_i += 1
        c1, t1 = time.thread_time(), time.perf_counter()
        table.maybe_prune(t)
        notice_texts(table.pop_notices())
        views = [v for v in table.tracks(t, geodetic=False)
                 if (within_range(v, on, oe, rng_m, radius_m) if not before
                     else math.hypot(v.north_m - on, v.east_m - oe) <= rng_m)]      # as ColavService._cycle
        targets = [v.to_target() for v in views]
        c2, t2 = time.thread_time(), time.perf_counter()
        cpu_ms.append((c2 - c0) * 1e3)
        tn, te = feed.positions(t)
        for v in views:      # at anchor / moored: stationary with its swing circle; SOG n/a: the truth in its region
            i = index.get(v.target_id)
            if i is not None and feed.stationary[i]:
                quirks["stationary_views"] += 1
                quirks["stationary_moving"] += v.speed_mps > 0.0
                quirks["anchored_without_swing"] += feed.nav_status[i] == 1 and v.uncertainty_m < swing_m
            elif i is not None and feed.sog_na[i]:
                quirks["sog_na_views"] += 1
                quirks["sog_na_outside"] += math.hypot(v.north_m - tn[i], v.east_m - te[i]) > \
                    v.uncertainty_m + v.length_m / 2.0 + 1.0
        ingest_ms.append((t1 - t0) * 1e3)
        views_ms.append((t2 - t1) * 1e3)
        sizes.append(len(table))
        in_set.append(len(targets))
        while rep_i < len(feed.reports) and feed.reports[rep_i][0] <= t:
            tr, i, kind = feed.reports[rep_i]
            if kind == "position":
                last_pos[i] = tr
            rep_i += 1
        n, e = feed.positions(t)
        near = np.hypot(n - on, e - oe) <= rng_m
        age = t - last_pos
        have = {x.target_id.split(":")[0] + ":" + x.target_id.split(":")[1] for x in targets}
        for want_mask, hits_name in ((near & (age <= max_age), "fresh"), (near & (age <= lost_s), "air")):
            want = np.nonzero(want_mask)[0]
            got = sum(1 for i in want if ids[i] in have)
            if hits_name == "fresh":
                fresh += len(want)
                fresh_hit += got
                box = misses
            else:
                air += len(want)
                air_hit += got
                box = air_misses
            for i in want:
                if ids[i] in have:
                    continue
                entry = table._entries.get(ids[i])
                if entry is None or not entry.kin:
                    box["not_in_table"] += 1
                elif not any(table._live(k, t) for k in entry.kin.values()):
                    box["stale"] += 1
                else:
                    box["outside"] += 1
    work = np.add(ingest_ms, views_ms)
    pct = lambda a, q: float(np.percentile(a, q))   # noqa: E731
    st = table.stats
    return {
        "cycles": n_cycles, "lines": line_i, "reports_per_s": len(feed.reports) / feed.seconds,
        "max_tracks": cfg.tracks.max_tracks,
        "cpu_p50_ms": pct(cpu_ms, 50), "cpu_p99_ms": pct(cpu_ms, 99), "cpu_max_ms": float(max(cpu_ms)),
        "work_p50_ms": pct(work, 50), "work_p99_ms": pct(work, 99), "work_max_ms": float(work.max()),
        "ingest_p50_ms": pct(ingest_ms, 50), "ingest_p99_ms": pct(ingest_ms, 99),
        "views_p50_ms": pct(views_ms, 50), "views_p99_ms": pct(views_ms, 99),
        "table_median": float(np.median(sizes)), "table_max": int(max(sizes)),
        "in_set_median": float(np.median(in_set)), "in_set_max": int(max(in_set)),
        "fresh_cycles": fresh, "fresh_in_decide": fresh_hit / max(1, fresh), "fresh_misses": misses,
        "air_cycles": air, "air_in_decide": air_hit / max(1, air), "air_misses": air_misses,
        "evicted": st.get("evicted", 0), "evicted_dead": st.get("evicted_dead", 0),
        "evicted_far": st.get("evicted_far", 0), "evicted_in_range": int(sum(evicted_in_range)), "table_full": st.get("table_full", 0),
        "out_of_range": st.get("out_of_range", 0), "pruned": st.get("pruned", 0),
        "status_stationary": st.get("status_stationary", 0),
        "status_contradicted": st.get("status_contradicted", 0), "uncertain_motion": st.get("uncertain_motion", 0),
        **quirks, "rejections": table.rejections(), "nmea": {k: v for k, v in ingest.stats.items() if v},
    }


def format_run(name: str, r: dict) -> str:
    return "\n".join([
        f"{name}: {r['cycles']} cycles, {r['lines']} lines ({r['reports_per_s']:.0f} reports/s), cap {r['max_tracks']}",
        f"  track work per cycle (ingest + views): p50 {r['work_p50_ms']:.2f} ms, p99 {r['work_p99_ms']:.2f} ms, "
        f"max {r['work_max_ms']:.2f} ms (ingest p50/p99 {r['ingest_p50_ms']:.2f}/{r['ingest_p99_ms']:.2f}, "
        f"views {r['views_p50_ms']:.2f}/{r['views_p99_ms']:.2f}); CPU time p50 {r['cpu_p50_ms']:.2f} ms, "
        f"p99 {r['cpu_p99_ms']:.2f} ms, max {r['cpu_max_ms']:.2f} ms",
        f"  table entries median {r['table_median']:.0f}, max {r['table_max']}; decision set median "
        f"{r['in_set_median']:.0f}, max {r['in_set_max']}",
        f"  fresh in-range vessel-cycles in decide(): {100 * r['fresh_in_decide']:.2f} % of {r['fresh_cycles']} "
        f"(misses {r['fresh_misses']})",
        f"  on-air (IEC 62388 lost-target time) in decide(): {100 * r['air_in_decide']:.2f} % of {r['air_cycles']} "
        f"(misses {r['air_misses']})",
        f"  evicted {r['evicted']} (no live report {r['evicted_dead']}, farthest {r['evicted_far']}; within range "
        f"{r['evicted_in_range']}), table_full "
        f"{r['table_full']}, out_of_range {r['out_of_range']}, pruned {r['pruned']}; status_stationary "
        f"{r['status_stationary']}, status_contradicted {r['status_contradicted']}, uncertain_motion "
        f"{r['uncertain_motion']}",
        f"  at anchor / moored: {r['stationary_views']} vessel-cycles, {r['stationary_moving']} moving, "
        f"{r['anchored_without_swing']} at anchor without the swing circle; SOG not available: "
        f"{r['sog_na_views']} vessel-cycles, {r['sog_na_outside']} with the truth outside the region",
        f"  refusals {r['rejections']}",
    ])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--vessels", type=int, default=2000)
    ap.add_argument("--max-tracks", type=int, action="append",
                    help="table capacity to run with (repeatable; default: the configuration's and 48)")
    ap.add_argument("--before", action="store_true", help="also run as before the national-density work")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    feed = generate(seed=a.seed, vessels=a.vessels, seconds=a.seconds)
    print(f"uptime: {os.popen('uptime').read().strip()}; {os.cpu_count()} CPUs")
    print(f"feed: seed {a.seed}, {a.vessels} MMSIs, {len(feed.lines)} lines, {feed.reports_per_s:.0f} reports/s "
          f"over {a.seconds:.0f} s (generated in {time.perf_counter() - t0:.1f} s)")
    if a.before:
        print(format_run("before (decode all, 60 s for all, admission at 5 km, point range)", run(feed, before=True)))
    for cap in a.max_tracks or [None, 48]:
        print(format_run("default configuration" if cap is None else f"max_tracks {cap}", run(feed, max_tracks=cap)))
    print(f"uptime: {os.popen('uptime').read().strip()}")


if __name__ == "__main__":
    main()
