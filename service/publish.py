"""Zenoh publishing, best-effort and off the critical path.

Keys (``zenoh.prefix`` default ``usv/{vessel}/colav``):

* ``<prefix>/decision`` — :class:`protocols.schemas.DecisionMsg`, every decision cycle;
* ``<prefix>/tracks`` — :class:`protocols.schemas.TrackTableMsg`, ``tracks_rate_hz`` (1 Hz);
* ``<prefix>/status`` — :class:`protocols.schemas.StatusMsg`, on change and ``status_rate_hz``;
* ``<prefix>/alive`` — a liveliness token while the service runs;
* subscription ``zenoh.tracks_in`` (default ``<prefix>/tracks_in``) — external tracks
  (:class:`protocols.schemas.ExternalTrackMsg`); bad payloads are rejected and counted by reason.

``tracks_in`` is an open door for anyone on the Zenoh network, so before a payload is parsed (on
Zenoh's thread) it must get a token (``zenoh.tracks_in_rate_hz``, burst ``tracks_in_burst``; else
``rate_limited``) and fit ``tracks_in_max_bytes`` (else ``too_large``); a parsed message may hold at
most ``tracks_in_max_tracks`` tracks (else ``too_many_tracks``).  Every payload is counted
(``received_in`` = ``accepted_in`` + ``rejected_in``; ``rejected_by_reason``) and rejections are
logged as one summary line per ``reject_log_interval_s`` (:class:`RejectLog`), never one per payload.

Design: the event loop only serialises a message and appends it to a bounded queue (``put_*`` never
blocks, never raises; when full the oldest message is dropped and counted).  One worker thread owns
the Zenoh session: it opens it (retrying with backoff if the peer is not there or the session
fails), declares publishers, the token and the subscriber, and drains the queue.  Subscriber
callbacks run on Zenoh's threads: they parse there and hand the result to the loop with
``loop.call_soon_threadsafe``.  Losing Zenoh therefore never stops avoidance.  The session is
closed in ``finally`` (house rule); the config always has scouting explicit and endpoints explicit
(:func:`protocols.zenoh_cfg.make_config`).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from protocols.schemas import MAX_EXTERNAL_PAYLOAD_BYTES, MAX_EXTERNAL_TRACKS, ParseResult, parse_external_tracks
from service.ratelimit import TokenBucket  # noqa: F401  (re-exported)

log = logging.getLogger("usv_colav.publish")

OnExternal = Callable[[tuple, float], None]   # (tracks, wall time received)


@dataclass
class PublishStats:
    queued: int = 0
    published: int = 0
    dropped: int = 0              # queue overflow (oldest dropped)
    put_errors: int = 0
    serialise_errors: int = 0
    session_opens: int = 0
    session_failures: int = 0
    received_in: int = 0          # tracks_in payloads, all of them
    accepted_in: int = 0          # payloads handed to the track table
    accepted_tracks_in: int = 0   # tracks in those
    rejected_in: int = 0          # payloads refused (received_in = accepted_in + rejected_in)
    rejected_by_reason: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["rejected_by_reason"] = dict(self.rejected_by_reason)
        return d

    def count_rejected(self, reason: str) -> None:
        """One rejected payload.  Called under the publisher's lock from Zenoh's thread; a new
        reason replaces the dict (copy on write), so a reader iterating it on the loop never sees
        it change size."""
        self.rejected_in += 1
        d = self.rejected_by_reason
        if reason in d:
            d[reason] += 1
        else:
            self.rejected_by_reason = {**d, reason: 1}


class RejectLog:
    """Rejected input logged as one summary line per ``interval_s``, not one line per payload.

    :meth:`note` counts a rejection (and keeps the first detail of the interval); the first one
    after a quiet interval is logged at once, the others are summed into the next line, written by
    :meth:`note` or :meth:`flush` once ``interval_s`` has passed since the last line::

        event=tracks_in_rejected count=412 since_s=10.0 reasons=rate_limited:400,invalid_json:12 first="..."
    """

    def __init__(self, logger: logging.Logger, event: str, interval_s: float = 10.0) -> None:
        self.log, self.event, self.interval_s = logger, event, float(interval_s)
        self._counts: dict[str, int] = {}
        self._first = ""
        self._last_s: float | None = None
        self.lines = 0

    def note(self, reason: str, detail: str, now_s: float) -> None:
        if not self._counts:
            self._first = f"{reason}: {detail[:120]}"
        self._counts[reason] = self._counts.get(reason, 0) + 1
        self.flush(now_s)

    def flush(self, now_s: float, force: bool = False) -> None:
        if not self._counts:
            return
        last = self._last_s
        if not force and last is not None and now_s - last < self.interval_s:
            return
        reasons = ",".join(f"{k}:{v}" for k, v in sorted(self._counts.items()))
        self.log.info("event=%s count=%d since_s=%.1f reasons=%s first=%r", self.event,
                      sum(self._counts.values()), 0.0 if last is None else now_s - last, reasons, self._first)
        self.lines += 1
        self._counts = {}
        self._last_s = now_s


class ZenohPublisher:
    """Owns the Zenoh session on a worker thread; the asyncio side only enqueues."""

    def __init__(self, zcfg, vessel: str, *, on_external: OnExternal | None = None,
                 session_factory: Callable | None = None, retry_s: tuple[float, float] = (0.5, 10.0)) -> None:
        from protocols.zenoh_cfg import key_expr, key_prefix

        self.zcfg = zcfg
        self.vessel = vessel
        prefix_tmpl = zcfg.prefix
        self.prefix = key_prefix(vessel, prefix_tmpl)
        self.keys = {leaf: key_expr(vessel, leaf, prefix_tmpl) for leaf in ("decision", "tracks", "status", "alive")}
        self.tracks_in_key = zcfg.tracks_in_key(vessel)
        self._on_external = on_external
        self._session_factory = session_factory or self._open_session
        self._retry_s = retry_s
        self.stats = PublishStats()
        # tracks_in limits (getattr: a bare settings object without them gets the schema's limits)
        self._in_lock = threading.Lock()
        self._in_bucket = TokenBucket(getattr(zcfg, "tracks_in_rate_hz", 20.0), getattr(zcfg, "tracks_in_burst", 20))
        self.in_max_bytes = int(getattr(zcfg, "tracks_in_max_bytes", MAX_EXTERNAL_PAYLOAD_BYTES))
        self.in_max_tracks = int(getattr(zcfg, "tracks_in_max_tracks", MAX_EXTERNAL_TRACKS))
        self.reject_log = RejectLog(log, "tracks_in_rejected", getattr(zcfg, "reject_log_interval_s", 10.0))
        self._q: collections.deque = collections.deque(maxlen=int(zcfg.queue_size))
        self._cv = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.session_up = False

    # -- asyncio side -------------------------------------------------------------------------------
    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        z = self.zcfg
        if not z.listen and not z.connect and not z.multicast_scouting:
            log.warning("event=zenoh_unreachable reason=%r", "zenoh is enabled with no listen or connect "
                        "endpoint and scouting off: no subscriber can reach it; set zenoh.listen, e.g. "
                        "[\"tcp/127.0.0.1:7447\"], or zenoh.connect to a router")
        from protocols.zenoh_cfg import insecure_listeners

        open_eps = insecure_listeners(z.listen)
        auth = getattr(z, "auth", None)
        if open_eps:
            log.warning("event=zenoh_insecure_listen endpoints=%s authentication=%s reason=%r", ",".join(open_eps),
                        "usrpwd" if auth is not None and auth.dictionary_file else "none",
                        "listening beyond loopback without TLS: anyone on that network can read the decisions "
                        "and inject tracks_in (rate- and size-limited); use tls/ endpoints and zenoh.auth "
                        "(docs/zenoh.md, docs/security.md)")
        self._thread = threading.Thread(target=self._worker, name="zenoh-publisher", daemon=True)
        self._thread.start()

    async def close(self, timeout_s: float = 3.0) -> None:
        self._stop.set()
        with self._cv:
            self._cv.notify_all()
        t = self._thread
        if t is not None:
            await asyncio.get_running_loop().run_in_executor(None, t.join, timeout_s)
            if t.is_alive():
                log.warning("event=zenoh_close_timeout timeout_s=%.1f", timeout_s)
        with self._in_lock:
            self.reject_log.flush(time.monotonic(), force=True)
        st = self.stats
        log.info("event=zenoh_closed queued=%d published=%d dropped=%d put_errors=%d session_opens=%d "
                 "tracks_in=%d tracks_in_accepted=%d", st.queued, st.published, st.dropped, st.put_errors,
                 st.session_opens, st.received_in, st.accepted_in)

    def put(self, leaf: str, msg) -> None:
        """Queue a pydantic message (``to_json_bytes``) or raw bytes for ``<prefix>/<leaf>``."""
        try:
            payload = msg if isinstance(msg, (bytes, bytearray)) else msg.to_json_bytes()
        except Exception:
            self.stats.serialise_errors += 1
            log.exception("event=zenoh_serialise_failed leaf=%s", leaf)
            return
        with self._cv:
            if len(self._q) == self._q.maxlen:
                self.stats.dropped += 1
            self._q.append((self.keys.get(leaf) or f"{self.prefix}/{leaf}", bytes(payload)))
            self.stats.queued += 1
            self._cv.notify()

    def put_decision(self, msg) -> None:
        self.put("decision", msg)

    def put_tracks(self, msg) -> None:
        self.put("tracks", msg)

    def put_status(self, msg) -> None:
        self.put("status", msg)

    def _deliver_in(self, result: ParseResult, wall_s: float) -> None:   # on the loop
        if self._on_external is not None:
            try:
                self._on_external(result.tracks, wall_s)
            except Exception:
                log.exception("event=tracks_in_handler_failed")

    def admit(self, payload: bytes | None, now_s: float) -> ParseResult | None:
        """Gate, parse and count one ``tracks_in`` payload received at ``now_s`` (monotonic).
        Returns the parsed tracks to hand to the loop, or None when it was rejected (counted by
        reason, summarised in the log).  Thread-safe (Zenoh calls it from its own threads)."""
        with self._in_lock:
            self.stats.received_in += 1
            if not self._in_bucket.take(now_s):
                reason, detail = "rate_limited", f"over {self._in_bucket.rate:g}/s"
            elif payload is None:
                reason, detail = "unreadable", "payload could not be read"
            elif len(payload) > self.in_max_bytes:
                reason, detail = "too_large", f"{len(payload)} bytes > {self.in_max_bytes}"
            else:
                reason = None
            if reason is not None:
                self.stats.count_rejected(reason)
                self.reject_log.note(reason, detail, now_s)
                return None
        result = parse_external_tracks(payload, max_bytes=self.in_max_bytes, max_tracks=self.in_max_tracks)
        with self._in_lock:
            if not result.ok:
                r = result.reason or "invalid"
                self.stats.count_rejected(r)
                self.reject_log.note(r, result.detail, now_s)
                return None
            self.stats.accepted_in += 1
            self.stats.accepted_tracks_in += len(result.tracks)
        return result

    # -- zenoh side (worker thread / zenoh threads) -----------------------------------------------------
    def _open_session(self):
        import zenoh

        from protocols.zenoh_cfg import make_config

        z = self.zcfg
        if hasattr(z, "session_config"):     # service.config.ZenohConfig: with TLS and authentication
            return zenoh.open(z.session_config())
        conf = make_config(mode=z.mode, listen=z.listen, connect=z.connect,
                           multicast_scouting=z.multicast_scouting, gossip=z.gossip_scouting)
        return zenoh.open(conf)

    def _on_sample(self, sample) -> None:   # zenoh thread
        now = time.monotonic()
        try:
            payload = sample.payload.to_bytes()
        except Exception:
            payload = None
        result = self.admit(payload, now)
        if result is None:
            return
        loop = self._loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._deliver_in, result, now)
            except RuntimeError:   # loop closing
                pass

    def _worker(self) -> None:
        import zenoh

        delay = self._retry_s[0]
        while not self._stop.is_set():
            session = None
            decl = []
            try:
                session = self._session_factory()
                self.stats.session_opens += 1
                # BLOCK: Zenoh waits for room in its transmit queue instead of dropping (its default,
                # DROP, discards when that queue is full); only this worker waits, and while it does
                # the bounded queue above keeps the newest messages and counts what it drops
                cc = zenoh.CongestionControl.BLOCK
                pubs = {key: session.declare_publisher(key, congestion_control=cc) for key in
                        (self.keys["decision"], self.keys["tracks"], self.keys["status"])}
                decl.extend(pubs.values())
                decl.append(session.liveliness().declare_token(self.keys["alive"]))
                decl.append(session.declare_subscriber(self.tracks_in_key, self._on_sample))
                self.session_up = True
                delay = self._retry_s[0]
                log.info("event=zenoh_up prefix=%s connect=%s listen=%s", self.prefix,
                         ",".join(self.zcfg.connect), ",".join(self.zcfg.listen))
                self._drain(session, pubs)
            except Exception as exc:
                self.stats.session_failures += 1
                log.warning("event=zenoh_failure error=%r retry_s=%.1f", exc, delay)
            finally:
                self.session_up = False
                for d in reversed(decl):
                    try:
                        d.undeclare()
                    except Exception:
                        pass
                if session is not None:
                    try:
                        session.close()
                    except Exception:
                        pass
            if self._stop.wait(delay):
                break
            delay = min(delay * 2.0, self._retry_s[1])

    def _drain(self, session, pubs: dict) -> None:
        while True:
            with self._cv:
                while not self._q and not self._stop.is_set():
                    self._cv.wait(0.5)
                    with self._in_lock:     # the summary of rejected tracks_in, once per interval
                        self.reject_log.flush(time.monotonic())
                if self._stop.is_set() and not self._q:
                    return          # stopping: what was queued has been flushed
                batch = list(self._q)
                self._q.clear()
            for key, payload in batch:
                pub = pubs.get(key)
                try:
                    if pub is not None:
                        pub.put(payload)
                    else:
                        session.put(key, payload)
                    self.stats.published += 1
                except Exception:
                    self.stats.put_errors += 1
                    raise   # the session is broken: reopen it


class NullPublisher:
    """Zenoh disabled: same interface, counts what would have been published."""

    def __init__(self) -> None:
        self.stats = PublishStats()
        self.session_up = False
        self.keys: dict[str, str] = {}

    async def start(self) -> None:
        return None

    async def close(self, timeout_s: float = 0.0) -> None:
        return None

    def put(self, leaf: str, msg) -> None:
        self.stats.dropped += 1

    put_decision = put_tracks = put_status = lambda self, msg: None  # noqa: E731


__all__ = ["ZenohPublisher", "NullPublisher", "PublishStats"]
