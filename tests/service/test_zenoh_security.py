"""Zenoh security (issue 10, build 8): tracks_in rate/size limits, the rejected-payload log summary,
and TLS + user/password authentication from the example config (config/zenoh-secure.example.toml),
checked through the service's own config builder and on loopback TLS with a throw-away certificate."""

from __future__ import annotations

import asyncio
import json
import logging
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from protocols.schemas import parse_external_tracks
from protocols.zenoh_cfg import free_tcp_port, insecure_listeners, make_config, security_extra
from service.config import ConfigError, ZenohConfig, load_config
from service.publish import RejectLog, TokenBucket, ZenohPublisher

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "config" / "zenoh-secure.example.toml"


def _get(cfg: zenoh.Config, key: str):
    return json.loads(cfg.get_json(key))


def _track(i: int = 0, **kw) -> dict:
    return {"id": f"r{i}", "stamp_unix_s": 1.7e9, "north_m": 100.0 + i, "east_m": 0.0, "course_deg": 90.0,
            "speed_mps": 2.0, **kw}


# -- tracks_in limits -----------------------------------------------------------------------------


def _publisher(**zkw) -> ZenohPublisher:
    return ZenohPublisher(load_config(None, zenoh=zkw).zenoh, "t1")


def test_rate_limit_counts_every_payload_by_reason():
    pub = _publisher(tracks_in_rate_hz=10.0, tracks_in_burst=5)
    good = json.dumps(_track()).encode()
    # 50 payloads within 0.49 s: the burst (5) plus ~4.9 refilled tokens pass, the rest are rate_limited
    res = [pub.admit(good, 100.0 + 0.01 * i) for i in range(50)]
    ok = sum(r is not None for r in res)
    st = pub.stats
    assert ok == 9
    assert st.received_in == 50 and st.accepted_in == ok and st.rejected_in == 50 - ok
    assert st.rejected_by_reason == {"rate_limited": 50 - ok}
    assert st.accepted_tracks_in == ok
    # after a quiet second the bucket is full again
    assert pub.admit(good, 102.0) is not None


def test_size_and_track_count_limits_before_parsing():
    pub = _publisher(tracks_in_max_bytes=1024, tracks_in_max_tracks=3, tracks_in_rate_hz=1000.0,
                     tracks_in_burst=1000)
    t = 0.0
    big = json.dumps(_track(source="x" * 2000)).encode()
    assert len(big) > 1024
    assert pub.admit(big, t) is None
    four = json.dumps([_track(i) for i in range(4)]).encode()
    assert pub.admit(four, t) is None
    batch4 = json.dumps({"schema_version": 1, "tracks": [_track(i) for i in range(4)]}).encode()
    assert pub.admit(batch4, t) is None
    three = pub.admit(json.dumps([_track(i) for i in range(3)]).encode(), t)
    assert three is not None and len(three.tracks) == 3
    assert pub.admit(None, t) is None
    assert pub.admit(b"{oops", t) is None
    st = pub.stats
    assert st.rejected_by_reason == {"too_large": 1, "too_many_tracks": 2, "unreadable": 1, "invalid_json": 1}
    assert st.received_in == 6 and st.accepted_in == 1 and st.accepted_tracks_in == 3 and st.rejected_in == 5


def test_parse_limits_are_capped_by_the_schema():
    r = parse_external_tracks(json.dumps([_track(i) for i in range(300)]).encode(), max_tracks=10_000)
    assert r.reason == "too_many_tracks"
    r = parse_external_tracks(b" " * 300_000, max_bytes=10**9)
    assert r.reason == "too_large"


def test_limits_are_configurable_and_validated():
    z = load_config(None, zenoh={"tracks_in_rate_hz": 2.5, "tracks_in_max_bytes": 4096}).zenoh
    assert z.tracks_in_rate_hz == 2.5 and z.tracks_in_max_bytes == 4096
    for bad in ({"tracks_in_rate_hz": 0}, {"tracks_in_max_bytes": 10**7}, {"tracks_in_max_tracks": 257},
                {"tracks_in_burst": 0}):
        with pytest.raises(ConfigError):
            load_config(None, zenoh=bad)


def test_token_bucket():
    b = TokenBucket(2.0, 3)
    assert [b.take(0.0) for _ in range(4)] == [True, True, True, False]
    assert b.take(0.5) and not b.take(0.5)
    assert not b.take(0.4)          # time going backwards adds nothing


def test_reject_log_one_line_per_interval(caplog):
    lg = logging.getLogger("test.rejectlog")
    rl = RejectLog(lg, "tracks_in_rejected", interval_s=10.0)
    with caplog.at_level(logging.INFO, logger="test.rejectlog"):
        for i in range(1000):                      # 1,000 rejections over 5 s
            rl.note("invalid_json" if i % 2 else "rate_limited", f"payload {i}", 100.0 + i * 0.005)
        assert rl.lines == 1                       # the first one, at once
        rl.flush(105.0)
        assert rl.lines == 1                       # interval not over yet
        rl.flush(110.5)
        assert rl.lines == 2
        rl.flush(130.0)
        assert rl.lines == 2                       # nothing new: nothing written
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert "count=1 " in lines[0] and "reasons=rate_limited:1" in lines[0]
    assert "count=999 " in lines[1] and "reasons=invalid_json:500,rate_limited:499" in lines[1]


def test_publisher_logs_a_summary_not_one_line_per_payload(caplog):
    pub = _publisher(tracks_in_rate_hz=1000.0, tracks_in_burst=1000, reject_log_interval_s=10.0)
    with caplog.at_level(logging.INFO, logger="usv_colav.publish"):
        for i in range(500):
            pub.admit(b"not json", 50.0 + i * 0.001)
    msgs = [r.getMessage() for r in caplog.records if "tracks_in_rejected" in r.getMessage()]
    assert len(msgs) == 1 and pub.stats.rejected_in == 500


# -- example config through the service's builder ---------------------------------------------------


def test_secure_example_config_through_the_builder(tmp_path):
    cfg = load_config(EXAMPLE)
    z = cfg.zenoh
    assert z.listen == ["tls/0.0.0.0:7447"] and not z.multicast_scouting and not z.gossip_scouting
    assert z.tls.listen_certificate and z.tls.listen_private_key and z.tls.root_ca_certificate
    assert z.auth.dictionary_file
    assert insecure_listeners(z.listen) == []
    # the example's /etc paths are not on a test machine: a clear error names the missing file
    if not Path(z.tls.root_ca_certificate).exists():
        with pytest.raises(ValueError, match="zenoh.tls"):
            z.session_config()
    # the same config with the files present: every setting reaches Zenoh's config
    paths = {}
    for k in ("root_ca_certificate", "listen_certificate", "listen_private_key"):
        paths[k] = tmp_path / Path(getattr(z.tls, k)).name
        paths[k].write_text("placeholder\n")
    peers = tmp_path / "peers.txt"
    peers.write_text("gcs:pw\n")
    z2 = z.model_copy(update={"tls": z.tls.model_copy(update={k: str(v) for k, v in paths.items()}),
                              "auth": z.auth.model_copy(update={"dictionary_file": str(peers)})})
    zc = z2.session_config()
    assert _get(zc, "listen/endpoints") == ["tls/0.0.0.0:7447"]
    assert _get(zc, "scouting/multicast/enabled") is False and _get(zc, "scouting/gossip/enabled") is False
    assert _get(zc, "transport/link/tls/listen_certificate") == str(paths["listen_certificate"])
    assert _get(zc, "transport/link/tls/listen_private_key") == str(paths["listen_private_key"])
    assert _get(zc, "transport/link/tls/root_ca_certificate") == str(paths["root_ca_certificate"])
    assert _get(zc, "transport/link/tls/verify_name_on_connect") is True
    assert _get(zc, "transport/auth/usrpwd/dictionary_file") == str(peers)
    assert _get(zc, "transport/auth/usrpwd/user") is None


def test_auth_password_file_and_validation(tmp_path):
    pw = tmp_path / "pw"
    pw.write_text("s3cret\n")
    z = ZenohConfig(connect=["tcp/127.0.0.1:7447"], listen=[], auth={"user": "usv1", "password_file": str(pw)})
    zc = z.session_config()
    assert _get(zc, "transport/auth/usrpwd/user") == "usv1"
    assert _get(zc, "transport/auth/usrpwd/password") == "s3cret"
    bad = [
        {"listen": ["tls/127.0.0.1:7447"]},                                   # no certificate
        {"connect": ["tls/127.0.0.1:7447"], "listen": []},                     # no CA
        {"auth": {"user": "u"}},                                               # no password
        {"auth": {"password": "p"}},                                           # no user
        {"auth": {"user": "u", "password": "p", "password_file": str(pw)}},    # both
        {"tls": {"enable_mtls": True}},                                        # mTLS without a CA
    ]
    for kw in bad:
        with pytest.raises(ConfigError):
            load_config(None, zenoh=kw)
    with pytest.raises(ValueError, match="password_file"):
        ZenohConfig(auth={"user": "u", "password_file": str(tmp_path / "missing")}).session_config()


def test_security_extra_and_insecure_listeners():
    assert security_extra({"root_ca_certificate": "/ca.pem", "listen_certificate": None}, "u", "p") == {
        "transport/link/tls/root_ca_certificate": "/ca.pem", "transport/auth/usrpwd/user": "u",
        "transport/auth/usrpwd/password": "p"}
    with pytest.raises(ValueError):
        security_extra({"no_such_key": 1})
    with pytest.raises(ValueError):
        security_extra(user="u")
    assert insecure_listeners(["tcp/127.0.0.1:7447", "tcp/0.0.0.0:7447", "tls/0.0.0.0:7448",
                               "udp/192.168.1.2:7449", "tcp/localhost:1"]) == ["tcp/0.0.0.0:7447",
                                                                               "udp/192.168.1.2:7449"]


async def test_insecure_listen_warns_at_start(caplog):
    pub = ZenohPublisher(ZenohConfig(listen=["tcp/0.0.0.0:1"]), "t1", session_factory=lambda: (_ for _ in ()).throw(
        RuntimeError("no session in this test")), retry_s=(0.05, 0.05))
    with caplog.at_level(logging.WARNING, logger="usv_colav.publish"):
        await pub.start()
        await pub.close(1.0)
    assert any("event=zenoh_insecure_listen" in r.getMessage() and "tcp/0.0.0.0:1" in r.getMessage()
               for r in caplog.records)


# -- TLS + user/password on loopback ----------------------------------------------------------------


def _make_certs(d: Path) -> dict[str, Path] | None:
    """A throw-away CA and a server certificate for 127.0.0.1 / localhost (cryptography, else openssl)."""
    try:
        return _certs_cryptography(d)
    except ImportError:
        pass
    if shutil.which("openssl") is None:
        return None
    run = lambda *a: subprocess.run(["openssl", *a], check=True, capture_output=True, timeout=60)  # noqa: E731
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    run("req", "-x509", *ec, "-keyout", str(d / "ca.key"), "-out", str(d / "ca.pem"), "-days", "2",
        "-subj", "/CN=usv-colav test CA")
    run("req", *ec, "-keyout", str(d / "service.key"), "-out", str(d / "service.csr"), "-subj", "/CN=localhost")
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
                               "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n")
    run("x509", "-req", "-in", str(d / "service.csr"), "-CA", str(d / "ca.pem"), "-CAkey", str(d / "ca.key"),
        "-CAcreateserial", "-out", str(d / "service.pem"), "-days", "2", "-extfile", str(d / "ext.cnf"))
    return {"ca": d / "ca.pem", "cert": d / "service.pem", "key": d / "service.key"}


def _certs_cryptography(d: Path) -> dict[str, Path]:
    import datetime as dt
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = dt.datetime.now(dt.timezone.utc)

    def pem_key(k):
        return k.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                               serialization.NoEncryption())

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "usv-colav test CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(hours=1))
          .not_valid_after(now + dt.timedelta(days=2))
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .sign(ca_key, hashes.SHA256()))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
            .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(hours=1)).not_valid_after(now + dt.timedelta(days=2))
            .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                        x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                           critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .sign(ca_key, hashes.SHA256()))
    (d / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    (d / "service.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    (d / "service.key").write_bytes(pem_key(key))
    return {"ca": d / "ca.pem", "cert": d / "service.pem", "key": d / "service.key"}


def _client(ep: str, ca: Path | None, user: str | None, password: str | None) -> zenoh.Config:
    tls = {"root_ca_certificate": str(ca)} if ca is not None else {}
    return make_config(connect=[ep], extra=security_extra(tls, user, password))


async def test_tls_and_password_on_loopback(tmp_path):
    certs = await asyncio.to_thread(_make_certs, tmp_path)
    if certs is None:
        pytest.skip("neither the cryptography package nor openssl is available to make a test certificate")
    (tmp_path / "peers.txt").write_text("gcs:right-password\n")
    port = free_tcp_port()
    ep = f"tls/127.0.0.1:{port}"
    base = load_config(EXAMPLE)        # the example, with this test's files and a free loopback port
    z = base.zenoh.model_copy(update={
        "listen": [ep],
        "tls": base.zenoh.tls.model_copy(update={"listen_certificate": str(certs["cert"]),
                                                 "listen_private_key": str(certs["key"]),
                                                 "root_ca_certificate": str(certs["ca"])}),
        "auth": base.zenoh.auth.model_copy(update={"dictionary_file": str(tmp_path / "peers.txt")})})
    got: list[tuple] = []
    pub = ZenohPublisher(z, "t1", on_external=lambda tracks, wall: got.extend(tracks), retry_s=(0.2, 0.5))
    key = z.tracks_in_key("t1")
    sessions = []

    async def try_client(cfg: zenoh.Config, tid: str, tries: int = 20) -> bool:
        """Open a client, put a track until it arrives (bounded); False if it never does."""
        s = await asyncio.to_thread(zenoh.open, cfg)
        sessions.append(s)
        payload = json.dumps(_track(0, id=tid, stamp_unix_s=time.time()))
        for _ in range(tries):
            s.put(key, payload)
            await asyncio.sleep(0.1)
            if any(t.id == tid for t in got):
                return True
        return False

    try:
        await pub.start()
        for _ in range(100):
            if pub.session_up:
                break
            await asyncio.sleep(0.05)
        assert pub.session_up, pub.stats.as_dict()
        # a peer with the CA and the right password gets through
        assert await try_client(_client(ep, certs["ca"], "gcs", "right-password"), "good")
        # the right CA but a wrong password: the session is refused, nothing arrives
        assert not await try_client(_client(ep, certs["ca"], "gcs", "wrong"), "badpw", tries=10)
        # no password at all
        assert not await try_client(_client(ep, certs["ca"], None, None), "nopw", tries=10)
        # plain TCP to the TLS port: no Zenoh session either
        assert not await try_client(make_config(connect=[f"tcp/127.0.0.1:{port}"]), "plain", tries=10)
        assert {t.id for t in got} == {"good"}
        assert pub.stats.rejected_in == 0       # refused at the transport, before tracks_in
    finally:
        for s in sessions:
            s.close()
        await pub.close(3.0)
