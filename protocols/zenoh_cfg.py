"""Zenoh configuration builder and key-expression helpers (eclipse-zenoh 1.10).

House rule (DEVELOPERS.md): never a plain ``zenoh.Config()`` with its defaults.  Every config
built here sets multicast scouting and gossip explicitly (off unless asked), and explicit
endpoints (``tcp/127.0.0.1:PORT`` in tests).  Values go in with ``Config.insert_json5``.

Key expressions: ``usv/<vessel>/colav/<leaf>`` (see :func:`key_expr`, docs/zenoh.md).

Security (docs/zenoh.md, docs/security.md): :func:`security_extra` maps TLS certificates and
user/password authentication onto Zenoh's ``transport/link/tls/*`` and ``transport/auth/usrpwd/*``
keys, for :func:`make_config`'s ``extra``; :func:`insecure_listeners` names the endpoints that listen
beyond loopback without TLS.
"""

from __future__ import annotations

import json
import re
import socket
from collections.abc import Mapping, Sequence
from typing import Any

import zenoh

from protocols.netutil import free_port

MODES = ("peer", "client", "router")

DEFAULT_PREFIX = "usv/{vessel}/colav"
LEAVES = ("decision", "tracks", "status", "alive", "tracks_in")
"""Standard leaves under the prefix: out: decision, tracks, status; liveliness: alive; in: tracks_in."""

_VESSEL_RE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
_CHUNK_RE = re.compile(r"^[A-Za-z0-9_\-.]{1,64}$")
_ENDPOINT_RE = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


def validate_vessel(vessel: str) -> str:
    """Return ``vessel`` if it is safe as one key-expression chunk, else raise ValueError.

    Allowed: letters, digits, ``_`` and ``-`` (1-64 chars).  Key-expression syntax
    characters (``/ * $ # ? @``), spaces and empty names are refused.
    """
    if not isinstance(vessel, str) or not _VESSEL_RE.match(vessel):
        raise ValueError(
            f"invalid vessel name {vessel!r}: use 1-64 of [A-Za-z0-9_-] (no '/', '*', '$', '#', '?', '@', spaces)")
    return vessel


def validate_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it is a Zenoh locator such as ``tcp/127.0.0.1:7447``, else raise ValueError."""
    if not isinstance(endpoint, str) or not _ENDPOINT_RE.match(endpoint):
        raise ValueError(f"invalid zenoh endpoint {endpoint!r} (expected e.g. tcp/127.0.0.1:7447)")
    return endpoint


def key_prefix(vessel: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``usv/<vessel>/colav`` (the prefix template may be configured; ``{vessel}`` is substituted)."""
    validate_vessel(vessel)
    p = prefix.format(vessel=vessel).strip("/")
    chunks = p.split("/")
    if not p or any(not _CHUNK_RE.match(c) for c in chunks):
        raise ValueError(f"invalid key prefix {p!r}: chunks must be [A-Za-z0-9_.-], no wildcards")
    return p


def key_expr(vessel: str, leaf: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``usv/<vessel>/colav/<leaf>``, e.g. ``key_expr("alpha", "decision")``.

    ``leaf`` may hold several ``/``-separated chunks; wildcards are refused (these keys are
    for put/declare_publisher; subscribe with wildcards by writing the expression yourself).
    """
    leaf = leaf.strip("/")
    if not leaf or any(not _CHUNK_RE.match(c) for c in leaf.split("/")):
        raise ValueError(f"invalid key leaf {leaf!r}")
    return f"{key_prefix(vessel, prefix)}/{leaf}"


def make_config(
    mode: str = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    multicast_scouting: bool = False,
    gossip: bool = False,
    extra: dict[str, Any] | None = None,
) -> zenoh.Config:
    """A ``zenoh.Config`` with explicit scouting and endpoints.

    ``mode``: peer | client | router.  ``listen`` / ``connect``: endpoint strings such as
    ``tcp/127.0.0.1:7447``.  ``multicast_scouting`` / ``gossip`` default to off.  ``extra``:
    further ``{json5 key path: value}`` pairs passed to ``insert_json5`` (e.g.
    ``{"timestamping/enabled": True}``).  Raises ValueError on a bad argument.
    """
    if mode not in MODES:
        raise ValueError(f"zenoh mode must be one of {MODES}, got {mode!r}")
    for ep in (*listen, *connect):
        validate_endpoint(ep)
    if mode == "client" and not connect:
        raise ValueError("client mode needs at least one connect endpoint")
    cfg = zenoh.Config()  # immediately overridden below: never used with its defaults
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(bool(multicast_scouting)))
    cfg.insert_json5("scouting/gossip/enabled", json.dumps(bool(gossip)))
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    for key, value in (extra or {}).items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


TLS_KEYS = ("root_ca_certificate", "listen_certificate", "listen_private_key", "connect_certificate",
            "connect_private_key", "enable_mtls", "verify_name_on_connect")
"""Zenoh 1.x ``transport/link/tls`` settings (file paths, and two booleans)."""


def security_extra(tls: Mapping[str, Any] | None = None, user: str | None = None,
                   password: str | None = None, dictionary_file: str | None = None) -> dict[str, Any]:
    """``{json5 key path: value}`` for :func:`make_config`'s ``extra``: the TLS settings present in
    ``tls`` (keys of :data:`TLS_KEYS`; ``None`` values left out) under ``transport/link/tls``, and
    user/password authentication under ``transport/auth/usrpwd``: ``user`` + ``password`` are what
    this session presents when it connects, ``dictionary_file`` (``user:password`` lines) what it
    accepts from peers that connect to it.  Raises ValueError on an unknown TLS key or a user
    without a password."""
    out: dict[str, Any] = {}
    for k, v in (tls or {}).items():
        if k not in TLS_KEYS:
            raise ValueError(f"unknown zenoh TLS setting {k!r} (one of {', '.join(TLS_KEYS)})")
        if v is not None:
            out[f"transport/link/tls/{k}"] = v
    if (user is None) != (password is None):
        raise ValueError("zenoh user/password authentication needs both a user and a password")
    if user is not None:
        out["transport/auth/usrpwd/user"] = user
        out["transport/auth/usrpwd/password"] = password
    if dictionary_file is not None:
        out["transport/auth/usrpwd/dictionary_file"] = dictionary_file
    return out


_LOOPBACK_HOSTS = ("127.", "localhost", "[::1]", "::1")


def insecure_listeners(listen: Sequence[str]) -> list[str]:
    """The endpoints of ``listen`` that accept connections beyond this computer without TLS
    (anything but ``tls/`` and ``quic/`` on an address other than loopback; ``unixsock-stream``
    is local)."""
    out = []
    for ep in listen:
        proto, _, addr = ep.partition("/")
        if proto in ("tls", "quic", "unixsock-stream"):
            continue
        if not addr.startswith(_LOOPBACK_HOSTS):
            out.append(ep)
    return out


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` right now (``protocols.netutil.free_port``).  For tests."""
    return free_port(socket.SOCK_STREAM, host)


def loopback_endpoint(port: int | None = None) -> str:
    """``tcp/127.0.0.1:PORT`` (a free port when ``port`` is None)."""
    return f"tcp/127.0.0.1:{free_tcp_port() if port is None else int(port)}"


def loopback_pair(port: int | None = None) -> tuple[zenoh.Config, zenoh.Config, str]:
    """Two peer configs on loopback: the first listens on ``tcp/127.0.0.1:PORT``, the second
    connects to it; scouting and gossip off.  Returns ``(listener_cfg, connector_cfg, endpoint)``.
    """
    ep = loopback_endpoint(port)
    return make_config(listen=[ep]), make_config(connect=[ep]), ep
