"""``usv-colav replay``: recorded NMEA logs (tag-block c:, $PGHP, leading UNIX times) paced into the
service over loopback UDP against the plant (issue 10, build 2)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from protocols.geo import LocalFrame
from protocols.nmea_log import LogStats, datagrams, nmea_checksum_ok, schedule, timed_lines

DATA = Path(__file__).resolve().parents[1] / "data" / "ais"


def _xor(body: str) -> str:
    x = 0
    for ch in body:
        x ^= ord(ch)
    return f"{x:02X}"


def tag(t: float, src: str = "rTEST") -> str:
    body = f"s:{src},c:{int(t)}"
    return f"\\{body}*{_xor(body)}\\"


def pghp(t: float) -> str:
    import time as _t

    g = _t.gmtime(int(t))
    body = (f"PGHP,1,{g.tm_year},{g.tm_mon},{g.tm_mday},{g.tm_hour},{g.tm_min},{g.tm_sec},"
            f"{int(round((t % 1) * 1000))},219,,,1,")
    return f"${body}*{_xor(body)}"


# -- reading the times ----------------------------------------------------------------------------


def test_tag_block_times_of_the_real_sample():
    st = LogStats()
    tl = timed_lines((DATA / "libais_tagblock.nmea").read_text().splitlines(), st)
    assert [x.t_unix for x in tl] == [1418169601, 1418172113, 1418169601, 1418171722, 1418171561]
    assert st.tag_block_times == 5 and st.backwards == 3 and st.bad_tag_block == 0
    # the replay clock never goes back; a long silence is shortened to max_gap_s
    assert [o for o, _ in schedule(tl)] == [0.0, 2512.0, 2512.0, 2512.0, 2512.0]
    assert [o for o, _ in schedule(tl, max_gap_s=30.0)] == [0.0, 30.0, 30.0, 30.0, 30.0]
    assert tl[0].text.startswith("\\g:1-2-1604") and tl[0].text.endswith("*63")   # the line is kept whole


def test_pghp_times_and_bad_stamps_in_the_real_mixed_sample():
    st = LogStats()
    tl = timed_lines((DATA / "pyais_mixed.txt").read_text().splitlines(), st)
    # $PGHP,1,2008,5,9,0,0,0,10,...: 2008-05-09 00:00:00.010 UTC; the second $PGHP (2009) has the
    # checksum of the first: refused, no time taken from it
    assert st.pghp_times == 1 and st.bad_pghp == 1
    i = next(k for k, x in enumerate(tl) if x.text.startswith("$PGHP,1,2008"))
    assert tl[i].t_unix == pytest.approx(1210291200.010)
    # tag blocks with a one-digit checksum (garbled) give no time
    assert st.bad_tag_block == 3 and st.tag_block_times == 1
    # lines before the first time get the first time
    assert tl[0].t_unix == 1428621738


def test_generated_stamps_leading_times_and_no_times():
    t0 = 1_700_000_000
    lines = ["!AIVDM,1,1,,A,early,0*00", tag(t0) + "!AIVDM,1,1,,A,x,0*00", "!AIVDM,1,1,,A,y,0*00",
             pghp(t0 + 4.5), "!AIVDM,1,1,,A,z,0*00", f"{t0 + 10.25} !AIVDM,1,1,,B,w,0*00", "",
             "\\s:bad,c:1*00\\!AIVDM,1,1,,A,v,0*00"]
    st = LogStats()
    tl = timed_lines(lines, st)
    assert [x.t_unix - t0 for x in tl] == [0.0, 0.0, 0.0, 4.5, 4.5, 10.25, 10.25]
    assert tl[5].text == "!AIVDM,1,1,,B,w,0*00"             # the time column is removed
    assert st.blank == 1 and st.bad_tag_block == 1 and st.leading_times == 1 and st.pghp_times == 1
    assert [o for o, _ in schedule(tl)] == [0.0, 0.0, 0.0, 4.5, 4.5, 10.25, 10.25]
    untimed = timed_lines(["!AIVDM,a", "!AIVDM,b", "!AIVDM,c"])
    with pytest.raises(ValueError, match="no times"):
        list(schedule(untimed))
    assert [o for o, _ in schedule(untimed, lines_per_s=4)] == [0.0, 0.25, 0.5]
    assert nmea_checksum_ok("s:rTEST,c:1000", _xor("s:rTEST,c:1000"))


def test_datagrams_keep_whole_lines_under_the_limit():
    batch = [f"!AIVDM,1,1,,A,{'x' * 60},0*00" for _ in range(40)]
    ds = datagrams(batch, 1024)
    assert all(len(d) <= 1024 for d in ds)
    assert b"".join(ds).decode().split("\r\n")[:-1] == batch
    assert datagrams(["y" * 2000]) == [("y" * 2000 + "\r\n").encode()]


# -- the replay against the plant -----------------------------------------------------------------


def make_log(path: Path, *, t0: float = 1.7e9, span_s: float = 180.0) -> dict:
    """A log of real-looking traffic around (59.9, 10.7): a vessel head-on to the own ship's mission
    (1,500 m north, 180 deg at 5 m/s, class A every 2 s, tag-block times), one at anchor 2.5 km east
    ($PGHP times, every 10 s), a type 5 static, and 3 lines with a wrong checksum."""
    from sim.ais_encode import position_sentences, static_sentences

    frame = LocalFrame(59.9, 10.7)
    head_on = SimpleNamespace(mmsi=257900001, ais_class="A", nav_status=0, turn_rate_rps=0.0, name="HEADON",
                              callsign="LAHO9", ship_type=70, length_m=30.0, beam_m=8.0, course_rad=math.pi,
                              heading_rad=math.pi, speed_mps=5.0, north_m=1500.0, east_m=0.0)
    anchored = SimpleNamespace(mmsi=257900002, ais_class="A", nav_status=1, turn_rate_rps=0.0, course_rad=0.0,
                               heading_rad=0.0, speed_mps=0.1, north_m=0.0, east_m=2500.0)
    out: list[str] = []
    bad = 0
    t = 0.0
    while t <= span_s:
        head_on.north_m = 1500.0 - 5.0 * t
        for s in position_sentences(head_on, frame, t0 + t):
            out.append(tag(t0 + t) + s)
        if t % 10 == 0:
            out.append(pghp(t0 + t))
            out.extend(position_sentences(anchored, frame, t0 + t))
        if t in (0.0, 60.0):
            out.extend(tag(t0 + t) + s for s in static_sentences(head_on))
        if t in (20.0, 90.0, 150.0):
            s = position_sentences(head_on, frame, t0 + t)[0]
            out.append(tag(t0 + t) + s[:-2] + ("00" if s[-2:] != "00" else "01"))   # wrong checksum
            bad += 1
        t += 2.0
    path.write_text("\n".join(out) + "\n")
    return {"lines": len(out), "bad_checksum": bad, "head_on": head_on.mmsi, "anchored": anchored.mmsi}


def test_replay_paces_a_log_into_the_service_against_the_plant(tmp_path, capsys):
    from campaign.nmea_replay import main

    log = tmp_path / "traffic.nmea"
    info = make_log(log)
    out = tmp_path / "run"
    rc = main([str(log), "--speed", "20", "--lat", "59.9", "--lon", "10.7", "--course", "0",
               "--distance-m", "2500", "--out", str(out), "--start-after-s", "5", "--tail-s", "20"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "replay " in printed and "closest approach" in printed
    s = json.loads((out / "replay.json").read_text())
    sv = s["service"]
    # every line of the log went out, paced on the plant's clock
    assert s["lines_sent"] == info["lines"] and s["send_errors"] == 0
    assert s["span_s"] == pytest.approx(180.0)
    assert s["lag_s_max"] < 2.0
    # ... and reached the service: every datagram, every bad checksum counted, the positions in the table
    assert sv["nmea_datagrams"] == s["datagrams"]
    assert sv["nmea"]["bad_checksum"] == info["bad_checksum"]
    assert sv["rejections"]["nmea.bad_checksum"] == info["bad_checksum"]
    assert sv["nmea"]["positions"] >= 90 and sv["tracks"]["positions"] >= 80
    assert sv["tracks"]["status_stationary"] >= 10          # the vessel at anchor
    # the recorded head-on vessel made the service avoid: setpoints sent, the own ship kept clear
    assert sv["actions"].get("avoid", 0) > 0 and sv["setpoints"] > 0 and sv["engagements"] >= 1
    closest = {c["mmsi"]: c for c in s["closest"]}
    assert closest[info["head_on"]]["range_m"] >= 50.0, closest
    assert s["vessels"] == 2
    assert (out / "decisions.jsonl").exists() and (out / "truth.jsonl").exists()


def test_replay_cli_errors(tmp_path, capsys):
    from campaign.nmea_replay import main

    empty = tmp_path / "empty.nmea"
    empty.write_text("\n")
    assert main([str(empty), "--out", str(tmp_path / "r")]) == 2
    assert "no lines" in capsys.readouterr().err
    assert main([str(empty), "--lat", "59.9"]) == 2
    untimed = tmp_path / "untimed.nmea"
    untimed.write_text("!AIVDM,1,1,,B,,0*25\n")
    assert main([str(untimed), "--out", str(tmp_path / "r")]) == 2
    assert "no times" in capsys.readouterr().err


def test_usv_colav_dispatches_replay_to_the_plugin(capsys):
    """``usv-colav replay`` reaches campaign.nmea_replay through the usv_colav.commands entry point."""
    from service.cli import _plugin

    plugin = _plugin("replay")
    assert plugin is not None and plugin.__module__ == "campaign.nmea_replay"
    with pytest.raises(SystemExit) as e:
        from service.cli import main

        main(["replay", "--help"])
    assert e.value.code == 0 and "usv-colav replay" in capsys.readouterr().out
