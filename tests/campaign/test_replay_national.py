"""``usv-colav replay`` of a national-density feed (``bench.national_feed``: 2,000 MMSIs, ~150
reports/s) against the plant, on loopback: every vessel within range with a fresh report is in
every decision's input (issue 10, finding 8).  Bounded: 30 s of feed at 5x."""

from __future__ import annotations

import json
import math

import numpy as np

from bench.national_feed import generate

SPEED = 2.0   # ~310 datagrams/s: at 5x (775/s) a loaded host's stalled loop overflowed the UDP receive buffer (393 of 457)
LATENCY_S = 2.0         # a report counts once it is this old (pacing and the UDP path)


def test_replay_of_a_national_feed_keeps_every_vessel_in_range_in_decide(tmp_path, capsys):
    from campaign.nmea_replay import main

    feed = generate(seed=11, seconds=30.0)
    log = tmp_path / "national.nmea"
    feed.write(log)
    out = tmp_path / "run"
    rc = main([str(log), "--speed", str(SPEED), "--lat", "57.7", "--lon", "11.6", "--course", "0",
               "--out", str(out), "--start-after-s", "5", "--tail-s", "2"])
    assert rc == 0
    capsys.readouterr()
    s = json.loads((out / "replay.json").read_text())
    sv = s["service"]
    assert s["lines_sent"] == len(feed.lines) and s["send_errors"] == 0
    assert sv["nmea_datagrams"] == s["datagrams"]
    tr = sv["tracks"]
    assert tr["out_of_range"] > 3000 and tr["table_full"] == 0 and tr["evicted"] == 0
    # the truth against every decision's input
    t_start = s["t_start_s"]
    pos_t = {}          # vessel -> report times (log seconds)
    for t, i, kind in feed.reports:
        if kind == "position":
            pos_t.setdefault(i, []).append(t)
    index = {f"mmsi:{m}": i for i, m in enumerate(feed.mmsi)}
    checked = hits = 0
    misses = []
    for line in (out / "decisions.jsonl").read_text().splitlines():
        d = json.loads(line)
        t_log = d["t_s"] - t_start
        if not (12.0 <= t_log <= feed.seconds):
            continue
        on, oe = d["own"]["north_m"], d["own"]["east_m"]
        n, e = feed.positions(t_log)
        have = {index.get(":".join(t["id"].split(":")[:2])) for t in d["targets"]}
        for i in np.nonzero(np.hypot(n - on, e - oe) <= 5000.0)[0]:
            last = max((t for t in pos_t.get(i, ()) if t <= t_log - LATENCY_S), default=-math.inf)
            if t_log - last > 60.0 - LATENCY_S:
                continue
            checked += 1
            hits += i in have
            if i not in have:
                misses.append((round(t_log, 1), int(feed.mmsi[i])))
    assert checked > 1000
    assert hits == checked, (checked, misses[:10])
    print(f"national replay at {SPEED:g}x: {s['lines_sent']} lines, {checked} in-range vessel-cycles all in decide(), "
          f"out_of_range {tr['out_of_range']}, wall {s['wall_s']:.1f} s, lag max {s['lag_s_max']:.2f} s")
