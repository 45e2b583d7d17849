"""The decision log rotates by size (service.records) and the report reads every part in order."""

import json
import os

import pytest

from service.records import RotatingJsonl, part_path, parts


def _line(i: int, pad: int = 80) -> str:
    return json.dumps({"seq": i, "pad": "x" * pad}) + "\n"


def test_rotates_before_passing_max_bytes_and_keeps_backups(tmp_path):
    p = tmp_path / "decisions.jsonl"
    w = RotatingJsonl(p, max_bytes=1000, backups=2).open()
    n_line = len(_line(0))
    for i in range(40):
        w.write(_line(i))
        assert p.stat().st_size <= 1000
    w.close()
    names = sorted(q.name for q in tmp_path.iterdir())
    assert names == ["decisions.1.jsonl", "decisions.2.jsonl", "decisions.jsonl"]   # oldest deleted
    per_file = 1000 // n_line
    assert w.rotations == (40 - 1) // per_file
    # the parts, oldest first, hold the newest consecutive lines
    seqs = [json.loads(ln)["seq"] for q in parts(p) for ln in q.read_text().splitlines()]
    assert seqs == list(range(40 - len(seqs), 40)) and len(seqs) > 2 * per_file
    assert [q.name for q in parts(p)] == ["decisions.2.jsonl", "decisions.1.jsonl", "decisions.jsonl"]


def test_no_rotation_when_max_bytes_is_zero_and_reopen_appends(tmp_path):
    p = tmp_path / "d.jsonl"
    w = RotatingJsonl(p, 0, 3).open()
    for i in range(50):
        w.write(_line(i))
    w.close()
    w = RotatingJsonl(p, 0, 3).open()       # a restart appends to the same file
    assert w.size_bytes == p.stat().st_size
    w.write(_line(50))
    w.close()
    assert [q.name for q in tmp_path.iterdir()] == ["d.jsonl"] and len(p.read_text().splitlines()) == 51


def test_backups_zero_truncates_and_sizes_count_utf8_bytes(tmp_path):
    p = tmp_path / "d.jsonl"
    w = RotatingJsonl(p, 300, 0).open()
    line = json.dumps({"reason": "stand on – Rule 17"}, ensure_ascii=False) + "\n"
    assert len(line.encode()) > len(line)
    for _ in range(20):
        w.write(line)
        assert p.stat().st_size <= 300
    w.close()
    assert [q.name for q in tmp_path.iterdir()] == ["d.jsonl"] and w.rotations > 0


def test_failed_rotation_is_counted_and_logging_goes_on(tmp_path, monkeypatch, caplog):
    p = tmp_path / "d.jsonl"
    w = RotatingJsonl(p, 500, 2).open()

    def refuse(src, dst):
        raise PermissionError("read-only")

    monkeypatch.setattr(os, "replace", refuse)
    for i in range(30):
        w.write(_line(i))
    w.close()
    assert w.rotate_errors >= 1 and w.rotations == 0
    assert w.rotate_errors <= 30 * len(_line(0)) // 500 + 1     # retried once per max_bytes, not per line
    assert len(p.read_text().splitlines()) == 30                 # nothing lost
    assert "records_rotate_failed" in caplog.text


def test_bad_arguments_and_write_before_open(tmp_path):
    with pytest.raises(ValueError):
        RotatingJsonl(tmp_path / "x.jsonl", -1, 0)
    with pytest.raises(ValueError, match="not open"):
        RotatingJsonl(tmp_path / "x.jsonl", 0, 0).write("{}\n")
    assert part_path(tmp_path / "decisions.jsonl", 3).name == "decisions.3.jsonl"
    assert parts(tmp_path / "missing.jsonl") == []


def test_report_reads_the_rotated_parts_in_order(tmp_path):
    from service.report import load_run
    d = tmp_path / "run"
    w = RotatingJsonl(d / "decisions.jsonl", 2000, 5).open()
    for i in range(100):
        w.write(json.dumps({"seq": i, "t_s": i * 0.2, "decision": {"action": "keep"}}) + "\n")
    w.close()
    assert w.rotations >= 2
    (d / "truth.jsonl").write_text(json.dumps({"t_s": 0.0, "setpoint": {}, "own": {"cog_deg": 0.0}}) + "\n")
    run = load_run(d)
    assert [r["seq"] for r in run.decisions] == list(range(100 - len(run.decisions), 100))
    assert len(run.decisions) > 60 and run.truth_path == d / "truth.jsonl"   # parts are not taken as truth


def test_a_failed_reopen_raises_and_the_log_resumes_when_the_disk_does(tmp_path, monkeypatch):
    """A rotation whose reopen fails (full or read-only disk) makes write() raise OSError (the
    service counts it); the next writes try to reopen, and once that works the log goes on."""
    from pathlib import Path
    p = tmp_path / "d.jsonl"
    w = RotatingJsonl(p, 400, 2).open()
    real_open = Path.open
    broken = {"on": False}

    def flaky_open(self, *a, **k):
        if broken["on"] and self == p:
            raise OSError(28, "No space left on device")
        return real_open(self, *a, **k)

    monkeypatch.setattr(Path, "open", flaky_open)
    lines_ok = 0
    for i in range(6):
        w.write(_line(i))
        lines_ok += 1
    broken["on"] = True
    failures = 0
    for i in range(6, 12):
        try:
            w.write(_line(i))
        except OSError:
            failures += 1
    assert failures >= 1
    broken["on"] = False
    for i in range(12, 20):
        w.write(_line(i))               # resumes
    w.close()
    seqs = [json.loads(ln)["seq"] for q in parts(p) for ln in q.read_text().splitlines()]
    assert seqs[-8:] == list(range(12, 20)) and w.rotate_errors >= 1


def test_parts_beyond_backups_are_deleted_and_only_canonical_numbers_count(tmp_path):
    p = tmp_path / "decisions.jsonl"
    for k in (1, 2, 5, 7):
        part_path(p, k).write_text(_line(100 + k))
    (tmp_path / "decisions.01.jsonl").write_text(_line(0))      # not a part
    assert [q.name for q in parts(p)] == ["decisions.7.jsonl", "decisions.5.jsonl", "decisions.2.jsonl",
                                          "decisions.1.jsonl"]
    w = RotatingJsonl(p, 300, 2).open()
    for i in range(10):
        w.write(_line(i))
    w.close()
    assert sorted(q.name for q in tmp_path.glob("decisions.*.jsonl")) == \
        ["decisions.01.jsonl", "decisions.1.jsonl", "decisions.2.jsonl"]


def test_report_fallback_reads_all_parts_of_a_renamed_log(tmp_path):
    """A run whose log is not called decisions.jsonl (records.decisions_file): the report finds it
    and reads its rotated parts too, oldest first."""
    from service.report import load_run
    w = RotatingJsonl(tmp_path / "boat1_decisions.jsonl", 1500, 5).open()
    for i in range(100):
        w.write(json.dumps({"seq": i, "t_s": i * 0.2, "decision": {"action": "keep"}}) + "\n")
    w.close()
    assert w.rotations >= 2
    run = load_run(tmp_path)
    assert [r["seq"] for r in run.decisions] == list(range(100 - len(run.decisions), 100))
    assert run.decisions[-1]["seq"] == 99 and len(run.decisions) > 50
