"""Benchmark of the AIS ingest, the track table and external-track parsing (prints a table).

Run: ``python -m bench.bench_ais_tracks`` (or ``python bench/bench_ais_tracks.py``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from protocols.geo import LocalFrame
from protocols.nmea import AisIngest, AisPosition
from protocols.schemas import parse_external_tracks
from service.tracks import TrackTable

SAMPLE = Path(__file__).resolve().parent.parent / "tests" / "data" / "ais" / "pyais_nmea_data_sample.txt"


def _best(fn, repeat: int = 5, number: int = 1) -> float:
    """Best of ``repeat`` timings of ``number`` calls, seconds per call."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    rows: list[tuple[str, str]] = []
    data = SAMPLE.read_bytes()
    n_lines = data.count(b"\n")
    n_events = len(AisIngest().feed(data, 0.0))
    t = _best(lambda: AisIngest().feed(data, 0.0), repeat=5)
    rows.append((f"AisIngest.feed, real feed ({n_lines} lines, {n_events} events)",
                 f"{n_lines / t:,.0f} lines/s, {n_events / t:,.0f} events/s"))
    frame = LocalFrame(54.0, 10.0)
    for n in (10, 100, 500):
        tt = TrackTable(frame, max_tracks=1000)
        for i in range(n):
            tt.update_position(AisPosition(mmsi=100000 + i, lat_deg=54.0 + i * 1e-4, lon_deg=10.0, sog_mps=5.0,
                                           cog_rad=1.0, heading_rad=None, ais_class="A", msg_type=1,
                                           received_s=0.0))
        rows.append((f"TrackTable.targets(), {n} tracks", f"{_best(lambda: tt.targets(1.0), 5, 20) * 1e3:.3f} ms"))
        rows.append((f"TrackTable.to_msg(), {n} tracks", f"{_best(lambda: tt.to_msg(1.0, 'bench'), 5, 5) * 1e3:.3f} ms"))
    payload = json.dumps({"id": "r1", "stamp_unix_s": 1.7e9, "north_m": 5.0, "east_m": 3.0,
                          "vn_mps": 1.0, "ve_mps": 1.0}).encode()
    rows.append(("parse_external_tracks, one track",
                 f"{_best(lambda: parse_external_tracks(payload), 5, 1000) * 1e6:.1f} us"))
    w = max(len(r[0]) for r in rows)
    print(f"{'benchmark':<{w}}  result")
    print(f"{'-' * w}  {'-' * 30}")
    for name, res in rows:
        print(f"{name:<{w}}  {res}")


if __name__ == "__main__":
    main()
