"""tools/demo.py's own accounting: the decisions lost after the subscriber joined (gaps in ``seq``,
and those after the last one received, from the service's count), and the service's cycle as its
``event=stopped`` line gives it (issue 11: "0 lost decisions after join ... printed by the demo")."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("usv_colav_demo_tool", ROOT / "tools/demo.py")
demo = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(demo)

STOPPED = ("2026-12-24 02:04:12 INFO usv_colav.app event=stopped wall_s=0.02 state=transit cycles=493 "
           "decisions=493 skipped_periods=0 busy=1007 decide_ms_mean=1.1 decide_ms_max=19.9 autopilot_s=299.9 "
           "rate=49.4 setpoints=758 engagements=1 resumes=1 overrides=0 link_bad_bytes=0")


def test_gaps_and_the_tail_are_lost():
    assert demo.seq_report([3, 4, 5], 6) == (3, 5, 3, 0, [])            # joined at 3, nothing lost after
    assert demo.seq_report([0, 1, 2, 5, 6], 7) == (0, 6, 5, 2, [(2, 2)])
    # the last 3 published never arrived: lost too, though no gap between those received shows it
    assert demo.seq_report([0, 1, 2, 5, 6], 10) == (0, 6, 5, 5, [(2, 2), (6, 3)])
    assert demo.seq_report([0, 1, 2], None) == (0, 2, 3, 0, [])           # no service count: gaps only
    assert demo.seq_report([], 5) == (-1, -1, 0, 0, [])                   # never joined: nothing "after"


def test_service_cycle_from_its_stopped_line():
    log = "\n".join(["event=started vessel=demo", STOPPED, "shutdown done"])
    c = demo.service_cycle(log)
    assert (c["decisions"], c["busy"], c["skipped_periods"], c["autopilot_s"]) == ("493", "1007", "0", "299.9")
    assert demo.service_cycle("event=started vessel=demo\n") is None
