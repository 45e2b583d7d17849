"""The campaign command line: reached through ``usv-colav`` (entry-point plugin), clear errors, compare."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from campaign.cli import main
from campaign.score import score_run
from campaign.truth import GroundTruth, TargetTruth

BIN = Path(sys.executable).parent


def _result(case: str, offset_m: float) -> dict:
    t = np.arange(0.0, 300.0, 0.5)
    n, e = 5.0 * t, np.zeros_like(t)
    tg = TargetTruth("T", 200000001, 1200.0 - 5.0 * t, np.full_like(t, offset_m), np.full_like(t, np.pi),
                     np.full_like(t, 5.0))
    gt = GroundTruth(case, t, n, e, np.zeros_like(t), np.full_like(t, 5.0), ("AUTO",) * len(t), (tg,),
                     ((0.0, 0.0), (1400.0, 0.0)), 50.0, 300.0)
    return {"case": case, "source": "random", "kind": "head_on", "scenario": f"/nowhere/{case}.toml",
            "wall_s": 1.0, "sim_s": 300.0, "score": score_run(gt).to_dict(), "track": gt.decimated()}


def _write(d: Path, results: list[dict]) -> Path:
    (d / "results").mkdir(parents=True)
    for r in results:
        (d / "results" / f"{r['case']}.json").write_text(json.dumps(r))
    return d


def test_usv_colav_finds_the_campaign_command():
    out = subprocess.run([str(BIN / "usv-colav"), "campaign", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "run" in out.stdout and "replay" in out.stdout
    # the service's own commands still parse as before
    out = subprocess.run([str(BIN / "usv-colav"), "check-config"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "[decision]" in out.stdout


def test_report_of_an_empty_directory_is_a_clear_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results" in capsys.readouterr().err


def test_unknown_source_is_a_clear_error(tmp_path, capsys):
    assert main(["run", "--source", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "c"),
                 "--no-progress"]) == 2
    assert "missing.toml" in capsys.readouterr().err


def test_compare_same_and_different_outcomes(tmp_path, capsys):
    a = _write(tmp_path / "a", [_result("c1", 80.0), _result("c2", 120.0)])
    b = _write(tmp_path / "b", [_result("c1", 82.0), _result("c2", 30.0)])     # c2 now passes inside R
    assert main(["compare", str(a), str(a)]) == 0
    assert "2 of 2 cases" in capsys.readouterr().out
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "1 of 2 cases" in out and "near_miss" in out            # 30 m < 0.8 R


def test_compare_prints_the_goals_side_by_side_and_lists_only_what_changed(tmp_path, capsys):
    """The before / after figures of a change: every goal over the cases both campaigns have, A's and
    B's value and verdict; ``--changed`` lists the cases whose outcome changed, not the others."""
    a = _write(tmp_path / "a", [_result("c1", 80.0), _result("c2", 120.0), _result("c3", 90.0)])
    b = _write(tmp_path / "b", [_result("c1", 80.0), _result("c2", 30.0)])     # c3 only in A
    assert main(["compare", str(a), str(b), "--changed"]) == 1
    out = capsys.readouterr().out
    goals = [ln for ln in out.splitlines() if ln.startswith("| runs below the safety radius")]
    assert goals == ["| runs below the safety radius == 0 runs | 0 PASS | 1 FAIL |"], out
    assert "2 cases in both" in out
    listed = [ln.split("|")[1].strip() for ln in out.splitlines() if ln.startswith("| c") and ln[3:4].isdigit()]
    assert listed == ["c2"], out                                    # c1 the same, c3 not in B
    assert "1 of 2 cases with the same outcomes" in out and "(1 listed" in out
    assert main(["compare", str(a), str(tmp_path / "none")]) == 2
    assert "no results" in capsys.readouterr().err
    other = _write(tmp_path / "other", [_result("c9", 80.0)])
    assert main(["compare", str(a), str(other)]) == 2
    assert "no case in common" in capsys.readouterr().err


def test_report_prints_the_goals_and_writes_both_files(tmp_path, capsys):
    d = _write(tmp_path / "c", [_result("c1", 80.0), _result("c2", 30.0)])
    assert main(["report", str(d)]) == 0
    out = capsys.readouterr().out
    assert "runs below the safety radius == 0 runs" in out and "1 FAIL" in out
    assert (d / "report.html").is_file() and (d / "summary.md").is_file()


def test_the_local_workers_quiet_settings_are_dask_settings():
    """QUIET_WORKER names settings Dask has (a misspelt key would be set and silently ignored)."""
    import dask
    import distributed  # noqa: F401  (loads distributed's defaults into dask.config)

    from campaign.runner import QUIET_WORKER

    for key in QUIET_WORKER:
        dask.config.get(key)                       # KeyError if Dask has no such setting
    with dask.config.set(QUIET_WORKER):
        assert dask.config.get("distributed.worker.profile.enabled") is False
