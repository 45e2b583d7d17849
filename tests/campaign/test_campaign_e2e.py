"""A small campaign end to end on the real engine (Dask LocalCluster, 2 worker processes), resumed,
reported, and the HTML report rendered in headless Chromium; lockstep agrees with full mode."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from campaign.lockstep import LockstepRun, lockstep_config
from campaign.report import write_report
from campaign.runner import DEFAULT_CONFIG, CampaignSpec, run_campaign, run_full
from campaign.score import score_run
from campaign.sources import SCENARIO_DIR
from campaign.truth import GroundTruth
from service.config import load_config
from sim.scenario import load_scenario

pytestmark = pytest.mark.e2e

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("campaign")
    spec = CampaignSpec(sources=[str(SCENARIO_DIR / "head_on.toml"), str(SCENARIO_DIR / "crossing_port.toml"),
                                 "random:8"], out=out, workers=2, seed=7)
    rec = run_campaign(spec, progress=False)
    assert rec["errors"] == {}, rec["errors"]
    assert rec["cases"] == 10 and rec["ran"] == 10
    return out


def test_ten_cases_each_with_a_scored_result_and_a_replayable_scenario(campaign_dir):
    res = [json.loads(p.read_text()) for p in sorted((campaign_dir / "results").glob("*.json"))]
    assert len(res) == 10
    for r in res:
        assert Path(r["scenario"]).is_file()
        load_scenario(r["scenario"])                      # replays with make demo --scenario FILE
        s = r["score"]
        assert s["targets"] and s["min_separation_m"] > 0
        assert r["track"]["own"][0]
    lines = (campaign_dir / "results.jsonl").read_text().splitlines()
    assert len(lines) == 10


def test_a_rerun_skips_done_cases_and_runs_a_missing_one(campaign_dir):
    victim = sorted((campaign_dir / "results").glob("random-*.json"))[0]
    victim.unlink()
    spec = CampaignSpec(sources=[str(SCENARIO_DIR / "head_on.toml"), str(SCENARIO_DIR / "crossing_port.toml"),
                                 "random:8"], out=campaign_dir, workers=1, seed=7)
    rec = run_campaign(spec, progress=False)
    assert rec["ran"] == 1 and rec["skipped"] == 9 and victim.is_file()


def test_a_result_made_by_other_code_is_run_again(campaign_dir):
    # make clean keeps runs/ (a newcomer's review): a result another version of the code (or config)
    # made must not be reported as today's.  The fingerprint is the runner's, in every result.
    res = sorted((campaign_dir / "results").glob("random-*.json"))
    fps = {json.loads(p.read_text())["fingerprint"] for p in res}
    assert len(fps) == 1 and len(next(iter(fps))) == 16
    old = json.loads(res[1].read_text())
    old["fingerprint"] = "0" * 16
    res[1].write_text(json.dumps(old))
    legacy = json.loads(res[2].read_text())
    del legacy["fingerprint"]                                   # from before fingerprints
    res[2].write_text(json.dumps(legacy))
    spec = CampaignSpec(sources=[str(SCENARIO_DIR / "head_on.toml"), str(SCENARIO_DIR / "crossing_port.toml"),
                                 "random:8"], out=campaign_dir, workers=1, seed=7)
    rec = run_campaign(spec, progress=False)
    assert rec["ran"] == 2 and rec["stale"] == 2 and rec["skipped"] == 8
    assert json.loads(res[1].read_text())["fingerprint"] == rec["fingerprint"]
    assert json.loads(res[2].read_text())["fingerprint"] == rec["fingerprint"]


def test_report_renders_in_headless_chromium(campaign_dir, tmp_path):
    html, md = write_report(campaign_dir)
    text = html.read_text()
    assert "<table id='goals'>" in text and "PASS" in text or "FAIL" in text
    assert "runs below the safety radius" in md.read_text()
    if CHROMIUM is None:
        pytest.skip("chromium not installed (Debian package 'chromium'; make test installs it as root)")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", html.as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    assert 'id="goals"' in dom and "<svg" in dom and "runs below the safety radius" in dom
    shot = tmp_path / "report.png"
    subprocess.run([CHROMIUM, *flags, f"--screenshot={shot}", "--window-size=1280,1600", html.as_uri()],
                   capture_output=True, timeout=120)
    assert shot.is_file() and shot.stat().st_size > 10_000
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.std() > 0.05, "blank screenshot"


def _lockstep(name: str):
    sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
    return score_run(LockstepRun(sc, lockstep_config(load_config(DEFAULT_CONFIG), sc)).run().truth)


def _full(name: str, tmp_path):
    sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
    # 10x: on 2 cores the plant, the service and the Zenoh subscriber keep up with it (host_health)
    truth = run_full(SCENARIO_DIR / f"{name}.toml", tmp_path / name, speedup=10.0)
    return score_run(GroundTruth.from_truth_jsonl(truth, sc))


@pytest.mark.parametrize("name", ["head_on", "crossing_starboard"])
def test_lockstep_agrees_with_full_mode(name, tmp_path):
    a, b = _lockstep(name), _full(name, tmp_path)
    ta, tb = a.targets[0], b.targets[0]
    assert (ta.encounter, ta.action, ta.first_side) == (tb.encounter, tb.action, tb.first_side)
    assert abs(a.min_separation_m - b.min_separation_m) <= 5.0, (a.min_separation_m, b.min_separation_m)
    assert a.mission_completed and b.mission_completed
    assert a.engagements == b.engagements == 1 and not a.never_handed_back and not b.never_handed_back
    assert set(a.flags) == set(b.flags)
