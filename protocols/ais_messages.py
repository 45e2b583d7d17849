"""AIS message content (ITU-R M.1371-5): the events :class:`protocols.nmea.AisIngest` yields
(:class:`AisPosition`, :class:`AisStatic`) and their conversion from a decoded pyais message -
"not available" values to ``None`` (heading 511, SOG 102.3 kn / type 27: 63, COG 360 / type 27: 511,
latitude 91 / longitude 181, dimension 0, ship type 0, empty names), out-of-range values counted
``invalid_value``, SI units (knots -> m/s, compass degrees -> radians).

The framing (lines, tag blocks, checksums, fragments, payload checks) is :mod:`protocols.nmea`; this
module is its decode half, split out along that line (a mixin over ``AisIngest._count``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

KNOT_MPS = 1852.0 / 3600.0
"""1 international knot in m/s."""

# ------------------------------------------------------------------------------------------
# Events
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AisPosition:
    """A position report (types 1, 2, 3, 18, 19, 27).  ``None`` = not available."""

    mmsi: int
    lat_deg: float | None
    lon_deg: float | None
    sog_mps: float | None
    cog_rad: float | None          # compass, [0, 2*pi)
    heading_rad: float | None      # compass, [0, 2*pi)
    ais_class: str                 # "A" | "B"
    msg_type: int
    received_s: float              # injected clock at reception
    own_ship: bool = False         # from !xxVDO
    nav_status: int | None = None  # types 1-3, 27 (15 = not defined -> None)
    position_accurate: bool = False
    utc_second: int | None = None  # time stamp field 0-59 (60+ = n/a -> None)
    talker: str = "AI"
    channel: str = ""

    @property
    def has_position(self) -> bool:
        return self.lat_deg is not None and self.lon_deg is not None


@dataclass(frozen=True, slots=True)
class AisStatic:
    """Static / voyage data (types 5, 19, 24A, 24B).  ``None`` = not available / not in this message.

    Dimensions are distances from the position reference (GNSS antenna) to bow, stern,
    port and starboard in metres; ``length_m = to_bow + to_stern`` and ``beam_m = to_port +
    to_starboard`` when both parts are known.
    """

    mmsi: int
    name: str | None
    callsign: str | None
    ship_type: int | None
    to_bow_m: float | None
    to_stern_m: float | None
    to_port_m: float | None
    to_starboard_m: float | None
    ais_class: str                 # "A" | "B"
    msg_type: int
    received_s: float
    own_ship: bool = False
    part: str | None = None        # "A" | "B" for type 24, else None
    imo: int | None = None
    destination: str | None = None
    draught_m: float | None = None
    talker: str = "AI"

    @property
    def length_m(self) -> float | None:
        if self.to_bow_m is None or self.to_stern_m is None:
            return None
        return self.to_bow_m + self.to_stern_m

    @property
    def beam_m(self) -> float | None:
        if self.to_port_m is None or self.to_starboard_m is None:
            return None
        return self.to_port_m + self.to_starboard_m


AisEvent = Union[AisPosition, AisStatic]


class AisConvertMixin:
    """pyais message -> events, for :class:`protocols.nmea.AisIngest` (it counts through the
    ingest's ``_count(key)``)."""

    def _convert(self, m, msg_type: int, talker: str, own: bool, chan: str, now_s: float,
                 events: list[AisEvent]) -> None:
        mmsi = int(m.mmsi)
        if not 0 < mmsi <= 999_999_999:
            self._count("invalid_value")
            return
        cls = "B" if msg_type in (18, 19, 24) else "A"
        if msg_type in (1, 2, 3, 18, 19, 27):
            lat, lon = self._latlon(float(m.lat), float(m.lon))
            if msg_type == 27:
                sog = self._sog(float(m.speed), na=63.0)
                cog = self._angle(float(m.course), na=511.0, key="cog_not_available")
                hdg = None
                second = None
            else:
                sog = self._sog(float(m.speed), na=102.3)
                cog = self._angle(float(m.course), na=360.0, key="cog_not_available")
                hdg = self._angle(float(m.heading), na=511.0, key="heading_not_available")
                second = int(m.second) if int(m.second) < 60 else None
            status = getattr(m, "status", None)
            status_i = int(status) if status is not None else None
            if status_i == 15:
                status_i = None
            events.append(AisPosition(
                mmsi=mmsi, lat_deg=lat, lon_deg=lon, sog_mps=sog, cog_rad=cog, heading_rad=hdg,
                ais_class=cls, msg_type=msg_type, received_s=now_s, own_ship=own,
                nav_status=status_i, position_accurate=bool(m.accuracy), utc_second=second,
                talker=talker, channel=chan))
        if msg_type == 5:
            draught = float(m.draught)
            events.append(AisStatic(
                mmsi=mmsi, name=_text(m.shipname), callsign=_text(m.callsign),
                ship_type=_ship_type(m.ship_type), to_bow_m=_dim(m.to_bow),
                to_stern_m=_dim(m.to_stern), to_port_m=_dim(m.to_port),
                to_starboard_m=_dim(m.to_starboard), ais_class=cls, msg_type=5, received_s=now_s,
                own_ship=own, imo=int(m.imo) or None, destination=_text(m.destination),
                draught_m=draught if draught > 0 else None, talker=talker))
        elif msg_type == 19:
            events.append(AisStatic(
                mmsi=mmsi, name=_text(m.shipname), callsign=None, ship_type=_ship_type(m.ship_type),
                to_bow_m=_dim(m.to_bow), to_stern_m=_dim(m.to_stern), to_port_m=_dim(m.to_port),
                to_starboard_m=_dim(m.to_starboard), ais_class=cls, msg_type=19,
                received_s=now_s, own_ship=own, talker=talker))
        elif msg_type == 24:
            if int(m.partno) == 0:
                events.append(AisStatic(
                    mmsi=mmsi, name=_text(m.shipname), callsign=None, ship_type=None,
                    to_bow_m=None, to_stern_m=None, to_port_m=None, to_starboard_m=None,
                    ais_class=cls, msg_type=24, received_s=now_s, own_ship=own, part="A",
                    talker=talker))
            else:
                # auxiliary craft (MMSI 98xxxxxxx) carry a mothership MMSI instead of dimensions
                aux = str(mmsi).startswith("98") and len(str(mmsi)) == 9
                events.append(AisStatic(
                    mmsi=mmsi, name=None, callsign=_text(getattr(m, "callsign", "")),
                    ship_type=_ship_type(m.ship_type),
                    to_bow_m=None if aux else _dim(getattr(m, "to_bow", 0)),
                    to_stern_m=None if aux else _dim(getattr(m, "to_stern", 0)),
                    to_port_m=None if aux else _dim(getattr(m, "to_port", 0)),
                    to_starboard_m=None if aux else _dim(getattr(m, "to_starboard", 0)),
                    ais_class=cls, msg_type=24, received_s=now_s, own_ship=own, part="B",
                    talker=talker))

    def _latlon(self, lat: float, lon: float) -> tuple[float | None, float | None]:
        """Latitude 91 / longitude 181 = not available (ITU-R M.1371); out of range = invalid."""
        if abs(lat - 91.0) < 1e-6 or abs(lon - 181.0) < 1e-6:
            self._count("position_not_available")
            return None, None
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self._count("invalid_value")
            return None, None
        return lat, lon

    def _sog(self, sog_kn: float, na: float) -> float | None:
        """SOG knots -> m/s; 102.3 kn (raw 1023; type 27: 63) = not available."""
        if abs(sog_kn - na) < 1e-6:
            self._count("sog_not_available")
            return None
        if sog_kn < 0 or sog_kn > na:
            self._count("invalid_value")
            return None
        return sog_kn * KNOT_MPS

    def _angle(self, deg: float, na: float, key: str) -> float | None:
        """Compass degrees -> compass radians in [0, 2pi); ``na`` (360 / 511) = not available."""
        if abs(deg - na) < 1e-6:
            self._count(key)
            return None
        if not 0.0 <= deg < 360.0:
            self._count("invalid_value")
            return None
        return math.radians(deg) % (2.0 * math.pi)


def _text(value: object) -> str | None:
    """AIS 6-bit text: '@' padding and spaces stripped; empty = not available."""
    if value is None:
        return None
    s = str(value).replace("@", " ").strip()
    return s or None


def _dim(value: object) -> float | None:
    """Dimension to bow/stern/port/starboard in metres; 0 = not available."""
    try:
        v = int(value)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None
    return float(v) if v > 0 else None


def _ship_type(value: object) -> int | None:
    """Ship and cargo type (ITU-R M.1371 Table 53); 0 = not available."""
    try:
        v = int(value)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None
    return v if v > 0 else None
