"""MAVLink 2 signing of the plant, as ArduPilot does it (``libraries/GCS_MAVLink/GCS_Signing.cpp``).

* A key is installed at start (``signing_key``: as if stored by an earlier SETUP_SIGNING) or at run
  time by a SETUP_SIGNING message (``secret_key`` 32 bytes, ``initial_timestamp``); an all-zero key
  with timestamp 0 turns signing off.  As in ArduPilot the new key applies at once to every link;
  while signing is on, SETUP_SIGNING itself gets through only signed with the current key (unsigned
  input is dropped before any handler).
* Every link signs what it sends with ``link_id`` = the link's number (ArduPilot: the channel); the
  links share one table of signed streams.  The timestamp follows the plant's GPS time (ArduPilot's
  ``update_signing_timestamp``: UTC in 10 us units since 2015), never going back.
* Unsigned or badly signed input is dropped and counted by reason (``stats.rejected``), except
  RADIO / RADIO_STATUS (ArduPilot's accept list) - or everything with ``allow_unsigned`` (ArduPilot
  accepts unsigned input on its USB channel 0; the plant's option does it for every link).

Sans-I/O; the vehicle (:mod:`sim.mavlink_vehicle`) owns the codecs and calls :meth:`attach`.
"""

from __future__ import annotations

from typing import Any, Callable, Hashable, Iterable

from protocols.mavlink import mav
from protocols.mavlink.signing import Signer, SigningStats


def _link_id(link: Hashable, index: int) -> int:
    return int(link) % 256 if isinstance(link, int) else index % 256


class VehicleSigning:
    """The plant's signing state: key, one :class:`Signer` per link, the shared stream table."""

    def __init__(self, clock: Callable[[], float], key: bytes | None = None, *,
                 allow_unsigned: bool = False) -> None:
        self.clock = clock
        self.allow_unsigned = bool(allow_unsigned)
        self.stats = SigningStats()
        self.streams: dict = {}
        self.key: bytes | None = None
        self._signers: dict[Hashable, Signer] = {}
        self.setups = 0                     # SETUP_SIGNING messages applied
        if key is not None:
            self.key = bytes(key)

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def signer(self, link: Hashable) -> Signer | None:
        if self.key is None:
            return None
        s = self._signers.get(link)
        if s is None:
            s = self._signers[link] = Signer(self.key, link_id=_link_id(link, len(self._signers)),
                                             allow_unsigned=self.allow_unsigned, clock=self.clock,
                                             streams=self.streams, stats=self.stats)
        return s

    def attach(self, codec: Any, link: Hashable) -> None:
        """Give ``codec`` (a MavCodec of ``link``) the current signing state (or none)."""
        s = self.signer(link)
        if codec.signer is s:
            return
        codec.signer = s
        codec._reset_keep_seq()            # a fresh parser, attached to the signer (or plain)

    def install(self, key: bytes, initial_timestamp: int, codecs: Iterable[tuple[Any, Hashable]]) -> bool:
        """SETUP_SIGNING: the new key (all zero and timestamp 0: off) on every link at once."""
        key = bytes(key)
        if len(key) != 32:
            return False
        self.setups += 1
        self._signers.clear()
        self.streams.clear()
        self.key = None if (not any(key) and int(initial_timestamp) == 0) else key
        for codec, link in codecs:
            self.attach(codec, link)
        if self.key is not None:
            for s in self._signers.values():
                s.state.timestamp = max(s.state.timestamp, int(initial_timestamp))
        return True


def on_setup_signing(v: Any, msg: Any, link: Hashable) -> list[Any]:
    """SETUP_SIGNING handler (ArduPilot sends no answer; a STATUSTEXT here says what happened)."""
    ok = v.signing.install(bytes(bytearray(msg.secret_key)), int(msg.initial_timestamp), v.all_codecs())
    if not ok:
        v.reject("bad_signing_key")
        return []
    state = "on" if v.signing.enabled else "off"
    return [v.mk.statustext_encode(mav.MAV_SEVERITY_INFO, f"MAVLink signing {state}".encode())]


__all__ = ["VehicleSigning", "on_setup_signing"]
