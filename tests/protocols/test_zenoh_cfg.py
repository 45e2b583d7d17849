"""Tests of protocols.zenoh_cfg: config builder, key expressions, loopback pub/sub."""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from protocols.schemas import StatusMsg, parse_external_tracks
from protocols.zenoh_cfg import (
    free_tcp_port,
    key_expr,
    key_prefix,
    loopback_pair,
    make_config,
    validate_vessel,
)


def _get(cfg: zenoh.Config, key: str):
    return json.loads(cfg.get_json(key))


def test_make_config_is_explicit():
    cfg = make_config(listen=["tcp/127.0.0.1:7447"], connect=["tcp/127.0.0.1:7448"])
    assert _get(cfg, "mode") == "peer"
    assert _get(cfg, "scouting/multicast/enabled") is False
    assert _get(cfg, "scouting/gossip/enabled") is False
    assert _get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _get(cfg, "connect/endpoints") == ["tcp/127.0.0.1:7448"]


def test_make_config_options_and_errors():
    cfg = make_config(mode="client", connect=["tcp/127.0.0.1:7447"], multicast_scouting=True, gossip=True)
    assert _get(cfg, "mode") == "client"
    assert _get(cfg, "scouting/multicast/enabled") is True and _get(cfg, "scouting/gossip/enabled") is True
    with pytest.raises(ValueError):
        make_config(mode="broker")
    with pytest.raises(ValueError):
        make_config(listen=["127.0.0.1:7447"])
    with pytest.raises(ValueError):
        make_config(mode="client")


def test_loopback_pair():
    a, b, ep = loopback_pair()
    port = int(ep.rsplit(":", 1)[1])
    assert ep == f"tcp/127.0.0.1:{port}" and 0 < port < 65536
    assert _get(a, "listen/endpoints") == [ep] and _get(b, "connect/endpoints") == [ep]
    assert _get(a, "connect/endpoints") == [] and _get(b, "listen/endpoints") == []
    assert isinstance(free_tcp_port(), int)


def test_key_expressions():
    assert key_prefix("alpha") == "usv/alpha/colav"
    assert key_expr("alpha", "decision") == "usv/alpha/colav/decision"
    assert key_expr("usv-1_b", "tracks_in") == "usv/usv-1_b/colav/tracks_in"
    assert key_expr("alpha", "status", prefix="fleet/{vessel}") == "fleet/alpha/status"
    for bad in ("", "a/b", "a*", "**", "a$b", "a b", "a#", "a?", "a@b", "x" * 65):
        with pytest.raises(ValueError):
            validate_vessel(bad)
        with pytest.raises(ValueError):
            key_expr(bad, "decision")
    for bad_leaf in ("", "*", "a/**", "a b"):
        with pytest.raises(ValueError):
            key_expr("alpha", bad_leaf)


def test_pub_sub_json_over_loopback():
    cfg_pub, cfg_sub, _ = loopback_pair()
    key = key_expr("testboat", "status")
    received: list[bytes] = []
    got = threading.Event()

    def on_sample(sample):
        received.append(sample.payload.to_bytes())
        got.set()

    pub_s = sub_s = None
    try:
        pub_s = zenoh.open(cfg_pub)
        sub_s = zenoh.open(cfg_sub)
        sub = sub_s.declare_subscriber(key, on_sample)
        pub = pub_s.declare_publisher(key)
        msg = StatusMsg(vessel="testboat", state="transit", link_up=True, counters={"nmea_bad": 2})
        deadline = time.monotonic() + 10.0
        for _ in range(100):  # until the sessions have met (bounded: 100 x 0.1 s, 10 s)
            pub.put(msg.to_json_bytes())
            if got.wait(0.1) or time.monotonic() > deadline:
                break
        assert received, "no sample within 10 s"
        back = StatusMsg.model_validate_json(received[0])
        assert back == msg
        sub.undeclare()
    finally:
        if pub_s is not None:
            pub_s.close()
        if sub_s is not None:
            sub_s.close()


def test_external_tracks_over_loopback():
    cfg_a, cfg_b, _ = loopback_pair()
    key = key_expr("testboat", "tracks_in")
    results = []
    got = threading.Event()
    payload = json.dumps({"id": "radar-7", "stamp_unix_s": 1.7e9, "north_m": 100.0, "east_m": -20.0,
                          "vn_mps": 0.0, "ve_mps": 2.0}).encode()
    a = b = None
    try:
        a = zenoh.open(cfg_a)
        b = zenoh.open(cfg_b)
        b.declare_subscriber(key, lambda s: (results.append(parse_external_tracks(s.payload.to_bytes())), got.set()))
        for _ in range(100):
            a.put(key, payload)
            if got.wait(0.1):
                break
        assert results and results[0].ok and results[0].tracks[0].id == "radar-7"
    finally:
        if a is not None:
            a.close()
        if b is not None:
            b.close()
