"""MAVLink 2 signing end to end (issue 10, build 5): the plant signs and requires signatures as
ArduPilot does (a key installed, unsigned input dropped), the service signs with the same passphrase
(``mavlink.signing.key_file``).  The canonical encounters pass through the signed loop; nothing the
service sent was refused, nothing the plant sent was refused; an unsigned GCS cannot change the mode."""

from __future__ import annotations

import pytest

from e2e_harness import ROVER_HOLD, SCENARIOS, Gcs, assert_safe_and_completed, run_closed_loop, wait_until

from protocols.mavlink.signing import load_key_file

pytestmark = pytest.mark.e2e
PASSPHRASE = "e2e-signing-passphrase"


def _key_file(tmp_path):
    p = tmp_path / "signing.key"
    p.write_text(PASSPHRASE + "\n")
    p.chmod(0o600)
    return p


GIVE_WAY = ("head_on", "crossing_starboard", "overtaking", "table3", "mixed_traffic")
STAND_ON_OR_CLUTTER = ("crossing_port", "being_overtaken", "clutter_20", "clutter_50")


@pytest.mark.parametrize("scenario", GIVE_WAY + STAND_ON_OR_CLUTTER)
async def test_signed_loop_passes_the_canonical_scenarios(tmp_path, scenario):
    """Every canonical scenario (config/scenarios) through the signed loop: safe, mission completed
    (the two clutter benchmarks: safe), no frame refused either way; the give-way ones with a
    takeover and a hand-back."""
    key_file = _key_file(tmp_path)
    seen: dict = {}

    async def during(ctx):
        seen["plant_signing"] = ctx.plant.vehicle.signing

    run = await run_closed_loop(SCENARIOS / f"{scenario}.toml", tmp_path, during=during,
                                extra={"mavlink": {"signing": {"key_file": str(key_file)}}},
                                plant_kw={"signing_key": load_key_file(key_file)})
    svc = run.service
    plant_sig = seen["plant_signing"]
    assert plant_sig.enabled and plant_sig.stats.good > 100, plant_sig.stats
    assert plant_sig.stats.rejected_total == 0, plant_sig.stats.rejected      # all we sent was signed
    assert svc.link.signer.stats.good > 500 and svc.link.signer.stats.rejected_total == 0
    if scenario in GIVE_WAY:
        assert svc.guidance.stats.engagements >= 1 and svc.guidance.stats.resumes >= 1
    if scenario.startswith("clutter"):
        # the decision-load benchmarks: an 8 km leg in 120 s, never meant to be completed - safe only
        s = run.summary
        assert s["collisions"] == 0 and run.min_separation_m >= s["safety_radius_m"], s["targets"]
    else:
        assert_safe_and_completed(run)
    print(f"signed {scenario}: min separation {run.min_separation_m:.1f} m, service verified "
          f"{svc.link.signer.stats.good} frames, plant {plant_sig.stats.good}")


async def test_signed_plant_refuses_an_unsigned_gcs_mode_change(tmp_path):
    """A second, unsigned client (a GCS without the key) asks HOLD mid-avoidance: refused, counted;
    the service keeps avoiding and the mission completes."""
    key_file = _key_file(tmp_path)
    seen: dict = {}

    async def during(ctx):
        assert await wait_until(lambda: ctx.svc.guidance.state.value == "avoid", 30)
        gcs = await Gcs.connect(ctx.plant.client_urls[0])
        try:
            for _ in range(3):
                gcs.set_mode(ROVER_HOLD)
            assert await wait_until(lambda: ctx.plant.vehicle.signing.stats.rejected.get("unsigned", 0) >= 3, 5)
            seen["rejected"] = dict(ctx.plant.vehicle.signing.stats.rejected)
        finally:
            await gcs.close()

    run = await run_closed_loop(SCENARIOS / "head_on.toml", tmp_path, during=during,
                                extra={"mavlink": {"signing": {"key_file": str(key_file)}}},
                                plant_kw={"signing_key": load_key_file(key_file)})
    assert seen["rejected"].get("unsigned", 0) >= 3
    assert ROVER_HOLD not in [m for _, m in run.modes], run.modes
    assert run.service.guidance.stats.overrides == 0
    assert_safe_and_completed(run)
