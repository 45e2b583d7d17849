"""docs/security.md names every refusal counter the service exposes, as the code names them."""

from __future__ import annotations

import re
from pathlib import Path

from protocols.mavlink.signing import REASONS as SIGNING_REASONS
from protocols.nmea import STAT_KEYS
from protocols.schemas import PARSE_REASONS
from service.plausibility import NMEA_ACCEPTED
from service.tracks import REJECT_KEYS

DOC = (Path(__file__).resolve().parents[2] / "docs" / "security.md").read_text()
GATE_REASONS = ("rate_limited", "too_large", "unreadable")    # service.publish.ZenohPublisher.admit


def _listed(edge: str) -> set[str]:
    head = f"* `rej.{edge}.<reason>` for "
    i = DOC.find(head)
    assert i >= 0, f"no rej.{edge} list in docs/security.md"
    block = re.split(r"\n\* |\n\n", DOC[i + len(head):], maxsplit=1)[0]
    return set(re.findall(r"`([a-z0-9_]+)`", block))


def test_security_doc_lists_every_refusal_counter():
    assert _listed("nmea") == {k for k in STAT_KEYS if k not in NMEA_ACCEPTED}
    assert _listed("zenoh") == set(PARSE_REASONS) | set(GATE_REASONS)
    assert _listed("tracks") == set(REJECT_KEYS)
    assert _listed("mavlink") == {"bad_bytes", "param_value", "foreign_component"} | set(SIGNING_REASONS)
    for name in ("tracks_in_received", "tracks_in_rejected", "rejected_total", "rej.clock.jump",
                 "rej.clock.invalid", "rej.clock.reboot_unconfirmed", "rej.own_ship.invalid",
                 "rej.own_ship.speed", "rej.own_ship.innovation"):
        assert f"`{name}`" in DOC, name


def test_publisher_reasons_are_the_documented_ones():
    import inspect

    from service import publish

    src = inspect.getsource(publish.ZenohPublisher.admit)
    assert set(re.findall(r'reason, detail = "([a-z_]+)"', src)) == set(GATE_REASONS)
