"""Per-cycle track work at national-feed density (issue 10, finding 8): prints a table.

A synthetic national AIS feed: ``--vessels`` MMSIs (default 2,000) each reporting every ``--interval``
seconds (default 13.3 s: ~150 reports/s in all), ``--near`` of them (default 150) within the 5 km
admission range of an own ship in a busy strait, the rest 5-150 km away.  For ``--seconds`` of feed
(default 60) at the 5 Hz decision rate, each cycle's reports go into the table
(``TrackTable.update_position``) and then the service's per-cycle pass runs, timed: ``prune``, the
dead-reckoned ``tracks`` and the range filter, ``to_target`` (what ``ColavService._cycle`` does
before ``decide()``).  Also checked: every vessel within range with a fresh report is in the decision
set (the finding: only 40-51 % were).

Run: ``python -m bench.bench_track_density`` (figures depend on load: the load average is printed).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from protocols.geo import LocalFrame
from protocols.nmea import AisPosition
from service.tracks import TrackTable

FRAME = LocalFrame(57.6, 11.7)       # Kattegat-ish
RANGE_M = 5000.0


def _feed(args, rng):
    n = args.vessels
    near = np.zeros(n, bool)
    near[: args.near] = True
    r = np.where(near, rng.uniform(200.0, RANGE_M * 0.95, n), rng.uniform(RANGE_M * 1.05, 150_000.0, n))
    b = rng.uniform(0, 2 * math.pi, n)
    north, east = r * np.cos(b), r * np.sin(b)
    sog = np.where(rng.random(n) < 0.15, 0.0, rng.uniform(1.0, 9.0, n))    # 15 % at anchor / moored
    cog = rng.uniform(0, 2 * math.pi, n)
    phase = rng.uniform(0, args.interval, n)
    return north, east, sog, cog, phase, near


def run(args, *, admit: bool, max_tracks: int) -> dict:
    rng = np.random.default_rng(args.seed)
    north, east, sog, cog, phase, near = _feed(args, rng)
    tt = TrackTable(FRAME, max_range_m=None, max_tracks=max_tracks, admit_range_m=RANGE_M if admit else None)
    tt.set_own_ship(0.0, 0.0, 0.0, 0.0, 0.0)
    dt = 0.2
    next_s = phase.copy()
    cycle_ms, ingest_us, shortfall, n_set = [], [], [], []
    n_reports = 0
    last_report = np.full(args.vessels, -np.inf)
    for c in range(int(args.seconds / dt)):
        t = c * dt
        due = np.nonzero(next_s <= t)[0]
        t0 = time.perf_counter()
        for i in due:
            age = t - phase[i]
            n_i = north[i] + sog[i] * math.cos(cog[i]) * age
            e_i = east[i] + sog[i] * math.sin(cog[i]) * age
            lat, lon = FRAME.to_geodetic(n_i, e_i)
            tt.update_position(AisPosition(mmsi=200_000_000 + int(i), lat_deg=lat, lon_deg=lon,
                                           sog_mps=float(sog[i]), cog_rad=float(cog[i]), heading_rad=None,
                                           ais_class="A", msg_type=1, received_s=t,
                                           nav_status=1 if sog[i] == 0.0 else 0))
            last_report[i] = t
        if len(due):
            ingest_us.append((time.perf_counter() - t0) / len(due) * 1e6)
        n_reports += len(due)
        next_s[due] += args.interval
        t0 = time.perf_counter()
        tt.maybe_prune(t)
        views = [v for v in tt.tracks(t, geodetic=False)
                 if math.hypot(v.north_m, v.east_m) <= RANGE_M]
        targets = [v.to_target() for v in views]
        cycle_ms.append((time.perf_counter() - t0) * 1e3)
        n_set.append(len(targets))
        if t >= args.interval:   # every near vessel has reported by now
            want = {f"mmsi:{200_000_000 + i}" for i in np.nonzero(near & (t - last_report <= 60.0))[0]}
            have = {x.target_id for x in targets}
            shortfall.append(len(want - have) / max(1, len(want)))
    cycle_ms.sort()
    return {"admit": admit, "max_tracks": max_tracks, "entries": len(tt), "reports_per_s": n_reports / args.seconds,
            "cycle_median_ms": statistics.median(cycle_ms), "cycle_p99_ms": cycle_ms[int(0.99 * (len(cycle_ms) - 1))],
            "cycle_max_ms": cycle_ms[-1], "ingest_us": statistics.median(ingest_us),
            "in_set": statistics.median(n_set), "missing_frac_max": max(shortfall) if shortfall else 0.0,
            "out_of_range": tt.stats["out_of_range"], "evicted": tt.stats["evicted"],
            "table_full": tt.stats["table_full"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vessels", type=int, default=2000)
    ap.add_argument("--near", type=int, default=150)
    ap.add_argument("--interval", type=float, default=13.3)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; {args.vessels} MMSIs, "
          f"{args.near} within {RANGE_M:.0f} m, one report each per {args.interval} s, {args.seconds:.0f} s at 5 Hz")
    print("| policy | entries | reports/s | per-cycle pass median / p99 / max (ms) | ingest per report (us) "
          "| in decision set | near vessels missing (worst cycle) | out_of_range | evicted | table_full |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for admit, cap in ((True, 1024), (False, 512), (False, 4096)):
        r = run(args, admit=admit, max_tracks=cap)
        name = f"admission {RANGE_M:.0f} m, cap {cap}" if admit else f"no admission, cap {cap}"
        print(f"| {name} | {r['entries']} | {r['reports_per_s']:.0f} | {r['cycle_median_ms']:.2f} / "
              f"{r['cycle_p99_ms']:.2f} / {r['cycle_max_ms']:.2f} | {r['ingest_us']:.1f} | {r['in_set']:.0f} | "
              f"{100 * r['missing_frac_max']:.1f} % | {r['out_of_range']} | {r['evicted']} | {r['table_full']} |")


if __name__ == "__main__":
    main()
