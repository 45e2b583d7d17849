"""usv-colav CLI: check-config, report, and `run` as a real process stopped by SIGTERM."""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from service_fake_autopilot import GUIDED, FakeAutopilot  # noqa: E402

from service.cli import JsonFormatter, KeyValueFormatter, main  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for k in list(os.environ):
        if k.startswith("USV_COLAV"):
            monkeypatch.delenv(k)


def test_check_config_ok(capsys):
    assert main(["check-config", str(REPO / "config" / "usv-colav.toml")]) == 0
    out = capsys.readouterr().out
    assert "[mavlink]" in out and 'url = "tcp:127.0.0.1:5760"' in out


def test_help_lists_the_installed_plugin_commands(capsys):
    # campaign and replay come from this package's own entry points; a newcomer's --help showed only
    # run/check-config/warm-up/report
    with pytest.raises(SystemExit) as ei:
        main(["--help"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert "plugin commands" in out and "campaign" in out and "replay" in out


def test_check_config_bad_field_exit_2(tmp_path, capsys, monkeypatch):
    f = tmp_path / "bad.toml"
    f.write_text("[guidance]\nclear_cycles = 0\n")
    assert main(["check-config", str(f)]) == 2
    err = capsys.readouterr().err
    assert "guidance.clear_cycles" in err
    monkeypatch.setenv("USV_COLAV__MAVLINK__URL", "nope")
    assert main(["check-config"]) == 2
    assert "mavlink.url" in capsys.readouterr().err


def test_run_bad_config_exit_2(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[decision]\nrate_hz = -1\n")
    assert main(["run", "--config", str(f)]) == 2
    assert "decision.rate_hz" in capsys.readouterr().err


def _synthetic_run(d: Path, n=60):
    """A decision log like service.app writes, plus a plant ground truth and summary."""
    recs, truth = [], []
    for i in range(n):
        t = i * 0.2
        avoid = 15 <= i < 40
        course = 30.0 if avoid else 0.0
        recs.append({
            "seq": i, "t_s": t, "boot_ms": int((t + 100.0) * 1000), "utc": None,
            "state": "avoid" if avoid else "transit", "mode": "GUIDED" if avoid else "AUTO",
            "own": {"north_m": 5.0 * t, "east_m": 2.0 * max(0, i - 15) * 0.2 if avoid else 0.0,
                    "lat_deg": None, "lon_deg": None, "course_deg": course, "speed_mps": 5.0,
                    "heading_deg": course, "length_m": 8.0, "beam_m": 3.0},
            "targets": [{"id": "mmsi:1", "source": "ais_vessel", "north_m": 300 - 5.0 * t, "east_m": 0.0,
                         "course_deg": 180.0, "speed_mps": 5.0, "length_m": 0, "beam_m": 0, "shape": "circle",
                         "age_s": 0.5}],
            "decision": {"action": "avoid" if avoid else "keep", "course_deg": course, "speed_mps": 5.0,
                         "delta_course_deg": course, "delta_speed_mps": 0.0, "cost": 1.0, "feasible": True,
                         "reason": "", "compute_ms": 4.0,
                         "assessments": [{"id": "mmsi:1", "encounter": "head_on", "role": "give_way", "side": "port",
                                          "range_m": abs(300 - 10.0 * t), "dcpa_m": 0.0, "tcpa_s": 30 - t,
                                          "risk": True, "in_cone": True, "binding": True, "dcpa_after_m": 60.0}]},
            "commanded": {"course_deg": course, "speed_mps": 5.0} if avoid else None,
            "safety_radius_m": 50.0, "origin": [59.9, 10.7],
        })
    (d / "decisions.jsonl").write_text("\n".join(json.dumps(r) for r in recs) + "\nnot json\n")
    for i in range(n):
        t = 100.0 + i * 0.2
        truth.append({"t_s": t, "mode": "AUTO", "custom_mode": 10, "armed": True, "current_seq": 1,
                      "mission_complete": False,
                      "own": {"north_m": 5.0 * i * 0.2, "east_m": 0.0, "lat_deg": 59.9, "lon_deg": 10.7,
                              "heading_deg": 0.0, "cog_deg": 359.0, "sog_mps": 5.0},
                      "setpoint": {"course_deg": 0.0, "speed_mps": 5.0},
                      "targets": [{"name": "T1", "mmsi": 1, "north_m": 300.0 - i, "east_m": 0.0}]})
    (d / "ground_truth.jsonl").write_text("\n".join(json.dumps(r) for r in truth) + "\n")
    (d / "summary.json").write_text(json.dumps({"scenario": "synthetic", "collisions": 0, "targets": [
        {"name": "T1", "mmsi": 1, "min_separation_m": 61.0, "t_min_separation_s": 115.0, "collision": False,
         "time_inside_safety_radius_s": 0.0}], "mission_complete": True}))


def test_report(tmp_path, capsys):
    _synthetic_run(tmp_path)
    out = tmp_path / "rep"
    assert main(["report", str(tmp_path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| decisions | 60 over" in text and "| engagements |" in text
    assert "median / p99" in text                           # decision latency
    row = next(ln for ln in text.splitlines() if ln.startswith("| T1 (mmsi:1)"))
    assert "61.0" in row and "False" in row                 # per target: ground-truth min separation
    for f in ("report.md", "report.json", "trajectories.png", "course_speed.png"):
        p = out / f
        assert p.is_file(), f
        assert p.stat().st_size > (1000 if f.endswith(".png") else 0), f
    md = (out / "report.md").read_text()
    assert "| decisions | 60 over" in md and any(ln.startswith("| T1 (mmsi:1)") for ln in md.splitlines())
    assert str(out / "trajectories.png") in text            # tells where the files are
    s = json.loads((out / "report.json").read_text())
    assert s["actions"] == {"keep": 35, "avoid": 25} and s["bad_lines"] == 1
    assert s["time_in_state_s"]["avoid"] == pytest.approx(5.0)
    assert s["min_range_by_target_m"]["mmsi:1"]["range_m"] == pytest.approx(182.0, abs=0.1)
    assert s["min_range_by_target_m"]["mmsi:1"]["t_s"] == pytest.approx(111.8)   # boot time, as the plant


def test_report_wait_draws_the_same_plots_in_parallel(tmp_path):
    """`report --wait` (make demo starts it early): it reads the run only once stdin ends, prints the
    table before the plots, and its two plots drawn at once (a forked child: this is a single-threaded
    process) are byte for byte those drawn one after the other."""
    import subprocess

    from service.report import make_report

    _synthetic_run(tmp_path)
    seq, par = tmp_path / "seq", tmp_path / "par"
    make_report(tmp_path, seq, parallel=False)
    proc = subprocess.Popen([sys.executable, "-m", "service", "report", str(tmp_path), "--out", str(par), "--wait"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=REPO)
    out, _ = proc.communicate("\n", timeout=120)
    assert proc.returncode == 0, out
    assert out.index("| decisions | 60 over") < out.index("written:")
    for f in ("trajectories.png", "course_speed.png", "report.md"):
        assert (par / f).read_bytes() == (seq / f).read_bytes(), f
    assert sorted(p.name for p in par.iterdir()) == ["course_speed.png", "report.json", "report.md",
                                                     "trajectories.png"]     # no temporary file left


def test_report_missing_dir_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert main(["report", str(tmp_path)]) == 2
    assert "decisions.jsonl" in capsys.readouterr().err


def test_log_formatters():
    import logging

    rec = logging.LogRecord("usv_colav.app", logging.INFO, "", 0, "event=started vessel=%s", ("u1",), None)
    kv = KeyValueFormatter().format(rec)
    assert "level=INFO logger=usv_colav.app event=started vessel=u1" in kv
    js = json.loads(JsonFormatter().format(rec))
    assert js["event"] == "started" and js["vessel"] == "u1" and js["level"] == "INFO"
    plain = logging.LogRecord("x", logging.WARNING, "", 0, "hello world", (), None)
    assert 'msg="hello world"' in KeyValueFormatter().format(plain)


def _run_env(url: str) -> dict:
    """The environment of a ``run`` process against the fake autopilot at ``url``: Zenoh and NMEA off,
    JSON logs, this checkout on the path."""
    return dict(os.environ, USV_COLAV__MAVLINK__URL=url, USV_COLAV__ZENOH__ENABLED="false",
                USV_COLAV__AIS__NMEA_UDP="", USV_COLAV__MAVLINK__HEARTBEAT_PERIOD_S="0.2",
                USV_COLAV__RECORDS__LOG_FORMAT="json", PYTHONPATH=str(REPO))


async def test_run_process_sigterm_hands_back(tmp_path):
    """The real daemon as a process: connects, takes GUIDED on a real head-on threat, and on SIGTERM
    hands the helm back to AUTO and exits 0 within the bounded shutdown time."""
    ap = FakeAutopilot(time_scale=10.0, hb_period_s=0.05)
    url = await ap.start()
    env = _run_env(url)
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "service", "run", "--records", str(tmp_path / "run"), cwd=str(REPO), env=env,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        ap.targets.append({"mmsi": 244000001, "north_m": ap.north_m + 900.0, "east_m": ap.east_m + 5.0,
                           "course_deg": 180.0, "speed_mps": 3.0})
        for _ in range(300):                       # <= 15 s: interpreter start, warm-up, takeover
            if ap.mode == GUIDED and ap.setpoints:
                break
            await asyncio.sleep(0.05)
        assert ap.mode == GUIDED, "service did not take over"
        hb = [m for m in ap.received if m.get_type() == "HEARTBEAT"]
        assert hb and (hb[0].get_srcSystem(), hb[0].get_srcComponent()) == (1, 191)
        proc.send_signal(signal.SIGTERM)
        rc = await asyncio.wait_for(proc.wait(), 10.0)
        err = (await proc.stderr.read()).decode()
        assert rc == 0, err[-2000:]
        assert ap.mode == 10                        # AUTO again
        lines = [json.loads(x) for x in err.splitlines() if x.startswith("{")]
        assert any(x.get("event") == "stopped" for x in lines)
        assert (tmp_path / "run" / "decisions.jsonl").stat().st_size > 0
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
        await ap.close()


async def test_run_process_ends_past_a_thread_that_never_returns(tmp_path):
    """The daemon's process ends with the service's exit status once its bounded shutdown is done,
    even if a thread it does not own never returns (a native runtime's callback thread, a plugin's):
    the interpreter's finalization - which would wait for that thread forever, or terminate it in
    the middle of native code and abort (CPython gh-87135) - is not run.  The log and the records
    are complete all the same."""
    ap = FakeAutopilot(time_scale=10.0, hb_period_s=0.05)
    url = await ap.start()
    env = _run_env(url)
    prog = ("import sys, threading\n"
            "from service.cli import main\n"
            "threading.Thread(target=threading.Event().wait, name='never-returns').start()\n"
            "sys.argv = ['usv-colav', 'run', '--records', sys.argv[1]]\n"
            "sys.exit(main())\n")
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-c", prog, str(tmp_path / "run"), cwd=str(REPO), env=env,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        for _ in range(300):                       # <= 15 s: interpreter start, warm-up, link up
            if any(m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191 for m in ap.received):
                break
            await asyncio.sleep(0.05)
        else:
            pytest.fail("the service never sent its heartbeat")
        await asyncio.sleep(1.0)                   # a few decision cycles written
        proc.send_signal(signal.SIGTERM)
        rc = await asyncio.wait_for(proc.wait(), 15.0)
        err = (await proc.stderr.read()).decode()
        assert rc == 0, err[-2000:]
        lines = [json.loads(x) for x in err.splitlines() if x.startswith("{")]
        assert lines and lines[-1].get("event") == "stopped"   # the last log line was flushed
        recs = (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()
        assert recs and all(json.loads(r) for r in recs)        # every record whole
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
        await ap.close()
